//! The scalar volume that every renderer in `precast` samples, plus synthetic
//! test volumes.
//!
//! A [`Volume`] is a dense 3-D grid of unsigned integers with a declared
//! *stored precision* (`bits`, 8 or 16). The precision is part of the type
//! rather than implied by the storage because the renderer controls sampling
//! precision explicitly (Sano, Kobayashi & Nakamura 2000): a value of 255 means
//! "full scale" in an 8-bit volume but not in a 16-bit one, so classification
//! and GPU upload must know which. Voxels are always held as `u16` on the CPU
//! (x fastest, then y, then z) so one code path serves both precisions; only
//! [`Volume::to_le_bytes`] narrows 8-bit volumes to one byte per voxel.
//!
//! Every constructor validates its input and returns [`VolumeError`] instead
//! of panicking, and sizes are checked with overflow-safe arithmetic against
//! [`Volume::MAX_VOXELS`] *before* anything is allocated, because dimensions
//! often come straight from untrusted file headers.
//!
//! The synthetic volumes ([`marschner_lobb`], [`constant`], [`linear_ramp`],
//! [`sphere`]; in `synthetic`) exist for tests and for image-quality
//! comparisons whose exact answer is known analytically. [`Window`] (in
//! `window`) is the one formula that maps values onto a precision: every
//! requantization, file conversion and scene iso value goes through it.

use std::path::PathBuf;

mod synthetic;
mod window;

pub use synthetic::*;
pub use window::Window;

/// Everything that can go wrong when building, transforming or reading a
/// volume.
///
/// Readers in [`crate::formats`] report problems as [`VolumeError::Io`] or
/// [`VolumeError::Format`], which always name the file; [`VolumeError::Invalid`]
/// comes from in-memory construction and transformation, where there is no file.
#[derive(Debug, thiserror::Error)]
pub enum VolumeError {
    /// The operating system refused an operation on `path` (missing file,
    /// permissions, short read...).
    // The cause is part of the message, not a `source()`, so a printed
    // error chain does not repeat it.
    #[error("{}: {cause}", path.display())]
    Io {
        /// The file the operation was on.
        path: PathBuf,
        /// The underlying error.
        cause: std::io::Error,
    },
    /// The file at `path` is not a volume we can read: malformed header,
    /// truncated data, size mismatch, unsupported feature... `msg` says exactly
    /// what, with expected and actual values where there are any.
    #[error("{path}: {msg}")]
    Format {
        /// The file that is malformed.
        path: PathBuf,
        /// What is wrong with it.
        msg: String,
    },
    /// Parameters that do not describe a valid volume: a zero dimension, a
    /// voxel count that overflows or exceeds [`Volume::MAX_VOXELS`], spacing
    /// that is not finite and positive, `bits` other than 8 or 16, a data
    /// length that disagrees with the dimensions, or a value `>= 2^bits`.
    #[error("invalid volume: {0}")]
    Invalid(String),
}

/// A dense 3-D scalar volume.
///
/// Invariants (checked by [`Volume::new`], relied on everywhere else):
/// every dimension is `>= 1` and their product is at most
/// [`Volume::MAX_VOXELS`]; every spacing is finite and `> 0`; `bits` is 8 or
/// 16; `data.len()` equals the voxel count; every value is `< 2^bits`.
/// The fields are public for convenient reading; code that changes them must
/// keep the invariants (or go through [`Volume::new`] again).
#[derive(Clone, Debug, PartialEq)]
pub struct Volume {
    /// Number of voxels along x, y and z.
    pub dims: [u32; 3],
    /// World distance (e.g. mm) between adjacent voxel centres along x, y, z.
    pub spacing: [f64; 3],
    /// Stored precision: 8 or 16 bits.
    pub bits: u8,
    /// Voxel values, x fastest, then y, then z; each `< 2^bits`.
    pub data: Vec<u16>,
}

impl Volume {
    /// The largest voxel count any constructor or reader accepts (2^31, i.e.
    /// 4 GiB of 16-bit data). Larger requests are refused before allocating.
    pub const MAX_VOXELS: u64 = 1 << 31;

