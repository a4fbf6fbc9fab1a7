"""Bad input from Python is an exception naming the problem, never a
crash: arrays of every wrong kind, bad keys and values in scenes and
options, and every malformed file of the CLI's corpus (tests/corpus),
which must fail through `Volume.load` / `Scene.load` with the text the CLI
prints for it."""

import math

import numpy as np
import pytest

import precast
from conftest import ROOT

ISO = [{"value": 100.5, "opacity": 1.0, "thickness": 1.0}]
GOOD = np.zeros((4, 4, 4), np.uint8)


@pytest.mark.parametrize(
    "array, needle",
    [
        (np.zeros((4, 4), np.uint8), "3-D array, got 2 axes"),
        (np.zeros((2, 2, 2, 2), np.uint8), "got 4 axes"),
        (np.zeros((0, 4, 4), np.uint8), "contain a zero"),
        (np.zeros((4, 4, 4), np.int64), "got int64"),
        (np.zeros((4, 4, 4), np.float16), "got float16"),
        (np.zeros((4, 4, 4), np.complex64), "got complex64"),
        (np.zeros((4, 4, 4), bool), "got bool"),
        (np.array([[[None]]], dtype=object), "got object"),
        (np.zeros((4, 4, 4), np.float32), "need a value window"),
        (np.zeros((4, 4, 4), np.int16), "need a value window"),
        ([[[1, 2]]], "a volume is a numpy array"),
    ],
)
def test_wrong_arrays(array, needle):
    with pytest.raises(ValueError, match=needle):
        precast.Volume(array)


def test_nan_voxels_and_windows():
    a = np.ones((4, 4, 4), np.float32)
    a[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match="is NaN"):
        precast.Volume(a, window=(0, 1))
    for window, needle in (((1, 0), "hi > lo"), ((0, math.nan), "finite"), ((0,), "two numbers")):
        with pytest.raises(ValueError, match=needle):
            precast.Volume(np.ones((4, 4, 4), np.float32), window=window)
    for spacing in ((1, 1), (1, 0, 1), (1, math.inf, 1), ("a", 1, 1)):
        with pytest.raises(ValueError):
            precast.Volume(GOOD, spacing=spacing)
    for bits in (12, -1, 1000, True):
        with pytest.raises(ValueError, match="bits"):
            precast.Volume(GOOD, bits=bits)


def test_bad_scene_keys_and_values():
    vol = precast.Volume(GOOD)
    cases = [
        (dict(iso=[{"valu": 1}]), "iso[0].valu: unknown field `valu`"),
        (dict(iso=[{"value": 1, "opacity": 1, "thickness": math.nan}]), "iso[0].thickness: nan"),
        (dict(iso=ISO, camera={"eye": [0, 0]}), "camera.eye"),
        (dict(iso=ISO, camera={"view": "sideways"}), "camera.view"),
        (dict(iso=ISO, render={"width": 0}), "image size must be 1..=16384"),
        (dict(iso=ISO, render={"colour": 1}), "render.colour: unknown field"),
        (dict(iso=ISO, shading={"ambient": "x"}), "shading.ambient"),
        (dict(iso=ISO, preset="ct-lung"), "ct-bone"),
        (dict(iso=ISO, preset="ct-bone"), "not both"),
        (dict(iso=[{"value": 300, "opacity": 1, "thickness": 1}]), "outside the volume's values"),
        (dict(iso=ISO, clip={"min": [1, 1, 1], "max": [0, 0, 0]}), "clip"),
    ]
    for keys, needle in cases:
        with pytest.raises(ValueError) as e:
            precast.Scene(vol, **keys)
        assert needle.lower() in str(e.value).lower(), (keys, str(e.value))
    with pytest.raises(ValueError, match="volume is given twice"):
        tree = {"volume": {"kind": "marschner-lobb", "size": 8, "bits": 8},
                "camera": {"view": "anterior"}, "iso": ISO}
        precast._precast.Scene.from_dict(tree, vol._native, None)
    with pytest.raises(ValueError, match="missing field `camera`"):
        precast.Scene.from_dict({"volume": {"kind": "marschner-lobb", "size": 8, "bits": 8}})
    with pytest.raises(ValueError, match="missing field `volume`"):
        precast.Scene.from_dict({"camera": {"view": "anterior"}})
    with pytest.raises(ValueError, match="not a value a scene holds"):
        precast.Scene(vol, iso=[{"value": {1, 2}}])
    with pytest.raises(TypeError):
        precast.Scene(vol, iso=ISO, isovalue=3)  # not a keyword of Scene


