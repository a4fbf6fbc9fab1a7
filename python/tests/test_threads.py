"""Renders release the GIL: while one thread is inside a render, another
runs Python. The worker stamps the time just before and just after its
render call; the main thread stamps every iteration of a loop. Were the
GIL held for the render, the main thread could not run during it: its
stamps would leave a gap as long as the render itself. Released, the
longest gap is the scheduler's (milliseconds), under half the render."""

import threading
import time

import precast
from conftest import ROOT


def test_render_releases_the_gil():
    # The CPU reference at 96x96: a few hundred ms on two cores.
    r = precast.Renderer(precast.Scene.load(ROOT / "scenes" / "jaw.toml"), "cpu")
    span = {}

    def work():
        span["a"] = time.perf_counter()
        span["res"] = r.render(size=96, method="rsc")
        span["b"] = time.perf_counter()

    stamps = []
    t = threading.Thread(target=work)
    t.start()
    while t.is_alive():
        stamps.append(time.perf_counter())
    t.join()
    a, b = span["a"], span["b"]
    assert span["res"].image.shape == (96, 96)
    points = [a] + [s for s in stamps if a < s < b] + [b]
    gap = max(q - p for p, q in zip(points, points[1:]))
    assert gap < 0.5 * (b - a), f"the main thread stood still {gap:.3f} s of a {b - a:.3f} s render"
