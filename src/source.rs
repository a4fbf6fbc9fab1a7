//! `VolumeSource`: where a renderer's voxels come from.
//!
//! Most volumes are read whole into host memory when the scene loads (a
//! [`Volume`] shared by the scene and its renderers). A volume file whose
//! converted voxels would not fit the **host memory budget** (or
//! [`Volume::MAX_VOXELS`]) is *streamed* instead: the scene keeps its header
//! ([`Probe`]), and a GPU render, which then runs in bricks, reads one
//! brick's box at a time from the file (`Probe::load_region`: uncompressed
//! raw, MetaImage and NRRD data, row by row). Each box is converted with the
//! scene's window and bits exactly as the whole volume would be (the
//! conversion, `FileVolume::to_volume`, is per voxel), so a streamed render
//! is the in-memory render, and host memory holds one brick.
//!
//! Why a budget rather than always reading lazily: a volume read at load
//! reports every data error (truncation, NaN, values beyond `bits`) at load,
//! and cropping a brick from memory is cheaper than reading it again each
//! frame. A streamed volume reports a NaN or an out-of-range value when the
//! brick holding it is read, naming the file and the box.
//!
//! Uses that need the whole volume on the host (the CPU reference, the
//! paper's experiment, the attribute dump) refuse a streamed volume with the
//! numbers; compressed data, NIfTI and DICOM cannot be read box by box and
//! are always read whole.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;

use crate::formats::{Probe, Region};
use crate::volume::{Volume, VolumeError};

/// A volume in host memory, or a file read box by box (see the module notes).
#[derive(Clone, Debug)]
pub struct VolumeSource(Inner);

#[derive(Clone, Debug)]
enum Inner {
    Memory(Arc<Volume>),
    Stream(Arc<Stream>),
}

/// A file volume read box by box.
#[derive(Debug)]
struct Stream {
    probe: Probe,
    /// The file's voxel at the volume's origin (a scene's `crop` start).
    origin: [u32; 3],
    dims: [u32; 3],
    window: Option<[f64; 2]>,
    /// The scene's `bits` (`None`: the file type's).
    bits_asked: Option<u8>,
    bits: u8,
    budget: u64,
    /// The most host bytes one box read held at once.
    peak: AtomicU64,
}

