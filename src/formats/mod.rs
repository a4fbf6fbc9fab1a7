//! Volume file readers and writers.
//!
//! Supported: headerless raw files ([`raw`]), whose layout the caller must
//! describe with a [`raw::RawSpec`]; MetaImage (`.mhd` header + data file, or
//! `.mha` with the data after the header; [`mhd`]); NRRD (`.nrrd` attached or
//! `.nhdr` detached, raw or gzip; [`nrrd`]); NIfTI-1 (`.nii`, `.nii.gz`;
//! [`nifti`]). All read 8- and 16-bit unsigned voxels.
//!
//! The readers reduce to one primitive, decoding a block of bytes of a
//! given [`ScalarType`] and [`Endian`] into `u16` voxels; new element types
//! (i8, i16, f32...) are meant to be added by extending [`ScalarType`] and
//! [`decode`], not by touching the readers. Every error names the file.

pub mod mhd;
pub mod nifti;
pub mod nrrd;
pub mod raw;

use std::path::Path;

use crate::volume::{Volume, VolumeError};

/// Element type of the voxels in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    /// Unsigned 8-bit integer (MetaImage `MET_UCHAR`).
    U8,
    /// Unsigned 16-bit integer (MetaImage `MET_USHORT`).
    U16,
}

impl ScalarType {
    /// Bytes per voxel in the file.
    pub fn size_bytes(self) -> u64 {
        match self {
            ScalarType::U8 => 1,
            ScalarType::U16 => 2,
        }
    }

    /// Stored precision of a [`Volume`] read from this type.
    pub fn bits(self) -> u8 {
        match self {
            ScalarType::U8 => 8,
            ScalarType::U16 => 16,
        }
    }

    /// The type that stores a volume of `bits` precision without loss.
    pub fn for_bits(bits: u8) -> Option<ScalarType> {
        match bits {
            8 => Some(ScalarType::U8),
            16 => Some(ScalarType::U16),
            _ => None,
        }
    }
}

/// Byte order of multi-byte voxels in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Endian {
    /// Least significant byte first.
    Little,
    /// Most significant byte first.
    Big,
}

/// Decodes `bytes` (whose length must be a multiple of the element size)
/// into voxel values.
pub fn decode(bytes: &[u8], scalar: ScalarType, endian: Endian) -> Vec<u16> {
    match scalar {
        ScalarType::U8 => bytes.iter().map(|&b| u16::from(b)).collect(),
        ScalarType::U16 => bytes
            .chunks_exact(2)
            .map(|c| match endian {
                Endian::Little => u16::from_le_bytes([c[0], c[1]]),
                Endian::Big => u16::from_be_bytes([c[0], c[1]]),
            })
            .collect(),
    }
}

/// Encodes voxel values as `scalar` with the given byte order. Values must
/// fit `scalar` (they do for a [`Volume`] whose `bits` match it).
pub fn encode(data: &[u16], scalar: ScalarType, endian: Endian) -> Vec<u8> {
    match scalar {
        ScalarType::U8 => data.iter().map(|&v| v as u8).collect(),
        ScalarType::U16 => data
            .iter()
            .flat_map(|&v| match endian {
                Endian::Little => v.to_le_bytes(),
                Endian::Big => v.to_be_bytes(),
            })
            .collect(),
    }
}

/// Reads a volume, choosing the format by file name (any case): `.mhd` and
/// `.mha` go to [`mhd::read`], `.nrrd` and `.nhdr` to [`nrrd::read`], `.nii`
/// and `.nii.gz` to [`nifti::read`]. Anything else is an error, since a
/// headerless raw file cannot be read without its dims, type, byte order
/// and spacing: use [`raw::read`] with a [`raw::RawSpec`] for those.
pub fn read_path(path: &Path) -> Result<Volume, VolumeError> {
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if name.ends_with(".nii.gz") {
        return nifti::read(path);
    }
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("mhd") | Some("mha") => mhd::read(path),
        Some("nrrd") | Some("nhdr") => nrrd::read(path),
        Some("nii") => nifti::read(path),
        _ => Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: "unrecognised volume file extension (expected .mhd, .mha, .nrrd, \
                  .nhdr, .nii or .nii.gz); for a headerless raw file give its raw \
                  parameters (dims, scalar type, endianness, spacing, header bytes)"
                .to_string(),
        }),
    }
}

/// Turns a validation failure of data read from `path` into a
/// [`VolumeError::Format`] naming the file, so that reader errors always
/// say which file is at fault.
pub(crate) fn in_file(path: &Path, err: VolumeError) -> VolumeError {
    match err {
        VolumeError::Invalid(msg) => VolumeError::Format {
            path: path.to_path_buf(),
            msg,
        },
        other => other,
    }
}

/// An [`VolumeError::Io`] for `path`.
pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> VolumeError + '_ {
    move |cause| VolumeError::Io {
        path: path.to_path_buf(),
        cause,
    }
}