    /// Builds a volume, validating every invariant listed on [`Volume`].
    pub fn new(
        dims: [u32; 3],
        spacing: [f64; 3],
        bits: u8,
        data: Vec<u16>,
    ) -> Result<Volume, VolumeError> {
        let count = checked_voxel_count(dims)?;
        check_spacing(spacing)?;
        let max = max_raw(bits)?;
        if data.len() as u64 != count {
            return Err(VolumeError::Invalid(format!(
                "data has {} values but dims {}x{}x{} need {}",
                data.len(),
                dims[0],
                dims[1],
                dims[2],
                count
            )));
        }
        if let Some((i, &v)) = data.iter().enumerate().find(|&(_, &v)| v > max) {
            return Err(VolumeError::Invalid(format!(
                "value {v} at index {i} does not fit in {bits} bits (max {max})"
            )));
        }
        Ok(Volume {
            dims,
            spacing,
            bits,
            data,
        })
    }

    /// Number of voxels, `nx * ny * nz`.
    pub fn voxel_count(&self) -> u64 {
        self.dims.iter().map(|&d| u64::from(d)).product()
    }

    /// Full-scale value of the stored precision, `2^bits - 1`, as `f64`.
    pub fn max_value(&self) -> f64 {
        ((1u32 << self.bits) - 1) as f64
    }

    /// Raw value at integer voxel coordinates with clamp-to-edge addressing:
    /// each coordinate is clamped into `[0, n - 1]` along its axis, so any
    /// `i64` is accepted.
    pub fn get(&self, x: i64, y: i64, z: i64) -> f64 {
        let c = |v: i64, n: u32| v.clamp(0, i64::from(n) - 1) as usize;
        let (nx, ny) = (self.dims[0] as usize, self.dims[1] as usize);
        let i = c(x, self.dims[0]) + nx * (c(y, self.dims[1]) + ny * c(z, self.dims[2]));
        f64::from(self.data[i])
    }

    /// Index into [`Volume::data`] of voxel `(x, y, z)`; no bounds check
    /// beyond the one indexing `data` will do.
    pub fn index(&self, x: u32, y: u32, z: u32) -> usize {
        let (nx, ny) = (self.dims[0] as usize, self.dims[1] as usize);
        x as usize + nx * (y as usize + ny * z as usize)
    }

    /// Smallest and largest raw value.
    pub fn min_max(&self) -> (u16, u16) {
        self.data
            .iter()
            .fold((u16::MAX, u16::MIN), |(lo, hi), &v| (lo.min(v), hi.max(v)))
    }

    /// Smallest of the three spacings (useful for choosing a ray step).
    pub fn min_spacing(&self) -> f64 {
        self.spacing[0].min(self.spacing[1]).min(self.spacing[2])
    }

    /// World-space extent of the grid, `(n - 1) * spacing` per axis: the
    /// distance between the first and last voxel centres.
    pub fn extent(&self) -> [f64; 3] {
        [0, 1, 2].map(|a| f64::from(self.dims[a] - 1) * self.spacing[a])
    }

    /// Histogram with one bin per raw value (`2^bits` bins).
    pub fn histogram(&self) -> Vec<u64> {
        let mut h = vec![0u64; 1usize << self.bits];
        for &v in &self.data {
            h[v as usize] += 1;
        }
        h
    }

    /// Crops the box `[start, start + size)` per axis, keeping spacing and
    /// precision. Errors if the box is empty or leaves the volume.
    pub fn crop(&self, start: [u32; 3], size: [u32; 3]) -> Result<Volume, VolumeError> {
        for a in 0..3 {
            let end = u64::from(start[a]) + u64::from(size[a]);
            if size[a] == 0 || end > u64::from(self.dims[a]) {
                return Err(VolumeError::Invalid(format!(
                    "crop {}..{} along axis {} is empty or outside 0..{}",
                    start[a], end, a, self.dims[a]
                )));
            }
        }
        checked_voxel_count(size)?;
        let data = crop_rows(&self.data, self.dims, start, size);
        Volume::new(size, self.spacing, self.bits, data)
    }