def test_bad_render_options():
    r = precast.Renderer(precast.Volume(phantom()), iso=ISO)
    cases = [
        (dict(method="x"), "method: unknown variant `x`"),
        (dict(pixel_error=math.nan), "pixel_error: NaN is not a finite number"),
        (dict(pixel_error=-1.0), "pixel"),
        (dict(step=0.0), "step"),
        (dict(bits=9), "bits"),
        (dict(refine=100.0), "refine"),
        (dict(size=(0, 4)), "image size"),
        (dict(size=(20000, 4)), "image size"),
        (dict(size="big"), "size"),
        (dict(width=1.5), "width"),
        (dict(clip=1), "unknown field `clip`"),
        (dict(camera={"eye": [0, 0, 0], "target": [0, 0, 0], "up": [0, 0, 1], "height": 9}), "eye"),
        (dict(view="sideways"), "sideways"),
        (dict(view="anterior", camera={"view": "anterior"}), "not both"),
    ]
    for keys, needle in cases:
        with pytest.raises(ValueError) as e:
            camera = keys.pop("camera", None)
            r.render(camera, **keys)
        assert needle.lower() in str(e.value).lower(), (keys, str(e.value))
    with pytest.raises(ValueError, match="backend"):
        precast.Renderer(precast.Volume(phantom()), "tpu", iso=ISO)
    with pytest.raises(ValueError, match="device"):
        precast.Renderer(precast.Volume(phantom()), "cpu", device=0, iso=ISO)
    with pytest.raises(precast.PrecastError, match="no Vulkan device|device"):
        precast.Renderer(precast.Volume(phantom()), "gpu", device="no such device", iso=ISO)
    # After all of that the renderer still renders.
    assert r.render(size=8).image.shape == (8, 8)


def test_missing_files():
    with pytest.raises(precast.PrecastError, match="nothere.nii"):
        precast.Volume.load("nothere.nii")
    with pytest.raises(precast.PrecastError, match="nothere.toml"):
        precast.Scene.load("nothere.toml")
    with pytest.raises(TypeError):
        precast.Volume.load(ROOT / "scenes" / "data" / "headsq_64x64x93_u16le.mhd", windw=(0, 1))
    with pytest.raises(ValueError, match='invalid type: string "one", expected u32'):
        precast.Volume.load(ROOT / "scenes" / "data" / "headsq_64x64x93_u16le.mhd", frame="one")


def corpus():
    lines = (ROOT / "tests" / "corpus" / "EXPECTED.tsv").read_text().splitlines()
    return [tuple(l.split("\t", 1)) for l in lines if l and not l.startswith("#")]


# `Volume.load` reads as a scene's [volume] table does, and for a file
# header that claims more voxels than any host holds that path stops at its
# first check, the file's length or the count's overflow, where `inspect`
# (EXPECTED.tsv's text) reports the voxel limit.
SCENE_PATH_TEXT = {
    "mhd_overflow.mha": "file is truncated",
    "nrrd_overflow.nrrd": "overflow a 64-bit voxel count",
}


@pytest.mark.parametrize("name, needle", corpus(), ids=[c[0] for c in corpus()])
def test_corpus_case(name, needle):
    needle = SCENE_PATH_TEXT.get(name, needle)
    path = ROOT / "tests" / "corpus" / "cases" / name
    with pytest.raises((precast.PrecastError, ValueError)) as e:
        if name.endswith(".toml"):
            scene = precast.Scene.load(path)
            precast.Renderer(scene, "cpu").render(size=8)
        else:
            precast.Volume.load(path)
    assert needle in str(e.value), str(e.value)


def test_corpus_is_all_there():
    assert len(corpus()) >= 80


def phantom():
    z, y, x = np.mgrid[0:8, 0:8, 0:8]
    return (25 * (x + y + z)).clip(0, 255).astype(np.uint8)
