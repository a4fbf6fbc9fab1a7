//! Volume file readers and writers.
//!
//! Supported: headerless raw files ([`raw`]), whose layout the caller must
//! describe with a [`raw::RawSpec`]; MetaImage (`.mhd` header + data file, or
//! `.mha` with the data after the header; [`mhd`]); NRRD (`.nrrd` attached or
//! `.nhdr` detached, raw or gzip; [`nrrd`]); NIfTI-1 (`.nii`, `.nii.gz`;
//! [`nifti`]); NumPy arrays (`.npy`; [`npy`]); TIFF stacks ([`tiff`]);
//! DICOM series ([`dicom`]).
//! Element types: u8, i8, u16, i16, u32, i32, f32, f64 ([`ScalarType`]).
//!
//! The readers reduce to one primitive, decoding a block of bytes of a
//! given [`ScalarType`] and [`Endian`] into `u16` voxels; new element types
//! (i8, i16, f32...) are meant to be added by extending [`ScalarType`] and
//! [`decode`], not by touching the readers. Every error names the file.
//!
//! `samples` holds the element types and the decoding, `body` the one
//! reading of a header format's voxels (MetaImage and NRRD share it, and
//! [`Probe`] streams it); this file the [`FileVolume`] the readers return,
//! its conversion to the renderer's [`Volume`], and the choice of reader by
//! file name.

pub mod dicom;
pub mod mhd;
pub mod nifti;
pub mod npy;
pub mod nrrd;
pub mod raw;
pub mod tiff;

mod body;
mod samples;

use std::path::{Path, PathBuf};

use crate::orientation::Orientation;
use crate::volume::{check_spacing, checked_voxel_count, crop_rows, Volume, VolumeError, Window};

pub(crate) use body::Block;
pub use body::Probe;
pub use samples::{decode, encode, Endian, Samples, ScalarType};

/// A volume as read from a file, before conversion to the renderer's form:
/// the stored values, their grid, and the file's linear rescale to physical
/// units (`physical = slope * stored + intercept`; NIfTI `scl_slope` /
/// `scl_inter`, DICOM Rescale Slope / Intercept; identity elsewhere).
#[derive(Clone, Debug, PartialEq)]
pub struct FileVolume {
    /// The file the data came from (named in conversion errors).
    pub path: PathBuf,
    pub dims: [u32; 3],
    pub spacing: [f64; 3],
    pub samples: Samples,
    /// `(slope, intercept)`; `(1, 0)` when the file has none.
    pub rescale: (f64, f64),
    /// Where the voxels lie in the patient (RAS); the default (axes along
    /// R, A, S, voxel 0 at the origin) for a file that stores none.
    pub orientation: Orientation,
}

impl FileVolume {
    /// Checks the voxel count against `dims` (and [`Volume::MAX_VOXELS`]) and
    /// the spacing, naming `path` in errors.
    pub fn new(
        path: &Path,
        dims: [u32; 3],
        spacing: [f64; 3],
        samples: Samples,
        rescale: (f64, f64),
    ) -> Result<FileVolume, VolumeError> {
        let count = checked_voxel_count(dims).map_err(|e| in_file(path, e))?;
        check_spacing(spacing).map_err(|e| in_file(path, e))?;
        let fmt = |msg: String| VolumeError::Format {
            path: path.to_path_buf(),
            msg,
        };
        if samples.len() as u64 != count {
            return Err(fmt(format!(
                "{} values but dims {}x{}x{} need {count}",
                samples.len(),
                dims[0],
                dims[1],
                dims[2]
            )));
        }
        let (slope, intercept) = rescale;
        if !(slope.is_finite() && slope != 0.0 && intercept.is_finite()) {
            return Err(fmt(format!(
                "rescale slope {slope} / intercept {intercept} must be finite with a non-zero slope"
            )));
        }
        Ok(FileVolume {
            path: path.to_path_buf(),
            dims,
            spacing,
            samples,
            rescale,
            orientation: Orientation::default(),
        })
    }

    /// The file view of a renderer volume: `u8` or `u16` samples, no rescale.
    pub fn from_volume(path: &Path, vol: &Volume) -> FileVolume {
        let samples = if vol.bits == 8 {
            // Every value is < 256 by the Volume invariant.
            Samples::U8(vol.data.iter().map(|&v| v as u8).collect())
        } else {
            Samples::U16(vol.data.clone())
        };
        FileVolume {
            path: path.to_path_buf(),
            dims: vol.dims,
            spacing: vol.spacing,
            samples,
            rescale: (1.0, 0.0),
            orientation: Orientation::default(),
        }
    }

