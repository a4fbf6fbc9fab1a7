//! NIfTI-1 and NIfTI-2 single-file (`.nii`, and gzipped `.nii.gz`)
//! reader, and NIfTI-1 writer.
//!
//! NIfTI-1 is the neuroimaging format defined by the NIfTI Data Format
//! Working Group in `nifti1.h` (<https://nifti.nimh.nih.gov/nifti-1/>): a
//! fixed 348-byte binary header, a 4-byte extension flag, optional
//! extensions, then the voxels from byte `vox_offset` on, x fastest. There
//! is no byte-order field: a reader tells it from `sizeof_hdr`, which is 348
//! in the writer's byte order, and the voxels use the same order. A
//! `.nii.gz` file is the whole `.nii` gzip-compressed.
//!
//! The header is parsed here directly (it is a few fixed offsets, see
//! [`HEADER_BYTES`]) rather than through a crate. Only what `precast` needs
//! is read: magic `n+1` (single file), `dim[0] = 3` (or 4: one volume of
//! it, `frame`), `dim[1..=3]`, `datatype` 2 (`uint8`), 256 (`int8`), 512
//! (`uint16`), 4 (`int16`), 8 (`int32`), 768 (`uint32`), 16 (`float32`) or
//! 64 (`float64`) with a matching `bitpix`,
//! `pixdim[1..=3]` as spacing, `vox_offset`, and the value scaling
//! `scl_slope` / `scl_inter`, kept as the [`FileVolume`] rescale (so scaled
//! data needs a window in physical units, like any non-`u8`/`u16` data);
//! like the reference library `nifti1_io.c`, a non-finite slope or
//! intercept counts as 0, and a zero slope means "no scaling". The
//! orientation comes from the sform or the qform (`orientation`); units
//! are ignored, and of the intent only CIFTI-2's codes are read (to refuse
//! its matrices by name). The writer is `write`.
//!
//! NIfTI-2 (`nifti2.h`: `sizeof_hdr` 540, magic `n+2\0\r\n\x1a\n`, the same
//! fields as 64-bit integers and doubles at their own offsets) is read
//! into the same fields ([`Fields`]) and checked alike.
//!
//! Whether a file is gzipped is decided from its first two bytes (the gzip
//! magic), not its name. Sizes are validated before the data is read, the
//! plain file must be exactly `vox_offset` + voxel bytes long, and gzipped
//! data is read through a cap of one byte more than expected (see
//! [`super::nrrd`]), so neither a bad header nor a gzip bomb can make us
//! allocate more than the volume needs.

