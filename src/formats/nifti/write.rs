//! The NIfTI-1 writer: a single-file `.nii` (or gzipped `.nii.gz`) with
//! the volume's orientation as both qform and sform.

use super::*;

/// The qform of an orientation: the quaternion `(b, c, d)` of its proper
/// rotation and `qfac` (-1 where k is reversed to make it proper), by
/// the largest-diagonal method of nifti1_io.c's `nifti_mat44_to_quatern`.
fn quaternion(o: &Orientation) -> ([f64; 3], f64) {
    let mut m = o.axes;
    let qfac = if m.determinant() < 0.0 {
        m.z_axis = -m.z_axis;
        -1.0
    } else {
        1.0
    };
    // m.col(c)[r] is row r, column c.
    let e = |r: usize, c: usize| m.col(c)[r];
    let trace = e(0, 0) + e(1, 1) + e(2, 2);
    let (a, b, c, d);
    if trace > 0.0 {
        let s = (1.0 + trace).sqrt() * 2.0;
        a = 0.25 * s;
        b = (e(2, 1) - e(1, 2)) / s;
        c = (e(0, 2) - e(2, 0)) / s;
        d = (e(1, 0) - e(0, 1)) / s;
    } else if e(0, 0) > e(1, 1) && e(0, 0) > e(2, 2) {
        let s = (1.0 + e(0, 0) - e(1, 1) - e(2, 2)).sqrt() * 2.0;
        a = (e(2, 1) - e(1, 2)) / s;
        b = 0.25 * s;
        c = (e(0, 1) + e(1, 0)) / s;
        d = (e(0, 2) + e(2, 0)) / s;
    } else if e(1, 1) > e(2, 2) {
        let s = (1.0 + e(1, 1) - e(0, 0) - e(2, 2)).sqrt() * 2.0;
        a = (e(0, 2) - e(2, 0)) / s;
        b = (e(0, 1) + e(1, 0)) / s;
        c = 0.25 * s;
        d = (e(1, 2) + e(2, 1)) / s;
    } else {
        let s = (1.0 + e(2, 2) - e(0, 0) - e(1, 1)).sqrt() * 2.0;
        a = (e(1, 0) - e(0, 1)) / s;
        b = (e(0, 2) + e(2, 0)) / s;
        c = (e(1, 2) + e(2, 1)) / s;
        d = 0.25 * s;
    }
    // nifti1.h keeps a >= 0 (the quaternion and its negative are the same
    // rotation).
    let sign = if a < 0.0 { -1.0 } else { 1.0 };
    ([b * sign, c * sign, d * sign], qfac)
}

/// An `f32` header value as the `f64` of its shortest decimal form, so that a
/// spacing written as `3.2` (stored as the nearest `f32`) reads back as
/// fit an `f32` (overflows, or rounds to 0).
pub fn write(path: &Path, vol: &Volume) -> Result<(), VolumeError> {
    write_samples(path, &FileVolume::from_volume(path, vol))
}