    /// True when the stored values are the renderer's values as they are:
    /// unsigned 8 or 16 bit with no rescale.
    pub fn is_direct(&self) -> bool {
        matches!(self.samples, Samples::U8(_) | Samples::U16(_)) && self.rescale == (1.0, 0.0)
    }

    /// Physical value of voxel `i` (rescale applied).
    pub fn value(&self, i: usize) -> f64 {
        self.rescale.0 * self.samples.get(i) + self.rescale.1
    }

    /// Smallest and largest finite physical value (for messages), `None` if
    /// there is none.
    pub fn range(&self) -> Option<(f64, f64)> {
        (0..self.samples.len())
            .map(|i| self.value(i))
            .filter(|v| v.is_finite())
            .fold(None, |acc, v| match acc {
                None => Some((v, v)),
                Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
            })
    }

    /// Converts to the renderer's unsigned volume.
    ///
    /// - `u8` / `u16` files with no rescale and no `window` are taken as they
    ///   are (8 or 16 bits); a `bits` other than theirs requantizes the full
    ///   range `[0, 2^b - 1]`.
    /// - With `window = [lo, hi]` (in physical units, after rescale), every
    ///   type maps `q = round(clamp((v - lo) / (hi - lo), 0, 1) * (2^bits - 1))`,
    ///   `bits` defaulting to [`ScalarType::bits`] of the file type: the
    ///   formula of [`Volume::requantize`].
    /// - Signed, float and rescaled data *need* a window: there is no
    ///   unsigned range they map to without a choice (a CT's HU window is
    ///   the user's), so leaving it out is an error that quotes the data's
    ///   range. NaN voxels are refused with their index, since any value
    ///   chosen for them would be a silently wrong image.
    pub fn to_volume(
        &self,
        window: Option<[f64; 2]>,
        bits: Option<u8>,
    ) -> Result<Volume, VolumeError> {
        let fmt = |msg: String| VolumeError::Format {
            path: self.path.clone(),
            msg,
        };
        if let Some(b) = bits {
            if b != 8 && b != 16 {
                return Err(fmt(format!("bits must be 8 or 16, got {b}")));
            }
        }
        let Some([lo, hi]) = window else {
            if !self.is_direct() {
                let range = match self.range() {
                    Some((a, b)) => format!("the data range is {a} ..= {b}"),
                    None => "the data has no finite value".to_string(),
                };
                let rescaled = if self.rescale != (1.0, 0.0) {
                    format!(
                        " rescaled by slope {} and intercept {}",
                        self.rescale.0, self.rescale.1
                    )
                } else {
                    String::new()
                };
                return Err(fmt(format!(
                    "{} voxels{rescaled} need an explicit value window: give \
                     `window = [lo, hi]` in the scene's [volume] table ({range})",
                    self.samples.scalar().name()
                )));
            }
            let vol = self.direct().map_err(|e| in_file(&self.path, e))?;
            return match bits {
                Some(b) if b != vol.bits => {
                    let max = vol.max_value();
                    vol.requantize(0.0, max, b)
                        .map_err(|e| in_file(&self.path, e))
                }
                _ => Ok(vol),
            };
        };
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(fmt(format!(
                "window [{lo}, {hi}] must be finite with hi > lo"
            )));
        }
        if self.is_direct() {
            let vol = self.direct().map_err(|e| in_file(&self.path, e))?;
            return vol
                .requantize(lo, hi, bits.unwrap_or(vol.bits))
                .map_err(|e| in_file(&self.path, e));
        }
        let bits = bits.unwrap_or(self.samples.scalar().bits());
        // The window of Volume::requantize, on the rescaled values.
        let window = Window::new(lo, hi, f64::from((1u32 << bits) - 1));
        let mut data = Vec::with_capacity(self.samples.len());
        for i in 0..self.samples.len() {
            let v = self.value(i);
            if v.is_nan() {
                return Err(fmt(format!("voxel {i} is NaN")));
            }
            data.push(window.quantize(v));
        }
        Volume::new(self.dims, self.spacing, bits, data).map_err(|e| in_file(&self.path, e))
    }

    /// [`to_volume`](Self::to_volume), taking the samples: 16-bit samples
    /// kept as they are move into the volume instead of being copied.
    pub fn into_volume(
        self,
        window: Option<[f64; 2]>,
        bits: Option<u8>,
    ) -> Result<Volume, VolumeError> {
        if window.is_none() && bits.is_none_or(|b| b == 16) && self.rescale == (1.0, 0.0) {
            if let Samples::U16(data) = self.samples {
                return Volume::new(self.dims, self.spacing, 16, data)
                    .map_err(|e| in_file(&self.path, e));
            }
        }
        self.to_volume(window, bits)
    }

    /// The `u8` / `u16` samples as a volume of their own precision.
    fn direct(&self) -> Result<Volume, VolumeError> {
        let (bits, data) = match &self.samples {
            Samples::U8(v) => (8, v.iter().map(|&x| u16::from(x)).collect()),
            Samples::U16(v) => (16, v.clone()),
            _ => {
                return Err(VolumeError::Invalid(
                    "internal: signed or float samples taken as direct".to_string(),
                ))
            }
        };
        Volume::new(self.dims, self.spacing, bits, data)
    }
}