use std::fs::File;
use std::io::{self, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::Path;

use flate2::bufread::MultiGzDecoder;
use flate2::write::GzEncoder;
use flate2::Compression;

use super::body::{check_decoded_len, read_at_most, stream_err};
use super::raw::{read_block_region, DataOffset};
use super::{decode, encode, in_file, io_err, Endian, FileVolume, Region, ScalarType};
use crate::orientation::Orientation;
use crate::volume::{checked_voxel_count, Volume, VolumeError};
use glam::{DMat3, DVec3};

/// Size of the NIfTI-1 header (`sizeof_hdr`).
pub const HEADER_BYTES: usize = 348;

/// The smallest `vox_offset` of a single-file NIfTI-1: the header plus the
/// 4-byte extension flag.
pub const MIN_VOX_OFFSET: u64 = 352;

// Byte offsets of the header fields we use (nifti1.h, `nifti_1_header`).
const OFF_DIM: usize = 40; // short dim[8]
const OFF_INTENT_CODE: usize = 68; // short intent_code
const OFF_DATATYPE: usize = 70; // short datatype
const OFF_BITPIX: usize = 72; // short bitpix
const OFF_PIXDIM: usize = 76; // float pixdim[8]
const OFF_VOX_OFFSET: usize = 108; // float vox_offset
const OFF_SCL_SLOPE: usize = 112; // float scl_slope
const OFF_SCL_INTER: usize = 116; // float scl_inter
const OFF_XYZT_UNITS: usize = 123; // char xyzt_units
const OFF_DESCRIP: usize = 148; // char descrip[80]
const OFF_QFORM_CODE: usize = 252; // short qform_code
const OFF_SFORM_CODE: usize = 254; // short sform_code
const OFF_QUATERN_B: usize = 256; // float quatern_b, quatern_c, quatern_d
const OFF_QOFFSET_X: usize = 268; // float qoffset_x, qoffset_y, qoffset_z
const OFF_SROW_X: usize = 280; // float srow_x[4], srow_y[4], srow_z[4]
const OFF_MAGIC: usize = 344; // char magic[4]

/// `datatype` codes (nifti1.h `NIFTI_TYPE_*`).
const DT_UINT8: i16 = 2;
const DT_INT16: i16 = 4;
const DT_FLOAT32: i16 = 16;
const DT_INT8: i16 = 256;
const DT_UINT16: i16 = 512;
const DT_INT32: i16 = 8;
const DT_FLOAT64: i16 = 64;
const DT_UINT32: i16 = 768;

/// What the header says about the voxels.
struct Header {
    endian: Endian,
    dims: [u32; 3],
    /// Volumes along dim[4] (1 for a 3-D file).
    frames: u32,
    /// The volume read: its data starts `frame` volumes after vox_offset.
    frame: u32,
    scalar: ScalarType,
    spacing: [f64; 3],
    vox_offset: u64,
    rescale: (f64, f64),
    orientation: Orientation,
}

/// Reads a NIfTI-1 single-file volume, plain (`.nii`) or gzipped
/// (`.nii.gz`; detected from the content).
///
/// Errors ([`VolumeError::Format`] or [`VolumeError::Io`], naming the file):
/// a header that is not NIfTI-1 (`sizeof_hdr`, magic), unsupported
/// dimensionality, datatype or scaling, invalid dims, spacing or
/// `vox_offset`, data of the wrong length, a corrupt gzip stream, or any
/// I/O failure.
pub fn read(path: &Path) -> Result<Volume, VolumeError> {
    load(path)?.to_volume(None, None)
}

/// Like [`read`], without converting the values (any supported datatype,
/// with `scl_slope` / `scl_inter` as the rescale).
pub fn load(path: &Path) -> Result<FileVolume, VolumeError> {
    load_frame(path, None)
}

/// Like [`load`], volume `frame` (from 0) of a 4-D file (dim[0] = 4:
/// fMRI, DWI, dynamic series); `None` for a 3-D file. A 4-D file with more
/// than one volume needs a frame, and a frame beyond dim[4] is refused.
pub fn load_frame(path: &Path, frame: Option<u32>) -> Result<FileVolume, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let mut file = File::open(path).map_err(io_err(path))?;
    let file_len = file.metadata().map_err(io_err(path))?.len();
    let mut start = [0u8; 2];
    let gzipped = file_len >= 2 && {
        file.read_exact(&mut start).map_err(io_err(path))?;
        file.seek(SeekFrom::Start(0)).map_err(io_err(path))?;
        start == [0x1f, 0x8b]
    };

    if !gzipped {
        if file_len < HEADER_BYTES as u64 {
            return Err(fmt(format!(
                "file is {file_len} bytes, shorter than the {HEADER_BYTES}-byte NIfTI-1 header"
            )));
        }
        let mut raw = vec![0u8; HEADER_BYTES];
        file.read_exact(&mut raw).map_err(io_err(path))?;
        if version(path, &raw)?.0 == 2 {
            if file_len < HEADER2_BYTES as u64 {
                return Err(fmt(format!(
                    "file is {file_len} bytes, shorter than the {HEADER2_BYTES}-byte NIfTI-2 header"
                )));
            }
            raw.resize(HEADER2_BYTES, 0);
            file.read_exact(&mut raw[HEADER_BYTES..])
                .map_err(io_err(path))?;
        }
        let h = parse_header(path, &raw, frame)?;
        if h.vox_offset > file_len {
            return Err(fmt(format!(
                "vox_offset {} is beyond the end of the file ({file_len} bytes)",
                h.vox_offset
            )));
        }
        drop(file);
        // The frames are one block of nz x frames slices: its length is
        // checked whole and the frame's slices alone are read.
        let [nx, ny, nz] = h.dims;
        let all = [nx, ny, nz.saturating_mul(h.frames)];
        let region = Region {
            start: [0, 0, nz * h.frame],
            size: h.dims,
        };
        let mut v = read_block_region(
            path,
            all,
            h.scalar,
            h.endian,
            h.spacing,
            DataOffset::At(h.vox_offset),
            (h.frames > 1).then_some(&region),
        )?;
        v.rescale = h.rescale;
        v.orientation = h.orientation;
        return Ok(v);
    }

    let mut decoder = MultiGzDecoder::new(BufReader::new(file));
    let mut raw =
        read_at_most(&mut decoder, HEADER_BYTES as u64).map_err(stream_err(path, "gzip"))?;
    if raw.len() < HEADER_BYTES {
        return Err(fmt(format!(
            "gzip data decompresses to {} bytes, shorter than the {HEADER_BYTES}-byte \
             NIfTI-1 header",
            raw.len()
        )));
    }
    if version(path, &raw)?.0 == 2 {
        let more = read_at_most(&mut decoder, (HEADER2_BYTES - HEADER_BYTES) as u64)
            .map_err(stream_err(path, "gzip"))?;
        raw.extend(more);
        if raw.len() < HEADER2_BYTES {
            return Err(fmt(format!(
                "gzip data decompresses to {} bytes, shorter than the {HEADER2_BYTES}-byte \
                 NIfTI-2 header",
                raw.len()
            )));
        }
    }
    let h = parse_header(path, &raw, frame)?;
    // Cannot overflow: the voxel count was checked against MAX_VOXELS.
    let data_bytes =
        checked_voxel_count(h.dims).map_err(|e| in_file(path, e))? * h.scalar.size_bytes();
    let skip = h.vox_offset - raw.len() as u64 + u64::from(h.frame) * data_bytes;
    let skipped = io::copy(&mut (&mut decoder).take(skip), &mut io::sink())
        .map_err(stream_err(path, "gzip"))?;
    if skipped < skip {
        return Err(fmt(format!(
            "vox_offset {} is beyond the end of the decompressed data ({} bytes)",
            h.vox_offset,
            raw.len() as u64 + skipped
        )));
    }
    // The last volume must end the stream; an earlier one is followed by
    // the rest.
    let more = u64::from(h.frame + 1 == h.frames);
    let bytes = read_at_most(&mut decoder, data_bytes + more).map_err(stream_err(path, "gzip"))?;
    check_decoded_len(
        path,
        bytes.len(),
        h.dims,
        h.scalar,
        "voxel data after vox_offset",
    )?;
    let mut v = FileVolume::new(
        path,
        h.dims,
        h.spacing,
        decode(&bytes, h.scalar, h.endian),
        h.rescale,
    )?;
    v.orientation = h.orientation;
    Ok(v)
}

