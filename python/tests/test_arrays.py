"""Volumes from numpy arrays: every element type the readers take, C and
Fortran order, strided views and other byte orders give the volume the
same values make in a file, so they render the same image bit for bit."""

import numpy as np
import pytest

import precast

ISO = [{"value": 100.5, "opacity": 1.0, "thickness": 1.0}]
CAMERA = {"eye": [0, -60, 0], "target": [0, 0, 0], "up": [0, 0, 1], "height": 30}


def phantom() -> np.ndarray:
    """An off-centre ball of values 0..200, a[z, y, x], 20 x 22 x 24
    (three edge lengths, so a swapped axis changes the image)."""
    z, y, x = np.mgrid[0:20, 0:22, 0:24].astype(np.float64)
    r = np.sqrt((x - 14) ** 2 + (y - 10) ** 2 + (z - 9) ** 2)
    return np.clip(200 - 25 * r, 0, 200).round()


def image(vol: precast.Volume, offset: float = 0.0) -> np.ndarray:
    """The ball's iso surface (at 100.5 + `offset` in the volume's units)."""
    iso = [dict(ISO[0], value=ISO[0]["value"] + offset)]
    res = precast.render(vol, iso=iso, camera=CAMERA, size=32, method="rsc", step=0.25)
    return res.image


@pytest.fixture(scope="module")
def reference() -> np.ndarray:
    return image(precast.Volume(phantom().astype(np.uint8)))


def test_reference_shows_the_ball(reference):
    # Not an empty picture: the comparisons below would pass on one.
    assert reference.max() > 50 and (reference == 0).mean() > 0.2


@pytest.mark.parametrize(
    "dtype", ["u1", "i1", "u2", "i2", "i4", "u4", "f4", "f8"]
)
def test_every_element_type(dtype, reference):
    # Through a window onto 8 bits, every type gives the uint8 volume's
    # values exactly: round((v - lo) / 255 * 255) = v - lo; int8 holds
    # the values shifted by -100 (0..200 does not fit it), and the iso
    # value, in the array's units, with them.
    lo = -100 if dtype == "i1" else 0
    a = (phantom() + lo).astype(dtype)
    vol = precast.Volume(a, window=(lo, lo + 255), bits=8)
    assert vol.bits == 8 and vol.dims == (24, 22, 20)
    assert (image(vol, lo) == reference).all(), dtype


def test_fortran_order_is_x_first(reference):
    a = np.asfortranarray(phantom().astype(np.uint8).transpose(2, 1, 0))  # a[x, y, z]
    assert a.flags.f_contiguous and not a.flags.c_contiguous
    vol = precast.Volume(a)
    assert vol.dims == (24, 22, 20)
    assert (image(vol) == reference).all()


def test_strided_views_and_byte_orders(reference):
    big = np.zeros((40, 22, 48), np.uint8)
    big[::2, :, ::2] = phantom()
    view = big[::2, :, ::2]  # neither C- nor Fortran-contiguous: a[z, y, x]
    assert not view.flags.c_contiguous and not view.flags.f_contiguous
    assert (image(precast.Volume(view)) == reference).all()
    swapped = phantom().astype(">u2")
    vol = precast.Volume(swapped, window=(0, 255), bits=8)
    assert (image(vol) == reference).all()


def test_sixteen_bit_without_a_window_is_taken_as_it_is():
    a = (phantom() * 300).astype(np.uint16)
    vol = precast.Volume(a)
    assert vol.bits == 16 and vol.orientation == "RAS"


def test_the_same_volume_as_its_npy_file(tmp_path, reference):
    for order in ("C", "F"):
        a = np.array(phantom().astype(np.int16), order=order)
        if order == "F":
            a = np.asfortranarray(a.transpose(2, 1, 0))
        path = tmp_path / f"p{order}.npy"
        np.save(path, a)
        from_file = image(precast.Volume.load(path, window=(0, 255), bits=8))
        from_array = image(precast.Volume(a, window=(0, 255), bits=8))
        assert (from_file == from_array).all() and (from_array == reference).all(), order


def test_spacing_scales_the_world():
    a = phantom().astype(np.uint8)
    v = precast.Volume(a, spacing=(0.5, 1.0, 2.0))
    assert v.spacing == (0.5, 1.0, 2.0)
    # Twice the extent along z: from the side the ball is taller.
    side = {"eye": [0, -60, 0], "target": [0, 0, 0], "up": [0, 0, 1], "height": 60}
    img = precast.render(v, iso=ISO, camera=side, size=32, method="rsc", step=0.25).image
    rows = np.nonzero(img.max(axis=1) > 0)[0]
    cols = np.nonzero(img.max(axis=0) > 0)[0]
    assert rows.size > 2 * cols.size, (rows.size, cols.size)


def test_an_affine_places_the_array_in_the_patient():
    """A nibabel-style affine: the same anatomy stored mirrored along x
    (radiological, the affine's x column negative) renders from the front
    as the RAS array does, on the CPU reference bit for bit (the same
    samples at the same patient points); read without the affine it is the
    mirror image."""
    a = phantom().astype(np.uint8)  # a[z, y, x], off-centre along x
    ras = np.diag([1.0, 1.0, 1.0, 1.0])
    flipped = np.ascontiguousarray(a[:, :, ::-1])
    lr = np.diag([-1.0, 1.0, 1.0, 1.0])
    lr[0, 3] = a.shape[2] - 1  # voxel x = n - 1 lands where x = 0 did
    def front(vol):
        return precast.render(vol, iso=ISO, view="anterior", size=32, method="rsc",
                              step=0.25, backend="cpu").image
    want = front(precast.Volume(a, affine=ras))
    assert want.max() > 50
    assert precast.Volume(flipped, affine=lr).orientation == "LAS"
    assert np.array_equal(front(precast.Volume(flipped, affine=lr)), want)
    assert not np.array_equal(front(precast.Volume(flipped)), want)
    # The affine's column lengths are the spacing.
    scaled = np.diag([0.5, 1.0, 2.0, 1.0])
    assert precast.Volume(a, affine=scaled).spacing == (0.5, 1.0, 2.0)


@pytest.mark.parametrize(
    "affine, needle",
    [
        (np.zeros((4, 4)), "last row"),
        (np.diag([1.0, 0.0, 1.0, 1.0]), "singular"),
        ([[1, 0.6, 0, 0], [0, 0.8, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], "not orthogonal"),
        (np.full((4, 4), np.nan), "finite"),
        (np.eye(3), "4 x 4"),
        ("eye", "4 x 4"),
    ],
)
def test_bad_affines(affine, needle):
    with pytest.raises(ValueError, match=needle):
        precast.Volume(phantom().astype(np.uint8), affine=affine)


def test_spacing_and_affine_together_are_refused():
    with pytest.raises(ValueError, match="spacing or affine"):
        precast.Volume(phantom().astype(np.uint8), spacing=(1, 1, 1), affine=np.eye(4))