/// Reads a volume, choosing the format by file name (any case): `.mhd` and
/// `.mha` go to [`mhd::read`], `.nrrd` and `.nhdr` to [`nrrd::read`], `.nii`
/// and `.nii.gz` to [`nifti::read`]. Anything else is an error, since a
/// headerless raw file cannot be read without its dims, type, byte order
/// and spacing: use [`raw::read`] with a [`raw::RawSpec`] for those.
pub fn read_path(path: &Path) -> Result<Volume, VolumeError> {
    load_path(path)?.to_volume(None, None)
}

/// Like [`read_path`] but returns the file's values unconverted, for
/// signed, float or rescaled data (convert with [`FileVolume::to_volume`]).
/// A folder is read as a DICOM series ([`dicom::load`]).
pub fn load_path(path: &Path) -> Result<FileVolume, VolumeError> {
    if path.is_dir() {
        // A folder of TIFF pages is a stack; any other folder a DICOM series.
        let files = tiff_folder(path)?;
        if !files.is_empty() {
            return tiff::load_folder(path, &files);
        }
        return dicom::load(path);
    }
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .map(str::to_ascii_lowercase)
        .unwrap_or_default();
    if name.ends_with(".nii.gz") {
        return nifti::load(path);
    }
    match lower_extension(path).as_deref() {
        Some("mhd") | Some("mha") => mhd::load(path),
        Some("nrrd") | Some("nhdr") => nrrd::load(path),
        Some("nii") => nifti::load(path),
        Some("npy") => npy::load(path),
        Some("tif") | Some("tiff") => tiff::load(path),
        Some("dcm") | Some("dicom") | Some("ima") => dicom::load_file(path),
        _ if dicom::has_magic(path) => dicom::load_file(path),
        _ => Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: "unrecognised volume file extension (expected .mhd, .mha, .nrrd, \
                  .nhdr, .nii, .nii.gz, .npy, .tif or .dcm, or a folder of DICOM or TIFF files); for a headerless raw file give its raw \
                  parameters (dims, scalar type, endianness, spacing, header bytes)"
                .to_string(),
        }),
    }
}

/// Which volume of a file or folder holding several to read: a frame of a
/// 4-D NIfTI, a series of a DICOM folder.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Pick {
    pub frame: Option<u32>,
    pub series: Option<dicom::SeriesChoice>,
}

/// [`load_path`] of the volume `pick` names (the only one without).
pub fn load_path_picked(path: &Path, pick: &Pick) -> Result<FileVolume, VolumeError> {
    let refuse = |msg: String| {
        Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg,
        })
    };
    match (pick.frame, &pick.series) {
        (None, None) => load_path(path),
        (Some(f), None) => load_path_frame(path, f),
        (None, Some(c)) if path.is_dir() => dicom::load_series(path, Some(c)),
        (None, Some(_)) => refuse(
            "series picks a series of a DICOM folder; this is a file (leave series out)".into(),
        ),
        (Some(_), Some(_)) => {
            refuse("give frame (4-D NIfTI) or series (DICOM folder), not both".into())
        }
    }
}

