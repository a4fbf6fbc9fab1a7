"""A result shows in Jupyter as its PNG (`_repr_png_`, which IPython's
display calls): the bytes are the file `save` writes, and they decode to
the image's 8-bit values, gray or RGBA."""

import numpy as np

import precast
from conftest import ROOT
from pngread import decode


def test_gray_repr_png_round_trip(tmp_path):
    res = precast.render(ROOT / "scenes" / "jaw.toml", size=(40, 24))
    data = res._repr_png_()
    res.save(tmp_path / "a.png")
    assert data == (tmp_path / "a.png").read_bytes()
    w, h, depth, channels, rows = decode(data)
    assert (w, h, depth, channels) == (40, 24, 8, 1)
    expect = np.clip(np.round(res.image.astype(np.float64)), 0, 255).astype(int)
    assert np.array_equal(np.array(rows), expect)
    assert expect.max() > 0
    assert res.png(png16=True) != data


def test_colour_repr_png_round_trip(tmp_path):
    res = precast.render(ROOT / "scenes" / "head_ct_colour.toml", size=32)
    img = res.image
    assert img.shape == (32, 32, 4) and img.dtype == np.float32
    assert res.intensity.shape == (32, 32)
    np.testing.assert_allclose(img[..., 3], 1.0 - res.transmittance, atol=0)
    w, h, depth, channels, rows = decode(res._repr_png_())
    assert (w, h, depth, channels) == (32, 32, 8, 4)
    px = np.array(rows)
    # Straight alpha, as `precast render` writes colour: colour / alpha.
    alpha = np.clip(1.0 - res.transmittance.astype(np.float64), 0, 1)
    assert np.array_equal(px[..., 3], np.round(alpha * 255).astype(int))
    covered = alpha > 0.5
    straight = np.clip(img[..., :3].astype(np.float64) / alpha[..., None].clip(1e-9), 0, 255)
    assert np.abs(px[..., :3][covered] - np.round(straight[covered])).max() <= 0
    assert covered.any()