/// Size of the NIfTI-2 header.
pub const HEADER2_BYTES: usize = 540;

/// Validates header `h` of `path` (348 bytes of NIfTI-1 or 540 of
/// NIfTI-2) and extracts what we use, for volume `frame` of a 4-D file.
fn parse_header(path: &Path, h: &[u8], frame: Option<u32>) -> Result<Header, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let (version, endian) = version(path, h)?;
    let (magic, min_offset): (&[u8], u64) = if version == 1 {
        (&h[OFF_MAGIC..OFF_MAGIC + 4], MIN_VOX_OFFSET)
    } else {
        (&h[4..12], HEADER2_BYTES as u64 + 4)
    };
    match magic {
        b"n+1\0" | b"n+2\0\r\n\x1a\n" => {}
        b"ni1\0" | b"ni2\0\r\n\x1a\n" => {
            return Err(fmt(format!(
                "magic ni{version}: two-file NIfTI-{version} (.hdr + .img) is not supported; \
                 use a single-file .nii"
            )))
        }
        other => {
            return Err(fmt(format!(
                "bad magic {:?} (expected \"n+{version}\"): not a single-file NIfTI-{version} \
                 (an ANALYZE 7.5 header?)",
                String::from_utf8_lossy(other)
            )))
        }
    }
    let fl = fields(h, version, endian);

    // CIFTI-2 (intent codes 3000-3099, NIFTI_INTENT_CONNECTIVITY_* and
    // the like) stores matrices over brainordinates in dims 5 and up.
    if (3000..=3099).contains(&fl.intent_code) {
        return Err(fmt(format!(
            "intent_code {}: a CIFTI-2 matrix (over brainordinates, in dim[5] and up), not an \
             image of a patient's volume; precast reads images",
            fl.intent_code
        )));
    }
    let dim = |i: usize| fl.dim[i];
    let (ndim, dim4) = (dim(0), dim(4));
    let frames = match ndim {
        3 => 1,
        4 => u32::try_from(dim4)
            .ok()
            .filter(|&n| n >= 1)
            .ok_or_else(|| fmt(format!("dim[4] = {dim4} is not a volume count >= 1")))?,
        _ => {
            return Err(fmt(format!(
                "dim[0] = {ndim}: precast reads 3-D volumes and the volumes of 4-D files \
                 (dim[0] = 3 or 4)"
            )))
        }
    };
    let frame = match frame {
        None if frames > 1 => {
            return Err(fmt(format!(
                "dim[0] = 4 with dim[4] = {frames} volumes: choose one with `frame = N` \
                 (0..={}) in the scene's [volume] table (or --frame N)",
                frames - 1
            )))
        }
        None => 0,
        Some(f) if f >= frames => {
            return Err(fmt(format!(
                "frame = {f} is beyond the file's {frames} volume(s) (dim[4]; frames count from 0)"
            )))
        }
        Some(f) => f,
    };
    let mut dims = [0u32; 3];
    for (a, d) in dims.iter_mut().enumerate() {
        let v = dim(a + 1);
        *d = u32::try_from(v)
            .ok()
            .filter(|&v| v > 0)
            .ok_or_else(|| fmt(format!("dim[{}] = {v} is not a size >= 1", a + 1)))?;
    }
    checked_voxel_count(dims).map_err(|e| in_file(path, e))?;

    let (datatype, bitpix) = (fl.datatype, fl.bitpix);
    let (scalar, bits) = match datatype {
        DT_UINT8 => (ScalarType::U8, 8),
        DT_INT8 => (ScalarType::I8, 8),
        DT_UINT16 => (ScalarType::U16, 16),
        DT_INT16 => (ScalarType::I16, 16),
        DT_FLOAT32 => (ScalarType::F32, 32),
        DT_INT32 => (ScalarType::I32, 32),
        DT_UINT32 => (ScalarType::U32, 32),
        DT_FLOAT64 => (ScalarType::F64, 64),
        other => {
            return Err(fmt(format!(
                "unsupported NIfTI datatype {other}{} (precast reads 2 uint8, 256 int8, \
                 512 uint16, 4 int16, 8 int32, 768 uint32, 16 float32 and 64 float64)",
                datatype_name(other)
            )))
        }
    };
    if bitpix != bits {
        return Err(fmt(format!(
            "bitpix {bitpix} does not match datatype {datatype} ({bits} bits per voxel)"
        )));
    }

    let mut spacing = [0.0f64; 3];
    for (a, s) in spacing.iter_mut().enumerate() {
        let v = fl.pixdim[a + 1];
        if !(v.is_finite() && v > 0.0) {
            return Err(fmt(format!(
                "pixdim[{}] = {v} is not a finite spacing > 0",
                a + 1
            )));
        }
        *s = v;
    }

    let offset = fl.vox_offset;
    if !(offset.is_finite() && offset.fract() == 0.0 && offset >= min_offset as f64) {
        return Err(fmt(format!(
            "vox_offset {offset} is invalid (it must be a whole number of bytes >= \
             {min_offset})"
        )));
    }
    // Saturates for absurd values, which then fail the length checks.
    let vox_offset = offset as u64;

    let finite_or_zero = |v: f64| if v.is_finite() { v } else { 0.0 };
    let (s, i) = (finite_or_zero(fl.scl.0), finite_or_zero(fl.scl.1));
    let rescale = if s == 0.0 { (1.0, 0.0) } else { (s, i) };

    let orientation = orientation(&fl).map_err(fmt)?;
    Ok(Header {
        frames,
        frame,
        endian,
        dims,
        scalar,
        spacing,
        vox_offset,
        rescale,
        orientation,
    })
}

