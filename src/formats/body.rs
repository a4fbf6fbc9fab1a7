//! The voxel body behind a header (MetaImage, NRRD): where it lies, and
//! the one way both formats read it, whole or one box: uncompressed data
//! row by row from its offset (the whole file may then exceed
//! [`crate::volume::Volume::MAX_VOXELS`]: only the box must not), compressed data
//! decompressed whole through a stream capped at the voxel bytes, then
//! cropped. A [`Probe`] keeps an uncompressed body's place so that
//! `source` can stream a file larger than host memory box by box.
//!
//! The capped-stream helpers are shared with the NIfTI reader.

use std::io::{self, Read};
use std::path::{Path, PathBuf};

use super::raw::{file_voxel_count, read_block_region, DataOffset};
use super::{decode, in_file, load_path_region, Endian, FileVolume, Region, ScalarType};
use crate::orientation::Orientation;
use crate::volume::{checked_voxel_count, VolumeError};

/// What a header says about its voxels: the grid, the element type, and
/// where and how they are stored; `C` is the format's own description of
/// compressed data (what its decompressor needs).
pub(crate) struct Layout<C> {
    pub dims: [u32; 3],
    pub spacing: [f64; 3],
    pub scalar: ScalarType,
    pub endian: Endian,
    /// The file the voxels are in (the header's own for attached data).
    pub data_path: PathBuf,
    pub data: Data<C>,
    /// Where the voxels lie in the patient.
    pub orientation: Orientation,
}

/// How a header's voxels are stored.
pub(crate) enum Data<C> {
    /// Uncompressed, at this offset of the data file: read box by box.
    Raw(DataOffset),
    /// Compressed: read whole.
    Compressed(C),
}

impl<C> Layout<C> {
    /// The voxels of `region` (all of them for `None`) of the header file
    /// `path`: uncompressed data read row by row, compressed data read
    /// whole by `decompress` and cropped (so the whole file must then fit,
    /// which is checked before `decompress` runs).
    pub fn load_region(
        &self,
        path: &Path,
        region: Option<&Region>,
        decompress: impl FnOnce(&Self, &C) -> Result<FileVolume, VolumeError>,
    ) -> Result<FileVolume, VolumeError> {
        file_voxel_count(path, self.dims, region)?;
        let (dims, scalar, endian, spacing) = (self.dims, self.scalar, self.endian, self.spacing);
        let mut v = match &self.data {
            Data::Raw(offset) => read_block_region(
                &self.data_path,
                dims,
                scalar,
                endian,
                spacing,
                *offset,
                region,
            ),
            Data::Compressed(c) => {
                checked_voxel_count(dims).map_err(|e| in_file(path, e))?;
                let v = decompress(self, c)?;
                match region {
                    Some(r) => v.crop(r),
                    None => Ok(v),
                }
            }
        }?;
        v.orientation = at_region(&self.orientation, region, spacing);
        Ok(v)
    }

    /// The [`Probe`] of the header file `path`: uncompressed data can be
    /// read box by box.
    pub fn probe(self, path: &Path) -> Probe {
        let block = match self.data {
            Data::Raw(offset) => Some(Block {
                data_path: self.data_path,
                endian: self.endian,
                offset,
            }),
            Data::Compressed(_) => None,
        };
        let mut p = Probe::of(path, self.dims, self.spacing, self.scalar, block);
        p.orientation = self.orientation;
        p
    }

    /// Reads the voxels from `stream`, the decompressed body of
    /// `self.data_path` in `codec` ("zlib", "gzip"), positioned at the
    /// first voxel byte: exactly the voxel bytes must follow.
    pub fn read_stream(&self, stream: impl Read, codec: &str) -> Result<FileVolume, VolumeError> {
        let path = self.data_path.as_path();
        let voxels = checked_voxel_count(self.dims).map_err(|e| in_file(path, e))?;
        // Cannot overflow: voxels <= 2^31 and the element size is small.
        let data_bytes = voxels * self.scalar.size_bytes();
        let bytes = read_at_most(stream, data_bytes + 1).map_err(stream_err(path, codec))?;
        let what = format!("{codec} data");
        check_decoded_len(path, bytes.len(), self.dims, self.scalar, &what)?;
        decoded(
            path,
            self.dims,
            self.spacing,
            self.scalar,
            self.endian,
            &bytes,
        )
    }
}

/// The orientation of the box `region` of a volume oriented `o`.
fn at_region(o: &Orientation, region: Option<&Region>, spacing: [f64; 3]) -> Orientation {
    match region {
        Some(r) => o.cropped(r.start, spacing),
        None => *o,
    }
}

/// The volume of voxel `bytes` of `scalar` in `endian` order, with no
/// rescale, checked against `dims` and `spacing` (naming `path`).
pub(crate) fn decoded(
    path: &Path,
    dims: [u32; 3],
    spacing: [f64; 3],
    scalar: ScalarType,
    endian: Endian,
    bytes: &[u8],
) -> Result<FileVolume, VolumeError> {
    FileVolume::new(
        path,
        dims,
        spacing,
        decode(bytes, scalar, endian),
        (1.0, 0.0),
    )
}