/// [`load_path`] of volume `frame` (from 0) of a 4-D file: NIfTI holds
/// them ([`nifti::load_frame`]); any other path is refused for a frame.
pub fn load_path_frame(path: &Path, frame: u32) -> Result<FileVolume, VolumeError> {
    let name = path.to_string_lossy().to_ascii_lowercase();
    if !path.is_dir() && (name.ends_with(".nii") || name.ends_with(".nii.gz")) {
        return nifti::load_frame(path, Some(frame));
    }
    Err(VolumeError::Format {
        path: path.to_path_buf(),
        msg: format!(
            "frame = {frame} picks a volume of a 4-D NIfTI file; this file holds one volume \
             (leave frame out)"
        ),
    })
}

/// The files of folder `dir`, sorted by name, when every one (hidden
/// files aside) is a TIFF; empty otherwise.
fn tiff_folder(dir: &Path) -> Result<Vec<PathBuf>, VolumeError> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(io_err(dir))? {
        let entry = entry.map_err(io_err(dir))?;
        let p = entry.path();
        if entry.file_name().to_string_lossy().starts_with('.') || !p.is_file() {
            continue;
        }
        if !tiff::is_tiff_name(&p) {
            return Ok(Vec::new());
        }
        files.push(p);
    }
    files.sort();
    Ok(files)
}

/// The extension of `path`'s name in lower case (formats are chosen by
/// name in any case).
fn lower_extension(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// A box of voxels `[start, start + size)` per axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    pub start: [u32; 3],
    pub size: [u32; 3],
}

impl Region {
    /// Checks that the box is non-empty and inside `dims`, naming `path`.
    pub fn check(&self, path: &Path, dims: [u32; 3]) -> Result<(), VolumeError> {
        for (a, &n) in dims.iter().enumerate() {
            let end = u64::from(self.start[a]) + u64::from(self.size[a]);
            if self.size[a] == 0 || end > u64::from(n) {
                return Err(VolumeError::Format {
                    path: path.to_path_buf(),
                    msg: format!(
                        "crop {}..{end} along axis {a} is empty or outside the file's 0..{n}",
                        self.start[a]
                    ),
                });
            }
        }
        Ok(())
    }
}

impl FileVolume {
    /// The voxels of `region`, with the same spacing and rescale.
    pub fn crop(&self, region: &Region) -> Result<FileVolume, VolumeError> {
        region.check(&self.path, self.dims)?;
        let (d, r0, n) = (self.dims, region.start, region.size);
        let samples = match &self.samples {
            Samples::U8(v) => Samples::U8(crop_rows(v, d, r0, n)),
            Samples::I8(v) => Samples::I8(crop_rows(v, d, r0, n)),
            Samples::U16(v) => Samples::U16(crop_rows(v, d, r0, n)),
            Samples::I16(v) => Samples::I16(crop_rows(v, d, r0, n)),
            Samples::F32(v) => Samples::F32(crop_rows(v, d, r0, n)),
            Samples::I32(v) => Samples::I32(crop_rows(v, d, r0, n)),
            Samples::U32(v) => Samples::U32(crop_rows(v, d, r0, n)),
            Samples::F64(v) => Samples::F64(crop_rows(v, d, r0, n)),
        };
        let mut v = FileVolume::new(&self.path, region.size, self.spacing, samples, self.rescale)?;
        v.orientation = self.orientation.cropped(region.start, self.spacing);
        Ok(v)
    }
}

/// Like [`load_path`], only the voxels of `region`. Uncompressed MetaImage
/// and raw NRRD data are read box row by box row (the rest of the file is
/// never read, and the whole file may exceed [`Volume::MAX_VOXELS`]: only
/// the box must not); compressed data, NIfTI and DICOM are read whole and
/// cropped.
pub fn load_path_region(path: &Path, region: &Region) -> Result<FileVolume, VolumeError> {
    match lower_extension(path).as_deref() {
        _ if path.is_dir() => load_path(path)?.crop(region),
        Some("mhd") | Some("mha") => mhd::load_region(path, Some(region)),
        Some("nrrd") | Some("nhdr") => nrrd::load_region(path, Some(region)),
        Some("npy") => npy::load_region(path, Some(region)),
        _ => load_path(path)?.crop(region),
    }
}

