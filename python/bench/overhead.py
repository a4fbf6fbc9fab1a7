"""What the Python layer adds to a render: the wall time of
`Renderer.render()` plus `.image` (the numpy array) against the same
render's own GPU pass times and pipeline builds (`stats`), as the library
measures them.

Two rows, each the median of ROUNDS alternating runs:
- first: a new Renderer's first render, which builds its pipelines and
  runs the attribute pass and the ray casting;
- moved: a camera move on that renderer (the attributes are reused), ray
  casting alone.

overhead = wall / (passes + pipeline builds) - 1. Run from the checkout:
    .venv/bin/python python/bench/overhead.py [--rounds 7] [--size 256] [--json]
"""

import argparse
import json
import pathlib
import statistics
import sys
import time

import precast

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--size", type=int, default=256)
    ap.add_argument("--scene", default=str(ROOT / "scenes" / "jaw.toml"))
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args()
    scene = precast.Scene.load(a.scene)
    moved = {"eye": [300.0, -300.0, 0.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 0.0, 1.0],
             "height": 200.0}
    rows = {"first": [], "moved": []}
    device = None
    for _ in range(a.rounds):
        r = precast.Renderer(scene)
        device = r.device
        for name, camera in (("first", None), ("moved", moved)):
            t0 = time.perf_counter()
            res = r.render(camera, size=a.size)
            img = res.image
            wall = (time.perf_counter() - t0) * 1e3
            s = res.stats
            passes = (s["attribute_ms"] or 0.0) + (s["raycast_ms"] or 0.0) + s["pipeline_ms"]
            assert img.shape[0] == a.size
            rows[name].append((wall, passes, s["wall_ms"]))
    out = {"scene": pathlib.Path(a.scene).name, "size": a.size, "device": device,
           "rounds": a.rounds}
    for name, runs in rows.items():
        wall = statistics.median(w for w, _, _ in runs)
        passes = statistics.median(p for _, p, _ in runs)
        lib = statistics.median(l for _, _, l in runs)
        out[name] = {"python_wall_ms": wall, "passes_and_pipelines_ms": passes,
                     "library_wall_ms": lib, "overhead": wall / passes - 1.0,
                     "overhead_over_library": wall / lib - 1.0}
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{out['scene']} {a.size}x{a.size} on {device}, median of {a.rounds}")
        for name in rows:
            o = out[name]
            print(f"  {name:6s} python {o['python_wall_ms']:8.2f} ms   passes + pipelines "
                  f"{o['passes_and_pipelines_ms']:8.2f} ms   overhead {100 * o['overhead']:+.1f} %"
                  f"   (over the library's own wall {100 * o['overhead_over_library']:+.1f} %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