/// The orientation of a header, with the precedence nibabel's
/// `get_best_affine` uses: the sform where `sform_code > 0` (its columns'
/// directions; the spacing stays `pixdim`), else the qform where
/// `qform_code > 0` (the quaternion `b, c, d` with `a = sqrt(1 - b^2 -
/// c^2 - d^2)`, `qfac = pixdim[0]` reversing k when -1, as nifti1.h
/// defines it), else nifti1.h's method 1: axes along R, A, S from the
/// origin.
fn orientation(fl: &Fields) -> Result<Orientation, String> {
    let (qform, sform) = (fl.qform_code, fl.sform_code);
    if sform > 0 {
        let [x, y, z] = fl.srow;
        if !x.iter().chain(&y).chain(&z).all(|v| v.is_finite()) {
            return Err("the sform (srow_x, srow_y, srow_z) is not finite".to_string());
        }
        let axes = [0, 1, 2].map(|c| DVec3::new(x[c], y[c], z[c]));
        return Orientation::new(axes, DVec3::new(x[3], y[3], z[3]))
            .map_err(|e| format!("sform (sform_code {sform}): {e}"));
    }
    if qform > 0 {
        let [b, c, d] = fl.quatern;
        let offset = DVec3::from_array(fl.qoffset);
        let sum = b * b + c * c + d * d;
        // An f32 unit quaternion's b, c, d may sum to just over 1 (a = 0
        // within rounding, as nifti1_io.c allows); further is no rotation.
        if !(sum.is_finite() && sum <= 1.0 + 1e-5 && offset.is_finite()) {
            return Err(format!(
                "qform quaternion (b, c, d) = ({}, {}, {}) is out of range: b^2 + c^2 + d^2 = \
                 {sum:.6} exceeds 1, or the quaternion or qoffset is not finite",
                b as f32, c as f32, d as f32
            ));
        }
        let a = (1.0 - sum).max(0.0).sqrt();
        let qfac = if fl.pixdim[0] < 0.0 { -1.0 } else { 1.0 };
        let r = DMat3::from_cols(
            DVec3::new(
                a * a + b * b - c * c - d * d,
                2.0 * (b * c + a * d),
                2.0 * (b * d - a * c),
            ),
            DVec3::new(
                2.0 * (b * c - a * d),
                a * a + c * c - b * b - d * d,
                2.0 * (c * d + a * b),
            ),
            DVec3::new(
                2.0 * (b * d + a * c),
                2.0 * (c * d - a * b),
                a * a + d * d - c * c - b * b,
            ) * qfac,
        );
        return Orientation::new([r.x_axis, r.y_axis, r.z_axis], offset)
            .map_err(|e| format!("qform (qform_code {qform}): {e}"));
    }
    Ok(Orientation::default())
}