/// Half the machine's physical memory (`/proc/meminfo` `MemTotal`), or
/// 4 GiB where that cannot be read: the default host memory budget.
pub fn default_host_budget() -> u64 {
    let total = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find_map(|l| l.strip_prefix("MemTotal:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        })
        .map(|kib| kib * 1024);
    total.map_or(4 << 30, |b| b / 2)
}

/// Host bytes a box of `voxels` voxels of `scalar_bytes`-byte file samples
/// takes while it is read and converted: the samples and the renderer's
/// 16-bit values, alive together.
pub fn host_bytes(voxels: u64, scalar_bytes: u64) -> u64 {
    voxels.saturating_mul(scalar_bytes + 2)
}

impl From<Volume> for VolumeSource {
    fn from(v: Volume) -> Self {
        VolumeSource(Inner::Memory(Arc::new(v)))
    }
}

impl From<Arc<Volume>> for VolumeSource {
    fn from(v: Arc<Volume>) -> Self {
        VolumeSource(Inner::Memory(v))
    }
}

impl From<&Arc<Volume>> for VolumeSource {
    fn from(v: &Arc<Volume>) -> Self {
        VolumeSource(Inner::Memory(Arc::clone(v)))
    }
}

impl From<&VolumeSource> for VolumeSource {
    fn from(v: &VolumeSource) -> Self {
        v.clone()
    }
}

impl VolumeSource {
    /// Opens a file volume through its header: streamed when its box of
    /// `dims` voxels from `origin` (a crop, or the whole file) needs more
    /// host memory than `budget` ([`host_bytes`]) or more than
    /// [`Volume::MAX_VOXELS`] voxels, and `None` otherwise (the caller reads
    /// it whole). `window` and `bits` are checked as
    /// `FileVolume::to_volume` checks them, and the box's first voxel is
    /// read, so a missing or short data file fails here.
    pub fn stream(
        probe: Probe,
        crop: Option<Region>,
        window: Option<[f64; 2]>,
        bits: Option<u8>,
        budget: u64,
    ) -> Result<Option<VolumeSource>, VolumeError> {
        let (origin, dims) = match crop {
            Some(r) => {
                r.check(&probe.path, probe.dims)?;
                (r.start, r.size)
            }
            None => ([0; 3], probe.dims),
        };
        let fmt = |msg: String| VolumeError::Format {
            path: probe.path.clone(),
            msg,
        };
        let voxels = dims
            .iter()
            .try_fold(1u64, |acc, &d| acc.checked_mul(u64::from(d)))
            .ok_or_else(|| {
                fmt(format!(
                    "dims {}x{}x{} overflow a 64-bit voxel count",
                    dims[0], dims[1], dims[2]
                ))
            })?;
        let need = host_bytes(voxels, probe.scalar.size_bytes());
        if !probe.streams() || (need <= budget && voxels <= Volume::MAX_VOXELS) {
            return Ok(None);
        }
        let direct = matches!(
            probe.scalar,
            crate::formats::ScalarType::U8 | crate::formats::ScalarType::U16
        ) && probe.rescale == (1.0, 0.0);
        if window.is_none() && !direct {
            return Err(fmt(format!(
                "{} voxels need an explicit value window: give `window = [lo, hi]` in the \
                 scene's [volume] table (the data range is not scanned: the volume, {} \
                 in host memory, is beyond the host memory budget of {} and is read box \
                 by box)",
                probe.scalar.name(),
                crate::bytes::show(need),
                crate::bytes::show(budget)
            )));
        }
        // The first voxel, converted: the data file's length, the window
        // and the bits are checked now rather than at the first brick.
        let first = Region {
            start: origin,
            size: [1; 3],
        };
        let one = probe.load_region(&first)?.to_volume(window, bits)?;
        let stream = Stream {
            origin,
            dims,
            window,
            bits_asked: bits,
            bits: one.bits,
            budget,
            peak: AtomicU64::new(0),
            probe,
        };
        Ok(Some(VolumeSource(Inner::Stream(Arc::new(stream)))))
    }

    pub fn dims(&self) -> [u32; 3] {
        match &self.0 {
            Inner::Memory(v) => v.dims,
            Inner::Stream(s) => s.dims,
        }
    }

    pub fn spacing(&self) -> [f64; 3] {
        match &self.0 {
            Inner::Memory(v) => v.spacing,
            Inner::Stream(s) => s.probe.spacing,
        }
    }

    pub fn bits(&self) -> u8 {
        match &self.0 {
            Inner::Memory(v) => v.bits,
            Inner::Stream(s) => s.bits,
        }
    }

    /// The largest value (`2^bits - 1`).
    pub fn max_value(&self) -> f64 {
        f64::from((1u32 << self.bits()) - 1)
    }

    /// `fnv1a` of the volume's `Volume::to_le_bytes`, chained from `seed`:
    /// a content identity (the same for a volume in memory and streamed),
    /// read slab by slab within the host budget when streamed.
    pub fn content_hash(
        &self,
        seed: u64,
        fnv1a: fn(&[u8], u64) -> u64,
    ) -> Result<u64, VolumeError> {
        match &self.0 {
            Inner::Memory(v) => Ok(fnv1a(&v.to_le_bytes(), seed)),
            Inner::Stream(s) => {
                let [nx, ny, nz] = s.dims;
                let plane = self.box_host_bytes([nx, ny, 1]).max(1);
                // Half the budget: the slab and its byte copy.
                let step = (s.budget / 2 / plane).clamp(1, u64::from(nz)) as u32;
                let mut h = seed;
                let mut z = 0;
                while z < nz {
                    let n = step.min(nz - z);
                    h = fnv1a(&self.read_box([0, 0, z], [nx, ny, n])?.to_le_bytes(), h);
                    z += n;
                }
                Ok(h)
            }
        }
    }

    /// The volume in host memory, if it is there (`None`: streamed).
    /// Whether `other` is this very volume (one shared in memory or one
    /// stream), not merely an equal one.
    pub fn is(&self, other: &VolumeSource) -> bool {
        match (&self.0, &other.0) {
            (Inner::Memory(a), Inner::Memory(b)) => Arc::ptr_eq(a, b),
            (Inner::Stream(a), Inner::Stream(b)) => Arc::ptr_eq(a, b),
            _ => false,
        }
    }

    pub fn resident(&self) -> Option<&Arc<Volume>> {
        match &self.0 {
            Inner::Memory(v) => Some(v),
            Inner::Stream(_) => None,
        }
    }

    /// The whole volume in host memory, for the uses that need it: an error
    /// with the numbers for a streamed volume.
    pub fn whole(&self) -> Result<&Arc<Volume>, VolumeError> {
        match &self.0 {
            Inner::Memory(v) => Ok(v),
            Inner::Stream(s) => {
                let voxels = s.dims.iter().map(|&d| u64::from(d)).product::<u64>();
                let need = host_bytes(voxels, s.probe.scalar.size_bytes());
                Err(VolumeError::Format {
                    path: s.probe.path.clone(),
                    msg: format!(
                        "this needs the whole {}x{}x{} volume in host memory ({}), beyond \
                         the host memory budget of {}{}; the GPU renderer streams it in \
                         bricks, and --host-memory-budget (scene [volume] host_memory_budget) \
                         raises the budget",
                        s.dims[0],
                        s.dims[1],
                        s.dims[2],
                        crate::bytes::show(need),
                        crate::bytes::show(s.budget),
                        if voxels > Volume::MAX_VOXELS {
                            format!(" and {} voxels beyond {}", voxels, Volume::MAX_VOXELS)
                        } else {
                            String::new()
                        }
                    ),
                })
            }
        }
    }

    /// The host memory budget of a streamed volume (`None` in memory).
    pub fn host_budget(&self) -> Option<u64> {
        match &self.0 {
            Inner::Memory(_) => None,
            Inner::Stream(s) => Some(s.budget),
        }
    }

    /// Host bytes reading a box of `dims` takes (0 in memory: a crop of
    /// the resident volume is counted by its caller).
    pub fn box_host_bytes(&self, dims: [u32; 3]) -> u64 {
        match &self.0 {
            Inner::Memory(_) => 0,
            Inner::Stream(s) => host_bytes(
                dims.iter().map(|&d| u64::from(d)).product(),
                s.probe.scalar.size_bytes(),
            ),
        }
    }

    /// The most host bytes one box read of a streamed volume held (0 in
    /// memory, or before any read); [`VolumeSource::reset_peak`] restarts it.
    pub fn host_bytes_peak(&self) -> u64 {
        match &self.0 {
            Inner::Memory(_) => 0,
            Inner::Stream(s) => s.peak.load(Ordering::Relaxed),
        }
    }

    pub fn reset_peak(&self) {
        if let Inner::Stream(s) = &self.0 {
            s.peak.store(0, Ordering::Relaxed);
        }
    }

    /// The file a streamed volume is read from.
    pub fn path(&self) -> Option<&Path> {
        match &self.0 {
            Inner::Memory(_) => None,
            Inner::Stream(s) => Some(&s.probe.path),
        }
    }

    /// Voxels `lo .. lo + size` as a volume of their own: cropped from
    /// memory, or read from the file and converted.
    pub fn read_box(&self, lo: [u32; 3], size: [u32; 3]) -> Result<Volume, VolumeError> {
        match &self.0 {
            Inner::Memory(v) => v.crop(lo, size),
            Inner::Stream(s) => {
                for a in 0..3 {
                    if size[a] == 0 || u64::from(lo[a]) + u64::from(size[a]) > u64::from(s.dims[a])
                    {
                        return Err(VolumeError::Invalid(format!(
                            "box {lo:?} + {size:?} is empty or outside the volume's {:?}",
                            s.dims
                        )));
                    }
                }
                let region = Region {
                    start: [0, 1, 2].map(|a| s.origin[a] + lo[a]),
                    size,
                };
                let file = s.probe.load_region(&region)?;
                let file_bytes = file.samples.len() as u64 * file.samples.scalar().size_bytes();
                let vol = file
                    .to_volume(s.window, s.bits_asked)
                    .map_err(|e| match e {
                        VolumeError::Format { path, msg } => VolumeError::Format {
                            path,
                            msg: format!(
                                "{msg} (in the box of voxels {:?} + {size:?} of the file)",
                                region.start
                            ),
                        },
                        other => other,
                    })?;
                let held = file_bytes + 2 * vol.data.len() as u64;
                s.peak.fetch_max(held, Ordering::Relaxed);
                Ok(vol)
            }
        }
    }
}