/// Writes the stored values of `vol` (any type), its rescale as
/// `scl_slope` / `scl_inter` (as `f32`; refused if they do not fit exactly)
/// and its orientation as both qform and sform (as `f32`, code 1).
pub fn write_samples(path: &Path, vol: &FileVolume) -> Result<(), VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let (datatype, bitpix) = match vol.samples.scalar() {
        ScalarType::U8 => (DT_UINT8, 8i16),
        ScalarType::I8 => (DT_INT8, 8),
        ScalarType::U16 => (DT_UINT16, 16),
        ScalarType::I16 => (DT_INT16, 16),
        ScalarType::F32 => (DT_FLOAT32, 32),
        ScalarType::I32 => (DT_INT32, 32),
        ScalarType::U32 => (DT_UINT32, 32),
        ScalarType::F64 => (DT_FLOAT64, 64),
    };
    let (slope, inter) = (vol.rescale.0 as f32, vol.rescale.1 as f32);
    if widen(slope) != vol.rescale.0 || widen(inter) != vol.rescale.1 {
        return Err(fmt(format!(
            "rescale {:?} does not fit NIfTI's f32 scl_slope / scl_inter exactly",
            vol.rescale
        )));
    }
    let gzip = path
        .file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.to_ascii_lowercase().ends_with(".gz"));

    let mut h = vec![0u8; MIN_VOX_OFFSET as usize];
    let mut put = |o: usize, bytes: &[u8]| h[o..o + bytes.len()].copy_from_slice(bytes);
    put(0, &(HEADER_BYTES as i32).to_le_bytes());
    let mut dim = [1i16; 8];
    dim[0] = 3;
    for a in 0..3 {
        dim[a + 1] = i16::try_from(vol.dims[a]).map_err(|_| {
            fmt(format!(
                "dims {}x{}x{} do not fit NIfTI-1 (at most {} per axis)",
                vol.dims[0],
                vol.dims[1],
                vol.dims[2],
                i16::MAX
            ))
        })?;
    }
    for (i, d) in dim.iter().enumerate() {
        put(OFF_DIM + 2 * i, &d.to_le_bytes());
    }
    put(OFF_DATATYPE, &datatype.to_le_bytes());
    put(OFF_BITPIX, &bitpix.to_le_bytes());
    let mut pixdim = [1.0f32; 8];
    for a in 0..3 {
        let s = vol.spacing[a] as f32;
        if !(s.is_finite() && s > 0.0) {
            return Err(fmt(format!(
                "spacing {:?} does not fit a NIfTI-1 f32 pixdim",
                vol.spacing[a]
            )));
        }
        pixdim[a + 1] = s;
    }
    for (i, p) in pixdim.iter().enumerate() {
        put(OFF_PIXDIM + 4 * i, &p.to_le_bytes());
    }
    put(OFF_VOX_OFFSET, &(MIN_VOX_OFFSET as f32).to_le_bytes());
    put(OFF_SCL_SLOPE, &slope.to_le_bytes());
    put(OFF_SCL_INTER, &inter.to_le_bytes());
    put(OFF_XYZT_UNITS, &[2]); // NIFTI_UNITS_MM
                               // Both forms, code 1 (NIFTI_XFORM_SCANNER_ANAT): the qform as the
                               // quaternion, the sform as the matrix with the spacing in it.
    let o = &vol.orientation;
    let ([b, c, d], qfac) = quaternion(o);
    put(OFF_PIXDIM, &(qfac as f32).to_le_bytes());
    put(OFF_QFORM_CODE, &1i16.to_le_bytes());
    put(OFF_SFORM_CODE, &1i16.to_le_bytes());
    for (i, q) in [b, c, d].into_iter().enumerate() {
        put(OFF_QUATERN_B + 4 * i, &(q as f32).to_le_bytes());
    }
    for a in 0..3 {
        put(OFF_QOFFSET_X + 4 * a, &(o.origin[a] as f32).to_le_bytes());
    }
    for r in 0..3 {
        for col in 0..3 {
            let v = o.axes.col(col)[r] * f64::from(pixdim[col + 1]);
            put(OFF_SROW_X + 16 * r + 4 * col, &(v as f32).to_le_bytes());
        }
        put(
            OFF_SROW_X + 16 * r + 12,
            &(o.origin[r] as f32).to_le_bytes(),
        );
    }
    put(OFF_DESCRIP, b"precast");
    put(OFF_MAGIC, b"n+1\0");
    // Bytes 348..352, the extension flag, stay 0: no extensions.

    let data = encode(&vol.samples, Endian::Little);
    let file = File::create(path).map_err(io_err(path))?;
    let mut out = BufWriter::new(file);
    if gzip {
        let mut encoder = GzEncoder::new(&mut out, Compression::default());
        encoder.write_all(&h).map_err(io_err(path))?;
        encoder.write_all(&data).map_err(io_err(path))?;
        encoder.finish().map_err(io_err(path))?;
    } else {
        out.write_all(&h).map_err(io_err(path))?;
        out.write_all(&data).map_err(io_err(path))?;
    }
    out.flush().map_err(io_err(path))
}
