"""A camera move on one renderer reuses its attributes, as the viewer's
frames do: the attribute pass runs once for an orbit, and each frame
equals a fresh renderer's image of the same camera."""

import math

import numpy as np
import pytest

import precast
from conftest import ROOT


def orbit(n: int):
    for i in range(n):
        a = 2 * math.pi * i / n
        yield {"eye": [300 * math.sin(a), -300 * math.cos(a), 0], "target": [0, 0, 0],
               "up": [0, 0, 1], "height": 120}


def test_orbit_reuses_the_attribute_pass():
    scene = precast.Scene.load(ROOT / "scenes" / "jaw.toml")
    r = precast.Renderer(scene)
    assert r.validation_enabled and r.device != "cpu"
    frames = [r.render(c, size=48) for c in orbit(4)]
    assert [f.stats["attribute_passes"] for f in frames] == [1, 1, 1, 1]
    assert [f.stats["attributes_reused"] for f in frames] == [False, True, True, True]
    assert all(f.stats["attribute_ms"] is None for f in frames[1:])
    assert r.attribute_passes == 1
    # Frames differ (the camera moved) and each is what a new renderer makes.
    assert not np.array_equal(frames[0].image, frames[1].image)
    fresh = precast.Renderer(scene).render(list(orbit(4))[2], size=48)
    assert np.array_equal(fresh.image, frames[2].image)
    # A change of method needs no new attributes either; a change of the
    # per-pixel budget's model does (it is part of the attributes' key).
    r.render(size=48, method="rsc")
    assert r.attribute_passes == 1
    r.render(size=48, pixel_error=1.0)
    assert r.attribute_passes == 2
    assert r.validation_errors == 0


def test_anatomical_views():
    vol = precast.Volume.load(ROOT / "scenes" / "data" / "headsq_64x64x93_u16le.mhd")
    r = precast.Renderer(vol, iso=[{"value": 1400.5, "opacity": 1, "thickness": 1}])
    front = r.render(view="anterior", size=32)
    back = r.render(view="posterior", size=32)
    assert front.image.max() > 0 and back.image.max() > 0
    # The back is the front mirrored, not the same picture.
    assert not np.array_equal(front.image, back.image)
    assert r.attribute_passes <= 1  # R(SC), the scene default, has no attributes


def test_devices_and_picking_one():
    devs = precast.devices()
    usable = [d for d in devs if d["usable"]]
    assert usable, devs
    d = usable[0]
    assert set(d) == {"index", "name", "kind", "api_version", "driver", "usable", "reason"}
    # By index and by a substring of the name, as --device takes them.
    for pick in (d["index"], d["name"][:6]):
        r = precast.Renderer(precast.Scene.load(ROOT / "scenes" / "jaw.toml"), device=pick)
        assert r.device == d["name"]
    assert isinstance(precast.__version__, str) and precast.__version__ != ""


def test_update_keeps_the_renderer_and_renders_the_new_scene():
    """A new iso value on the same renderer: one more attribute pass, and
    the image a new renderer of the replaced scene makes, bit for bit."""
    scene = precast.Scene.load(ROOT / "scenes" / "jaw.toml")
    r = precast.Renderer(scene)
    first = r.render(size=40)
    iso = [{"value": 60.5, "opacity": 1.0, "thickness": 1.0}]
    r.update(iso=iso)
    moved = r.render(size=40)
    assert r.attribute_passes == 2
    assert not np.array_equal(first.image, moved.image)
    fresh = precast.Renderer(scene.replace(iso=iso)).render(size=40)
    assert np.array_equal(fresh.image, moved.image)
    # Back to the scene's own classification: the first image again.
    r.update(iso=scene.replace()._tree["iso"])
    assert np.array_equal(r.render(size=40).image, first.image)
    # A dict-built scene replaces too; a table set to None goes.
    vol = precast.Volume.load(ROOT / "scenes" / "data" / "headsq_64x64x93_u16le.mhd")
    s = precast.Scene(vol, iso=[{"value": 1400.5, "opacity": 1, "thickness": 1}])
    with pytest.raises(ValueError, match=r"need 1..=4 \[\[iso\]\] surfaces"):
        s.replace(iso=None)
    assert s.replace(preset="ct-bone", iso=None).render_options == s.render_options
    with pytest.raises(ValueError, match="replace takes"):
        s.replace(volume={})
    # Another volume is another renderer.
    other = precast.Scene(precast.Volume(np.zeros((4, 4, 4), np.uint8)),
                          iso=[{"value": 1, "opacity": 1, "thickness": 1}])
    with pytest.raises(ValueError, match="renders one volume"):
        r._native.set_scene(other._native)