/// Reads at most `limit` bytes from `reader` (through [`Read::take`]);
/// callers pass one byte more than they expect, so that a stream longer
/// than expected is detected without reading it all. The buffer grows with
/// what actually arrives, never beyond `limit`, so a short or bogus stream
/// allocates little and a gzip bomb no more than the cap.
pub(crate) fn read_at_most(reader: impl Read, limit: u64) -> io::Result<Vec<u8>> {
    let mut reader = reader.take(limit);
    let mut out: Vec<u8> = Vec::new();
    let mut filled = 0usize;
    loop {
        if filled == out.len() {
            let room = limit - filled as u64;
            if room == 0 {
                break;
            }
            let grow = usize::try_from(room)
                .unwrap_or(usize::MAX)
                .min(out.len().max(1 << 16));
            out.reserve_exact(grow);
            out.resize(filled + grow, 0);
        }
        match reader.read(&mut out[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    out.truncate(filled);
    Ok(out)
}

/// Checks that `got` decoded bytes (read with [`read_at_most`]) are exactly
/// the voxel bytes of `dims` x `scalar`; `what` names the stream.
pub(crate) fn check_decoded_len(
    path: &Path,
    got: usize,
    dims: [u32; 3],
    scalar: ScalarType,
    what: &str,
) -> Result<(), VolumeError> {
    let voxels: u64 = dims.iter().map(|&d| u64::from(d)).product();
    let expected = voxels.saturating_mul(scalar.size_bytes());
    let got = got as u64;
    if got == expected {
        return Ok(());
    }
    let describe = format!(
        "{voxels} voxels ({}x{}x{}) of {} bytes = {expected} bytes",
        dims[0],
        dims[1],
        dims[2],
        scalar.size_bytes()
    );
    let msg = if got < expected {
        format!("{what} is truncated: expected {describe}, but it decompresses to {got} bytes")
    } else {
        format!(
            "{what} is longer than expected: expected {describe}, \
             but it decompresses to more than {expected} bytes"
        )
    };
    Err(VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    })
}

/// Maps an error from a `codec` ("zlib", "gzip") decoder reading `path`: a
/// corrupt or truncated stream becomes a [`VolumeError::Format`] saying
/// so, anything else (a failing disk...) stays a [`VolumeError::Io`].
pub(crate) fn stream_err<'a>(
    path: &'a Path,
    codec: &'a str,
) -> impl FnOnce(io::Error) -> VolumeError + 'a {
    move |cause| match cause.kind() {
        io::ErrorKind::InvalidInput | io::ErrorKind::InvalidData | io::ErrorKind::UnexpectedEof => {
            VolumeError::Format {
                path: path.to_path_buf(),
                msg: format!("{codec} stream is corrupt or truncated ({cause})"),
            }
        }
        _ => VolumeError::Io {
            path: path.to_path_buf(),
            cause,
        },
    }
}

/// A volume file's header, read without its data: what
/// [`crate::source::VolumeSource`] needs to stream boxes of a file larger
/// than host memory. Only uncompressed data can be read box by box
/// (`block`); compressed MetaImage and NRRD, NIfTI and DICOM are read whole.
#[derive(Clone, Debug)]
pub struct Probe {
    /// The header file (named in errors).
    pub path: PathBuf,
    pub dims: [u32; 3],
    pub spacing: [f64; 3],
    pub scalar: ScalarType,
    /// `(slope, intercept)` as [`FileVolume::rescale`].
    pub rescale: (f64, f64),
    /// Where the voxels lie in the patient.
    pub orientation: Orientation,
    /// Where the uncompressed voxel block lies, if it is one.
    pub(crate) block: Option<Block>,
}

/// An uncompressed voxel block in a file.
#[derive(Clone, Debug)]
pub(crate) struct Block {
    pub data_path: PathBuf,
    pub endian: Endian,
    pub offset: DataOffset,
}

impl Probe {
    /// The probe of a header `path` whose voxels, with no rescale, are in
    /// `data_path` from `offset`, uncompressed (`block`) or not.
    pub(crate) fn of(
        path: &Path,
        dims: [u32; 3],
        spacing: [f64; 3],
        scalar: ScalarType,
        block: Option<Block>,
    ) -> Probe {
        Probe {
            path: path.to_path_buf(),
            dims,
            spacing,
            scalar,
            rescale: (1.0, 0.0),
            orientation: Orientation::default(),
            block,
        }
    }

    /// Whether [`Probe::load_region`] reads only the box it is asked for.
    pub fn streams(&self) -> bool {
        self.block.is_some()
    }

    /// The voxels of `region` (row by row from the file for uncompressed
    /// data; [`load_path_region`] otherwise).
    pub fn load_region(&self, region: &Region) -> Result<FileVolume, VolumeError> {
        match &self.block {
            Some(b) => {
                let mut v = read_block_region(
                    &b.data_path,
                    self.dims,
                    self.scalar,
                    b.endian,
                    self.spacing,
                    b.offset,
                    Some(region),
                )?;
                v.rescale = self.rescale;
                v.orientation = at_region(&self.orientation, Some(region), self.spacing);
                Ok(v)
            }
            None => load_path_region(&self.path, region),
        }
    }
}
