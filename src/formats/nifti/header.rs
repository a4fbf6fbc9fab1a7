//! The fields of a NIfTI-1 or NIfTI-2 header, read at their offsets in
//! either byte order.

use super::*;

/// The fields of a NIfTI-1 or NIfTI-2 header precast uses, widened to the
/// NIfTI-2 types (f32 fields of NIfTI-1 through [`widen`] where they are
/// lengths or the rescale, exactly otherwise).
pub(super) struct Fields {
    pub(super) dim: [i64; 8],
    pub(super) datatype: i16,
    pub(super) bitpix: i16,
    pub(super) pixdim: [f64; 8],
    pub(super) vox_offset: f64,
    pub(super) scl: (f64, f64),
    pub(super) qform_code: i32,
    pub(super) sform_code: i32,
    pub(super) quatern: [f64; 3],
    pub(super) qoffset: [f64; 3],
    pub(super) srow: [[f64; 4]; 3],
    pub(super) intent_code: i32,
}

/// The header's version (1 or 2) and byte order, from `sizeof_hdr` (the
/// first 4 bytes of `h`), or the error naming what it is.
pub(super) fn version(path: &Path, h: &[u8]) -> Result<(u8, Endian), VolumeError> {
    let w = [h[0], h[1], h[2], h[3]];
    let (le, be) = (i32::from_le_bytes(w), i32::from_be_bytes(w));
    for (n, v) in [(HEADER_BYTES as i32, 1), (HEADER2_BYTES as i32, 2)] {
        if le == n {
            return Ok((v, Endian::Little));
        }
        if be == n {
            return Ok((v, Endian::Big));
        }
    }
    Err(VolumeError::Format {
        path: path.to_path_buf(),
        msg: format!(
            "sizeof_hdr is {le} (expected {HEADER_BYTES} for NIfTI-1 or {HEADER2_BYTES} for \
             NIfTI-2, in either byte order): not a NIfTI file"
        ),
    })
}

/// Reads the fields of header `h` (348 bytes for version 1, 540 for 2).
pub(super) fn fields(h: &[u8], v: u8, endian: Endian) -> Fields {
    let bytes = |o: usize, n: usize| {
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(&h[o..o + n]);
        if endian == Endian::Big {
            b[..n].reverse();
        }
        b
    };
    let i16_at = |o: usize| {
        let b = bytes(o, 2);
        i16::from_le_bytes([b[0], b[1]])
    };
    let i32_at = |o: usize| {
        let b = bytes(o, 4);
        i32::from_le_bytes([b[0], b[1], b[2], b[3]])
    };
    let f32_at = |o: usize| {
        let b = bytes(o, 4);
        f32::from_le_bytes([b[0], b[1], b[2], b[3]])
    };
    let i64_at = |o: usize| i64::from_le_bytes(bytes(o, 8));
    let f64_at = |o: usize| f64::from_le_bytes(bytes(o, 8));
    if v == 1 {
        let f = |o: usize| f64::from(f32_at(o));
        Fields {
            dim: std::array::from_fn(|i| i64::from(i16_at(OFF_DIM + 2 * i))),
            datatype: i16_at(OFF_DATATYPE),
            bitpix: i16_at(OFF_BITPIX),
            pixdim: std::array::from_fn(|i| widen(f32_at(OFF_PIXDIM + 4 * i))),
            vox_offset: f(OFF_VOX_OFFSET),
            scl: (widen(f32_at(OFF_SCL_SLOPE)), widen(f32_at(OFF_SCL_INTER))),
            qform_code: i32::from(i16_at(OFF_QFORM_CODE)),
            sform_code: i32::from(i16_at(OFF_SFORM_CODE)),
            quatern: std::array::from_fn(|i| f(OFF_QUATERN_B + 4 * i)),
            qoffset: std::array::from_fn(|i| f(OFF_QOFFSET_X + 4 * i)),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f(OFF_SROW_X + 16 * r + 4 * c))),
            intent_code: i32::from(i16_at(OFF_INTENT_CODE)),
        }
    } else {
        // nifti2.h `nifti_2_header`.
        Fields {
            dim: std::array::from_fn(|i| i64_at(16 + 8 * i)),
            datatype: i16_at(12),
            bitpix: i16_at(14),
            pixdim: std::array::from_fn(|i| f64_at(104 + 8 * i)),
            vox_offset: i64_at(168) as f64,
            scl: (f64_at(176), f64_at(184)),
            qform_code: i32_at(344),
            sform_code: i32_at(348),
            quatern: std::array::from_fn(|i| f64_at(352 + 8 * i)),
            qoffset: std::array::from_fn(|i| f64_at(376 + 8 * i)),
            srow: std::array::from_fn(|r| std::array::from_fn(|c| f64_at(400 + 32 * r + 8 * c))),
            intent_code: i32_at(504),
        }
    }
}