/// `3.2`, not `3.2000000476837158`.
fn widen(v: f32) -> f64 {
    v.to_string().parse::<f64>().unwrap_or(f64::from(v))
}

/// `" (name)"` for the nifti1.h datatype codes, for error messages.
fn datatype_name(code: i16) -> &'static str {
    match code {
        0 => " (unknown)",
        1 => " (binary)",
        4 => " (int16)",
        8 => " (int32)",
        16 => " (float32)",
        32 => " (complex64)",
        64 => " (float64)",
        128 => " (rgb24)",
        256 => " (int8)",
        768 => " (uint32)",
        1024 => " (int64)",
        1280 => " (uint64)",
        1536 => " (float128)",
        1792 => " (complex128)",
        2048 => " (complex256)",
        2304 => " (rgba32)",
        _ => "",
    }
}

/// Writes `vol` as a little-endian single-file NIfTI-1: gzipped if the file
/// name ends in `.gz` (normally `NAME.nii.gz`, any case), else plain
/// (`NAME.nii`). The voxels are `uint8` (datatype 2) if `vol.bits == 8`, else
/// `uint16` (512), from `vox_offset` 352, with no extensions, no scaling,
/// spacing in `pixdim[1..=3]` (as `f32`, units mm) and the default
/// orientation (axes along R, A, S from the origin) in qform and sform.
///
/// Errors if a dimension exceeds the format's 32767 or a spacing does not
mod header;
mod write;

use header::{fields, version, Fields};
pub use write::{write, write_samples};

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn widen_keeps_decimal_spacing() {
        assert_eq!(widen(3.2), 3.2);
        assert_eq!(widen(0.5), 0.5);
        assert_eq!(widen(1.0e-3), 1.0e-3);
        // Always the same f32 again.
        for v in [f32::MAX, f32::MIN_POSITIVE, 3.2000003, 1.0 / 3.0] {
            assert_eq!(widen(v) as f32, v);
        }
    }

    #[test]
    fn header_offsets_match_nifti1_h() {
        // The layout of nifti_1_header: the fields we use are where the C
        // struct puts them (no padding; every field is naturally aligned).
        assert_eq!(OFF_DIM, 4 + 10 + 18 + 4 + 2 + 1 + 1);
        assert_eq!(OFF_DATATYPE, OFF_DIM + 16 + 3 * 4 + 2);
        assert_eq!(OFF_PIXDIM, OFF_BITPIX + 2 + 2);
        assert_eq!(OFF_VOX_OFFSET, OFF_PIXDIM + 32);
        assert_eq!(OFF_XYZT_UNITS, OFF_SCL_INTER + 4 + 2 + 1);
        assert_eq!(OFF_DESCRIP, OFF_XYZT_UNITS + 1 + 4 * 4 + 2 * 4);
        assert_eq!(
            OFF_MAGIC,
            OFF_DESCRIP + 80 + 24 + 2 * 2 + 6 * 4 + 12 * 4 + 16
        );
        assert_eq!(OFF_MAGIC + 4, HEADER_BYTES);
    }
}
