//! Headerless raw volume files.
//!
//! A raw file is just voxels, x fastest, then y, then z, optionally after a
//! fixed-size header to skip. Nothing in the file describes it, so the
//! caller supplies a [`RawSpec`]; the reader then insists that the file is
//! *exactly* `header_bytes + voxels * element size` long, because a raw file
//! of the wrong length almost always means wrong dims or type, and reading it
//! anyway gives a silently sheared image.
//!
//! Sizes are validated (overflow-checked, against [`Volume::MAX_VOXELS`] and
//! against the file length) before any buffer is allocated, so a bogus spec
//! such as 100000^3 fails at once. The block reader here is shared with the
//! MetaImage, NRRD and NIfTI readers.

use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::body::decoded;
use super::{encode, in_file, io_err, Endian, FileVolume, Region, ScalarType};
use crate::volume::{check_spacing, checked_voxel_count, Volume, VolumeError};

/// How to interpret a headerless raw file.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
pub struct RawSpec {
    /// Number of voxels along x, y, z.
    pub dims: [u32; 3],
    /// Element type of each voxel.
    pub scalar: ScalarType,
    /// Byte order of multi-byte elements (ignored for 8-bit types).
    pub endian: Endian,
    /// Distance between voxel centres along x, y, z (finite, > 0).
    pub spacing: [f64; 3],
    /// Bytes to skip at the start of the file before the voxels.
    #[serde(default)]
    pub header_bytes: u64,
}

/// Where the voxel block starts in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum DataOffset {
    /// At this byte offset; the file must end exactly where the block does.
    At(u64),
    /// The block is the last bytes of the file (MetaImage `HeaderSize = -1`).
    FromEnd,
}

/// Reads a raw volume described by `spec`. The resulting volume has
/// `bits = 8` for [`ScalarType::U8`] and `16` for [`ScalarType::U16`];
/// other types need a window ([`load`] + [`FileVolume::to_volume`]).
///
/// Errors ([`VolumeError::Format`] or [`VolumeError::Io`], naming the file):
/// invalid dims or spacing (checked before the file is touched), a file
/// length other than `header_bytes + voxels * element size` (the message
/// gives both), or any I/O failure.
pub fn read(path: &Path, spec: &RawSpec) -> Result<Volume, VolumeError> {
    load(path, spec)?.to_volume(None, None)
}

/// Like [`read`], without converting the values (any [`ScalarType`]).
pub fn load(path: &Path, spec: &RawSpec) -> Result<FileVolume, VolumeError> {
    load_region(path, spec, None)
}

/// Like [`load`], only the voxels of `region` (read row by row; the rest of
/// the file is not read).
pub fn load_region(
    path: &Path,
    spec: &RawSpec,
    region: Option<&Region>,
) -> Result<FileVolume, VolumeError> {
    read_block_region(
        path,
        spec.dims,
        spec.scalar,
        spec.endian,
        spec.spacing,
        DataOffset::At(spec.header_bytes),
        region,
    )
}

/// The [`super::Probe`] of a raw file described by `spec` (its length is
/// checked when a box is read).
pub fn probe(path: &Path, spec: &RawSpec) -> super::Probe {
    let block = super::Block {
        data_path: path.to_path_buf(),
        endian: spec.endian,
        offset: DataOffset::At(spec.header_bytes),
    };
    super::Probe::of(path, spec.dims, spec.spacing, spec.scalar, Some(block))
}

/// The voxel count of a file's `dims`, which only has to fit in u64 when
/// a region of it is read (the region is what must fit in memory).
pub(crate) fn file_voxel_count(
    path: &Path,
    dims: [u32; 3],
    region: Option<&Region>,
) -> Result<u64, VolumeError> {
    match region {
        None => checked_voxel_count(dims).map_err(|e| in_file(path, e)),
        Some(r) => {
            if dims.contains(&0) {
                return Err(in_file(path, checked_voxel_count(dims).unwrap_err()));
            }
            r.check(path, dims)?;
            checked_voxel_count(r.size).map_err(|e| in_file(path, e))?;
            dims.iter()
                .try_fold(1u64, |acc, &d| acc.checked_mul(u64::from(d)))
                .ok_or_else(|| VolumeError::Format {
                    path: path.to_path_buf(),
                    msg: format!(
                        "dims {}x{}x{} overflow a 64-bit voxel count",
                        dims[0], dims[1], dims[2]
                    ),
                })
        }
    }
}

