//! A numpy array as a file volume (`FileVolume`), read through its strides.
//!
//! **Axes**, as for `.npy` files (`precast::formats::npy`), so that
//! `Volume(a)` and `Volume.load` of `numpy.save(a)` are the same volume:
//! the fastest axis of the array's memory order is x. An array that is
//! Fortran-contiguous (and not also C-contiguous) is `a[x, y, z]`, as
//! nibabel's usually are; any other is `a[z, y, x]`, as SimpleITK's
//! `GetArrayFromImage` gives (`numpy.save` writes a non-contiguous array in
//! C order). The voxels are read once, in that order, into the volume's
//! own vector: no contiguous copy of the array is made first.

use std::path::Path;

use numpy::{Element, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use precast::formats::{FileVolume, Samples};
use precast::orientation::Orientation;

/// What errors name an array by.
pub const LABEL: &str = "<array>";

/// `array` (3-D, of one of the element types the readers take) as a file
/// volume of `spacing` (x, y, z).
pub fn file_volume(array: &Bound<'_, PyAny>, spacing: [f64; 3]) -> PyResult<FileVolume> {
    macro_rules! try_types {
        ($($t:ty => $variant:ident),*) => {
            $(
                if let Ok(a) = array.cast::<PyArrayDyn<$t>>() {
                    let (dims, data) = voxels(a)?;
                    return FileVolume::new(Path::new(LABEL), dims, spacing, Samples::$variant(data), (1.0, 0.0))
                        .map_err(|e| PyValueError::new_err(e.to_string()));
                }
            )*
        };
    }
    try_types!(u8 => U8, i8 => I8, u16 => U16, i16 => I16, f32 => F32, i32 => I32, u32 => U32, f64 => F64);
    let dtype = array
        .getattr("dtype")
        .and_then(|d| d.str().map(|s| s.to_string()))
        .unwrap_or_else(|_| "unknown".into());
    Err(PyValueError::new_err(format!(
        "a volume's elements must be uint8, int8, uint16, int16, int32, uint32, float32 or \
         float64 in native byte order, got {dtype} (convert with .astype)"
    )))
}

/// The dims (x, y, z) and the voxels, x fastest, of a 3-D array.
fn voxels<T: Element + Copy>(a: &Bound<'_, PyArrayDyn<T>>) -> PyResult<([u32; 3], Vec<T>)> {
    if a.ndim() != 3 {
        return Err(PyValueError::new_err(format!(
            "a volume is a 3-D array, got {} axes (shape {:?})",
            a.ndim(),
            a.shape()
        )));
    }
    let fortran = a.is_fortran_contiguous() && !a.is_c_contiguous();
    let ro = a
        .try_readonly()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let view = ro.as_array();
    // Memory order, x fastest: a[z, y, x] as it is, a[x, y, z] reversed.
    let view = if fortran { view.reversed_axes() } else { view };
    let shape = view.shape();
    let edge = |n: usize| {
        u32::try_from(n)
            .map_err(|_| PyValueError::new_err(format!("an axis of {n} voxels is too long")))
    };
    let dims = [edge(shape[2])?, edge(shape[1])?, edge(shape[0])?];
    // Refused before anything is allocated (a zero axis, too many voxels).
    precast::volume::checked_voxel_count(dims).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok((dims, view.iter().copied().collect()))
}

/// The spacing and orientation of a voxel-to-RAS `affine` (rows; its last
/// row 0 0 0 1): each column's length is that axis's spacing, its
/// direction the axis, the last column the position of voxel (0, 0, 0), as
/// a NIfTI sform (nibabel's `img.affine`) gives them.
pub fn placement(m: &[[f64; 4]; 4]) -> PyResult<([f64; 3], Orientation)> {
    let bad = |msg: String| PyValueError::new_err(format!("affine: {msg}"));
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(bad("every entry must be a finite number".into()));
    }
    if m[3] != [0.0, 0.0, 0.0, 1.0] {
        return Err(bad(format!("the last row must be 0 0 0 1, got {:?}", m[3])));
    }
    let col = |c: usize| glam::DVec3::new(m[0][c], m[1][c], m[2][c]);
    let cols = [col(0), col(1), col(2)];
    let spacing = cols.map(|c| c.length());
    let o = Orientation::new(cols, col(3)).map_err(bad)?;
    Ok((spacing, o))
}