    /// The volume grown to `extent` voxels per axis (at least its own), the
    /// new voxels 0: for textures of one size across the bricks of a
    /// render (`gpu::renderer::bricked`).
    pub fn padded(&self, extent: [u32; 3]) -> Result<Volume, VolumeError> {
        if extent == self.dims {
            return Ok(self.clone());
        }
        if (0..3).any(|a| extent[a] < self.dims[a]) {
            return Err(VolumeError::Invalid(format!(
                "padding {:?} to {extent:?} would shrink it",
                self.dims
            )));
        }
        let n = checked_voxel_count(extent)? as usize;
        let mut data = vec![0u16; n];
        let (w, h) = (self.dims[0] as usize, self.dims[1] as usize);
        let (ew, eh) = (extent[0] as usize, extent[1] as usize);
        for z in 0..self.dims[2] as usize {
            for y in 0..h {
                let src = w * (y + h * z);
                let dst = ew * (y + eh * z);
                data[dst..dst + w].copy_from_slice(&self.data[src..src + w]);
            }
        }
        Volume::new(extent, self.spacing, self.bits, data)
    }

    /// Maps the raw window `[lo, hi]` linearly onto `0..=2^bits - 1` with
    /// rounding, clamping values outside the window:
    /// `q = round(clamp((v - lo) / (hi - lo), 0, 1) * (2^bits - 1))`.
    /// Errors unless `lo` and `hi` are finite with `hi > lo`, or if `bits` is
    /// not 8 or 16.
    pub fn requantize(&self, lo: f64, hi: f64, bits: u8) -> Result<Volume, VolumeError> {
        let max = f64::from(max_raw(bits)?);
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(VolumeError::Invalid(format!(
                "requantize window [{lo}, {hi}] must be finite with hi > lo"
            )));
        }
        let window = Window::new(lo, hi, max);
        let data = self
            .data
            .iter()
            .map(|&v| window.quantize(f64::from(v)))
            .collect();
        Volume::new(self.dims, self.spacing, bits, data)
    }

    /// Rows (y) of one tile of the GPU volume image at this volume's
    /// precision: a tile holds [`layout::VOLUME_TILE_BYTES`] bytes of
    /// [`layout::VOLUME_TILE_X`] columns.
    ///
    /// [`layout::VOLUME_TILE_BYTES`]: crate::layout::VOLUME_TILE_BYTES
    /// [`layout::VOLUME_TILE_X`]: crate::layout::VOLUME_TILE_X
    pub fn gpu_tile_rows(&self) -> u32 {
        tile_rows(self.bits)
    }

    /// Tiles per axis of the GPU volume image (its extent in texels):
    /// whole tiles of [`layout::VOLUME_TILE_X`] columns and
    /// [`gpu_tile_rows`](Self::gpu_tile_rows) rows per slice.
    ///
    /// [`layout::VOLUME_TILE_X`]: crate::layout::VOLUME_TILE_X
    pub fn gpu_tile_extent(&self) -> [u32; 3] {
        tile_extent(self.dims, self.bits)
    }

    /// Voxel bytes for the GPU volume image, in tiles: a tile is the
    /// `VOLUME_TILE_X` x [`gpu_tile_rows`](Self::gpu_tile_rows) block of voxels
    /// of one slice (4 x 4 at 8 bits, 4 x 2 at 16), row-major inside, each
    /// voxel 1 or 2 bytes little endian, 16 bytes per tile; tiles are ordered
    /// x fastest, then y, then z. Voxels past the volume's edge in the last
    /// tile column or row are 0 (the shaders clamp coordinates first and never
    /// read them).
    ///
    /// Why tiles: R(SC) reads a 4^3 neighbourhood (the attribute pass a 5^3
    /// one) at a per-invocation address, and SIMD devices pay per fetch
    /// instruction, not per byte (llvmpipe gathers each texel fetch). Any 4
    /// or 5 consecutive columns lie in 2 tile columns and as many rows in 2
    /// tile rows (3 at 16 bits), so one slice of a neighbourhood is 4 (6)
    /// 16-byte texel fetches instead of 8 (12) word reads of a linear layout.
    /// `shaders/include/filter.glsl` (`load_slice_tiles`) mirrors this.
    pub fn to_gpu_tiles(&self) -> Vec<u8> {
        use crate::layout::{VOLUME_TILE_BYTES, VOLUME_TILE_X};
        let [nx, ny, _] = self.dims.map(|d| d as usize);
        let (tw, th) = (VOLUME_TILE_X as usize, self.gpu_tile_rows() as usize);
        let bytes = usize::from(self.bits / 8);
        let [ntx, nty, nz] = self.gpu_tile_extent().map(|d| d as usize);
        let mut out = vec![0u8; ntx * nty * nz * VOLUME_TILE_BYTES as usize];
        for z in 0..nz {
            for y in 0..ny {
                for x in 0..nx {
                    let tile = x / tw + ntx * (y / th + nty * z);
                    let slot = x % tw + tw * (y % th);
                    let at = tile * VOLUME_TILE_BYTES as usize + slot * bytes;
                    let v = self.data[x + nx * (y + ny * z)].to_le_bytes();
                    out[at..at + bytes].copy_from_slice(&v[..bytes]);
                }
            }
        }
        out
    }

    /// Voxel bytes for GPU upload: one byte per voxel if `bits == 8`, else
    /// two bytes little endian, in the same x-fastest order as `data`.
    pub fn to_le_bytes(&self) -> Vec<u8> {
        if self.bits == 8 {
            // Every value is < 256 by the invariant, so this never truncates.
            self.data.iter().map(|&v| v as u8).collect()
        } else {
            self.data.iter().flat_map(|v| v.to_le_bytes()).collect()
        }
    }
}