/// The block reader shared by raw, MetaImage, NRRD and NIfTI data: the
/// voxels of `region` only (all of them for `None`) of the block of `dims`
/// at `offset` of `path`, whose length must be exactly the block's.
pub(crate) fn read_block_region(
    path: &Path,
    dims: [u32; 3],
    scalar: ScalarType,
    endian: Endian,
    spacing: [f64; 3],
    offset: DataOffset,
    region: Option<&Region>,
) -> Result<FileVolume, VolumeError> {
    let voxels = file_voxel_count(path, dims, region)?;
    check_spacing(spacing).map_err(|e| in_file(path, e))?;
    let format = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let data_bytes = voxels
        .checked_mul(scalar.size_bytes())
        .ok_or_else(|| format(format!("{voxels} voxels overflow the file size")))?;

    let mut file = File::open(path).map_err(io_err(path))?;
    let file_len = file.metadata().map_err(io_err(path))?.len();
    let describe = || {
        format!(
            "{} voxels ({}x{}x{}) of {} bytes = {} data bytes",
            voxels,
            dims[0],
            dims[1],
            dims[2],
            scalar.size_bytes(),
            data_bytes
        )
    };
    let start = match offset {
        DataOffset::At(header) => {
            let expected = header
                .checked_add(data_bytes)
                .ok_or_else(|| format(format!("header size {header} + data size overflows u64")))?;
            if file_len != expected {
                let what = if file_len < expected {
                    "file is truncated"
                } else {
                    "file is longer than expected"
                };
                return Err(format(format!(
                    "{what}: expected {expected} bytes ({header} header bytes + {}), \
                     but the file has {file_len} bytes",
                    describe()
                )));
            }
            header
        }
        DataOffset::FromEnd => file_len.checked_sub(data_bytes).ok_or_else(|| {
            format(format!(
                "file is truncated: expected at least {data_bytes} bytes ({}), \
                 but the file has {file_len} bytes",
                describe()
            ))
        })?,
    };

    if let Some(r) = region {
        // Row by row: a row of the box is contiguous in the file.
        let es = scalar.size_bytes();
        let row_bytes = u64::from(r.size[0]) * es;
        let count = checked_voxel_count(r.size).map_err(|e| in_file(path, e))?;
        let mut bytes = Vec::with_capacity((count * es) as usize);
        let mut row = vec![0u8; row_bytes as usize];
        for z in r.start[2]..r.start[2] + r.size[2] {
            for y in r.start[1]..r.start[1] + r.size[1] {
                let voxel = u64::from(r.start[0])
                    + u64::from(dims[0]) * (u64::from(y) + u64::from(dims[1]) * u64::from(z));
                file.seek(SeekFrom::Start(start + voxel * es))
                    .map_err(io_err(path))?;
                file.read_exact(&mut row).map_err(io_err(path))?;
                bytes.extend_from_slice(&row);
            }
        }
        // A box of a file with no stored orientation lies where the crop
        // of the whole would (its first voxel's place as the origin).
        let mut v = decoded(path, r.size, spacing, scalar, endian, &bytes)?;
        v.orientation = crate::orientation::Orientation::default().cropped(r.start, spacing);
        return Ok(v);
    }
    // The length check above bounds the allocation by the real file size.
    let len = usize::try_from(data_bytes)
        .map_err(|_| format(format!("{data_bytes} data bytes do not fit in memory")))?;
    let mut bytes = vec![0u8; len];
    file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
    file.read_exact(&mut bytes).map_err(io_err(path))?;
    decoded(path, dims, spacing, scalar, endian, &bytes)
}

/// Writes the voxels of `vol` (no header) as 8-bit if `vol.bits == 8`,
/// else as 16-bit with the given byte order.
pub fn write(path: &Path, vol: &Volume, endian: Endian) -> Result<(), VolumeError> {
    write_samples(path, &FileVolume::from_volume(path, vol), endian)
}

/// Writes the stored values of `vol` (any type, no header) with the given
/// byte order. A raw file has nowhere to keep a rescale, so a non-identity
/// one is refused rather than lost.
pub fn write_samples(path: &Path, vol: &FileVolume, endian: Endian) -> Result<(), VolumeError> {
    if vol.rescale != (1.0, 0.0) {
        return Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: "a raw file cannot record a value rescale".to_string(),
        });
    }
    std::fs::write(path, encode(&vol.samples, endian)).map_err(io_err(path))
}
