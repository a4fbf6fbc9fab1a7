"""The Python package renders what the CLI renders: the same scene, options
and size give the same bytes, in the 16-bit PNG (1/256 gray level) and in
OpenEXR (every f32 of intensity, alpha and depth), on the GPU and on the CPU
reference. Both run the same library, so anything short of identity is a
difference in how the package builds a scene or its options."""

import pathlib

import pytest

import precast
from conftest import ROOT, run_cli

SCENES = sorted((ROOT / "scenes").glob("*.toml"))


def test_every_shipped_scene_is_covered():
    assert len(SCENES) >= 6, SCENES


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.stem)
def test_shipped_scene_equals_the_cli(scene: pathlib.Path, cli, tmp_path):
    # 96x96 keeps the suite short; the jaw at its full size is below.
    for ext, extra in ((".exr", []), (".png", ["--png16"])):
        out = tmp_path / f"cli{ext}"
        run_cli(cli, "render", str(scene), "-o", str(out), "--size", "96", "--quiet", *extra)
        res = precast.render(scene, size=96)
        mine = tmp_path / f"py{ext}"
        res.save(mine, png16=bool(extra))
        assert mine.read_bytes() == out.read_bytes(), f"{scene.name} {ext}"


def test_jaw_default_render_equals_the_readme_command(cli, tmp_path):
    """The README's render command, `render scenes/jaw.toml -o jaw.png`."""
    out = tmp_path / "jaw.png"
    run_cli(cli, "render", "scenes/jaw.toml", "-o", str(out), "--quiet", cwd=ROOT)
    res = precast.render(ROOT / "scenes" / "jaw.toml")
    mine = tmp_path / "py.png"
    res.save(mine)
    assert mine.read_bytes() == out.read_bytes()
    assert res.stats["width"] == 256 and res.stats["method"] == "adaptive"


def test_per_pixel_mode_and_error_map_equal_the_cli(cli, tmp_path):
    """`--pixel-error 1 --error-map` against `pixel_error=1, estimate=True`:
    image and estimate map alike; the bound map with
    `--error-map-kind bound`."""
    scene = ROOT / "scenes" / "marschner.toml"
    args = ["render", str(scene), "--size", "64", "--pixel-error", "1", "--png16", "--quiet"]
    run_cli(cli, *args, "-o", str(tmp_path / "a.png"), "--error-map", str(tmp_path / "m.png"))
    run_cli(cli, *args, "-o", str(tmp_path / "b.png"), "--error-map", str(tmp_path / "n.png"),
            "--error-map-kind", "bound")
    r = precast.Renderer(precast.Scene.load(scene))
    res = r.render(size=64, pixel_error=1.0, estimate=True)
    res.save(tmp_path / "pa.png", png16=True)
    assert (tmp_path / "pa.png").read_bytes() == (tmp_path / "a.png").read_bytes()
    est, bound = res.error_estimate, res.error_bound
    assert est is not None and bound is not None
    assert res.error_map is not None and (res.error_map == est).all()
    assert res.stats["pixel_error"] == 1.0
    assert res.stats["error_estimate_max"] == pytest.approx(float(est.max()), rel=1e-6)
    assert res.stats["error_bound_max"] == pytest.approx(float(bound.max()), rel=1e-6)
    # Maps as the CLI writes them: round(256 x error), 16-bit.
    for plane, name in ((est, "m.png"), (bound, "n.png")):
        assert png16_of(plane) == read_png16(tmp_path / name)


@pytest.mark.parametrize("blend", ["mip", "minip", "average"])
def test_projection_equals_the_cli(blend, cli, tmp_path):
    """`--blend` (a colour scene: the host colours the projected value) and
    `blend=`; without a method both project with R(SC) on a scene made
    for the adaptive method."""
    scene = ROOT / "scenes" / "head_ct_colour.toml"
    out = tmp_path / "cli.png"
    run_cli(cli, "render", str(scene), "-o", str(out), "--size", "48", "--blend", blend,
            "--png16", "--quiet")
    res = precast.render(scene, size=48, blend=blend)
    res.save(tmp_path / "py.png", png16=True)
    assert (tmp_path / "py.png").read_bytes() == out.read_bytes()
    assert res.stats["blend"] == blend and res.stats["method"] == "rsc"
    assert res.image.shape == (48, 48, 4)


def test_projection_under_a_budget_equals_the_cli(cli, tmp_path):
    """`--method adaptive --pixel-error 1 --blend mip --error-map`: image and
    map (the projection's per-ray bound) alike."""
    scene = ROOT / "scenes" / "head_ct.toml"
    run_cli(cli, "render", str(scene), "-o", str(tmp_path / "a.png"), "--size", "40",
            "--blend", "mip", "--pixel-error", "1", "--method", "adaptive", "--png16",
            "--error-map", str(tmp_path / "m.png"), "--quiet")
    res = precast.render(scene, size=40, blend="mip", pixel_error=1.0)
    res.save(tmp_path / "pa.png", png16=True)
    assert (tmp_path / "pa.png").read_bytes() == (tmp_path / "a.png").read_bytes()
    assert res.error_map is not None and float(res.error_map.max()) <= 1.0
    assert png16_of(res.error_map) == read_png16(tmp_path / "m.png")


def test_cpu_backend_equals_the_cli(cli, tmp_path):
    scene = ROOT / "scenes" / "jaw.toml"
    out = tmp_path / "cli.exr"
    run_cli(cli, "render", str(scene), "-o", str(out), "--size", "24", "--backend", "cpu", "--quiet")
    res = precast.render(scene, size=24, backend="cpu")
    res.save(tmp_path / "py.exr")
    assert (tmp_path / "py.exr").read_bytes() == out.read_bytes()
    assert res.stats["backend"] == "cpu"


def png16_of(plane):
    import numpy as np

    return np.clip(np.round(plane.astype(np.float64) * 256.0), 0, 65535).astype(np.uint16).tolist()


def read_png16(path):
    from pngread import decode

    w, h, depth, channels, rows = decode(path.read_bytes())
    assert depth == 16 and channels == 1
    return rows