/// The header of a MetaImage or NRRD file (`None` for other formats, which
/// are read whole).
pub fn probe_path(path: &Path) -> Result<Option<Probe>, VolumeError> {
    match lower_extension(path).as_deref() {
        _ if path.is_dir() => Ok(None),
        Some("mhd") | Some("mha") => Ok(Some(mhd::parse(path)?.probe(path))),
        Some("nrrd") | Some("nhdr") => Ok(Some(nrrd::parse(path)?.probe(path))),
        Some("npy") => Ok(Some(npy::probe(path)?)),
        _ => Ok(None),
    }
}

/// Writes `v` to `out` in the format its name asks for: `.mhd` / `.mha`
/// (MetaImage, zlib with `compress`), `.nrrd` / `.nhdr` (gzip with
/// `compress`), `.nii` / `.nii.gz`, or a DICOM series for a folder (a name
/// ending in `/`, or an existing folder).
pub fn write_path(out: &Path, v: &FileVolume, compress: bool) -> Result<(), VolumeError> {
    let text = out.to_string_lossy();
    let lower = text.to_ascii_lowercase();
    if text.ends_with('/') || out.is_dir() {
        dicom::write_series(out, v)
    } else if lower.ends_with(".mhd") || lower.ends_with(".mha") {
        mhd::write_samples(out, v, compress)
    } else if lower.ends_with(".nrrd") || lower.ends_with(".nhdr") {
        nrrd::write_samples(out, v, compress)
    } else if lower.ends_with(".nii") || lower.ends_with(".nii.gz") {
        nifti::write_samples(out, v)
    } else if lower.ends_with(".npy") {
        npy::write_samples(out, v)
    } else {
        Err(VolumeError::Format {
            path: out.to_path_buf(),
            msg: "unrecognised output format (use .mhd, .mha, .nrrd, .nhdr, .nii, .nii.gz, \
                  .npy, or a folder name ending in '/' for a DICOM series)"
                .to_string(),
        })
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

/// First 60 characters of `s`, for error messages that quote header text.
pub(crate) fn shorten(s: &str) -> String {
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// The lines of a text header (MetaImage, NRRD), read through a cap of
/// `cap` bytes so that a file that is not a header at all costs no more;
/// the reader keeps the line number and the bytes read (where attached
/// data starts) for the format's own checks and messages.
pub(crate) struct HeaderLines {
    reader: std::io::BufReader<std::io::Take<std::fs::File>>,
    line: Vec<u8>,
    cap: u64,
    /// The number of the line last read, from 1.
    pub number: u64,
    /// Bytes read so far, the last line included.
    pub len: u64,
}

impl HeaderLines {
    /// Opens `path` for reading its header lines.
    pub fn open(path: &Path, cap: u64) -> Result<HeaderLines, VolumeError> {
        use std::io::Read;
        let file = std::fs::File::open(path).map_err(io_err(path))?;
        Ok(HeaderLines {
            reader: std::io::BufReader::new(file.take(cap)),
            line: Vec::new(),
            cap,
            number: 0,
            len: 0,
        })
    }

    /// Reads the next line, newline included ([`HeaderLines::line`]);
    /// false at the end of the file or of the cap.
    pub fn advance(&mut self, path: &Path) -> Result<bool, VolumeError> {
        use std::io::BufRead;
        self.number += 1;
        self.line.clear();
        let n = self
            .reader
            .read_until(b'\n', &mut self.line)
            .map_err(io_err(path))?;
        self.len += n as u64;
        Ok(n > 0)
    }

    /// The line last read.
    pub fn line(&self) -> &[u8] {
        &self.line
    }

    /// Whether all of the cap has been read (the header is too long, or
    /// not a header).
    pub fn at_cap(&self) -> bool {
        self.len >= self.cap
    }

    /// Whether the cap cut the last line short.
    pub fn cut_short(&self) -> bool {
        !self.line.ends_with(b"\n") && self.at_cap()
    }

    /// `bytes` of the last line as text, or the message for a line that
    /// is not UTF-8.
    pub fn text<'a>(&self, bytes: &'a [u8]) -> Result<&'a str, String> {
        std::str::from_utf8(bytes).map_err(|e| {
            format!(
                "header line {} is not valid UTF-8 (bad byte at column {})",
                self.number,
                e.valid_up_to() + 1
            )
        })
    }
}