/// [`Volume::gpu_tile_extent`] of a volume (or box) of `dims` voxels at
/// `bits`.
pub fn tile_extent(dims: [u32; 3], bits: u8) -> [u32; 3] {
    [
        dims[0].div_ceil(crate::layout::VOLUME_TILE_X),
        dims[1].div_ceil(tile_rows(bits)),
        dims[2],
    ]
}

/// [`Volume::gpu_tile_rows`] at `bits`.
pub fn tile_rows(bits: u8) -> u32 {
    use crate::layout::{VOLUME_TILE_BYTES, VOLUME_TILE_X};
    VOLUME_TILE_BYTES / (VOLUME_TILE_X * u32::from(bits / 8))
}

/// Voxel count of `dims`, checking that no dimension is zero and that the
/// product neither overflows nor exceeds [`Volume::MAX_VOXELS`]. Readers call
/// this before reading or allocating anything.
pub fn checked_voxel_count(dims: [u32; 3]) -> Result<u64, VolumeError> {
    if dims.contains(&0) {
        return Err(VolumeError::Invalid(format!(
            "dims {}x{}x{} contain a zero",
            dims[0], dims[1], dims[2]
        )));
    }
    let count = dims
        .iter()
        .try_fold(1u64, |acc, &d| acc.checked_mul(u64::from(d)));
    match count {
        Some(n) if n <= Volume::MAX_VOXELS => Ok(n),
        _ => Err(VolumeError::Invalid(format!(
            "dims {}x{}x{} exceed the limit of {} voxels",
            dims[0],
            dims[1],
            dims[2],
            Volume::MAX_VOXELS
        ))),
    }
}

/// The box `[start, start + size)` of an x-fastest array of `dims`, row by
/// row (the caller has checked that the box lies inside).
pub fn crop_rows<T: Copy>(v: &[T], dims: [u32; 3], start: [u32; 3], size: [u32; 3]) -> Vec<T> {
    let mut out = Vec::with_capacity(size.iter().map(|&d| d as usize).product());
    for z in start[2]..start[2] + size[2] {
        for y in start[1]..start[1] + size[1] {
            let row =
                start[0] as usize + dims[0] as usize * (y as usize + dims[1] as usize * z as usize);
            out.extend_from_slice(&v[row..row + size[0] as usize]);
        }
    }
    out
}

/// Checks that every spacing is finite and `> 0`.
pub fn check_spacing(spacing: [f64; 3]) -> Result<(), VolumeError> {
    if spacing.iter().all(|s| s.is_finite() && *s > 0.0) {
        Ok(())
    } else {
        Err(VolumeError::Invalid(format!(
            "spacing {} {} {} must be finite and > 0",
            spacing[0], spacing[1], spacing[2]
        )))
    }
}

/// `2^bits - 1` for the supported precisions (8 or 16), else an error.
pub(crate) fn max_raw(bits: u8) -> Result<u16, VolumeError> {
    match bits {
        8 => Ok(u8::MAX as u16),
        16 => Ok(u16::MAX),
        _ => Err(VolumeError::Invalid(format!(
            "bits must be 8 or 16, got {bits}"
        ))),
    }
}
