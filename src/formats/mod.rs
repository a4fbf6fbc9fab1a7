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

pub mod dicom;
pub mod mhd;
pub mod nifti;
pub mod nrrd;
pub mod raw;

use std::path::Path;

use std::path::PathBuf;

use crate::volume::{check_spacing, checked_voxel_count, crop_rows, Volume, VolumeError};

/// Element type of the voxels in a file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ScalarType {
    /// Unsigned 8-bit integer (MetaImage `MET_UCHAR`).
    U8,
    /// Signed 8-bit integer (MetaImage `MET_CHAR`).
    I8,
    /// Unsigned 16-bit integer (MetaImage `MET_USHORT`).
    U16,
    /// Signed 16-bit integer (MetaImage `MET_SHORT`), e.g. CT in HU.
    I16,
    /// IEEE 754 single precision (MetaImage `MET_FLOAT`).
    F32,
}

impl ScalarType {
    /// Every type, for tests and messages.
    pub const ALL: [ScalarType; 5] = [
        ScalarType::U8,
        ScalarType::I8,
        ScalarType::U16,
        ScalarType::I16,
        ScalarType::F32,
    ];

    /// Bytes per voxel in the file.
    pub fn size_bytes(self) -> u64 {
        match self {
            ScalarType::U8 | ScalarType::I8 => 1,
            ScalarType::U16 | ScalarType::I16 => 2,
            ScalarType::F32 => 4,
        }
    }

    /// Precision of the renderer's volume when this type is converted
    /// through a window with no `bits` given: 8 for the 8-bit types, 16
    /// otherwise (see [`FileVolume::to_volume`]).
    pub fn bits(self) -> u8 {
        match self {
            ScalarType::U8 | ScalarType::I8 => 8,
            _ => 16,
        }
    }

    /// The unsigned type that stores a volume of `bits` precision without loss.
    pub fn for_bits(bits: u8) -> Option<ScalarType> {
        match bits {
            8 => Some(ScalarType::U8),
            16 => Some(ScalarType::U16),
            _ => None,
        }
    }

    /// Lower-case name as scene files spell it (`u8`, `i16`, `f32`...).
    pub fn name(self) -> &'static str {
        match self {
            ScalarType::U8 => "u8",
            ScalarType::I8 => "i8",
            ScalarType::U16 => "u16",
            ScalarType::I16 => "i16",
            ScalarType::F32 => "f32",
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

/// Voxel values exactly as a file stores them, one vector per element type.
#[derive(Clone, Debug, PartialEq)]
pub enum Samples {
    U8(Vec<u8>),
    I8(Vec<i8>),
    U16(Vec<u16>),
    I16(Vec<i16>),
    F32(Vec<f32>),
}

impl Samples {
    /// The element type.
    pub fn scalar(&self) -> ScalarType {
        match self {
            Samples::U8(_) => ScalarType::U8,
            Samples::I8(_) => ScalarType::I8,
            Samples::U16(_) => ScalarType::U16,
            Samples::I16(_) => ScalarType::I16,
            Samples::F32(_) => ScalarType::F32,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Samples::U8(v) => v.len(),
            Samples::I8(v) => v.len(),
            Samples::U16(v) => v.len(),
            Samples::I16(v) => v.len(),
            Samples::F32(v) => v.len(),
        }
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` as `f64` (exact for every type).
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Samples::U8(v) => f64::from(v[i]),
            Samples::I8(v) => f64::from(v[i]),
            Samples::U16(v) => f64::from(v[i]),
            Samples::I16(v) => f64::from(v[i]),
            Samples::F32(v) => f64::from(v[i]),
        }
    }
}

/// Decodes `bytes` (whose length must be a multiple of the element size)
/// into values of type `scalar`.
pub fn decode(bytes: &[u8], scalar: ScalarType, endian: Endian) -> Samples {
    fn words<const N: usize, T>(
        bytes: &[u8],
        endian: Endian,
        le: fn([u8; N]) -> T,
        be: fn([u8; N]) -> T,
    ) -> Vec<T> {
        bytes
            .chunks_exact(N)
            .map(|c| {
                let mut a = [0u8; N];
                a.copy_from_slice(c);
                match endian {
                    Endian::Little => le(a),
                    Endian::Big => be(a),
                }
            })
            .collect()
    }
    match scalar {
        ScalarType::U8 => Samples::U8(bytes.to_vec()),
        ScalarType::I8 => Samples::I8(bytes.iter().map(|&b| b as i8).collect()),
        ScalarType::U16 => {
            Samples::U16(words(bytes, endian, u16::from_le_bytes, u16::from_be_bytes))
        }
        ScalarType::I16 => {
            Samples::I16(words(bytes, endian, i16::from_le_bytes, i16::from_be_bytes))
        }
        ScalarType::F32 => {
            Samples::F32(words(bytes, endian, f32::from_le_bytes, f32::from_be_bytes))
        }
    }
}

/// Encodes `samples` with the given byte order (the inverse of [`decode`]).
pub fn encode(samples: &Samples, endian: Endian) -> Vec<u8> {
    fn put<const N: usize, T: Copy>(
        v: &[T],
        endian: Endian,
        le: fn(T) -> [u8; N],
        be: fn(T) -> [u8; N],
    ) -> Vec<u8> {
        v.iter()
            .flat_map(|&x| match endian {
                Endian::Little => le(x),
                Endian::Big => be(x),
            })
            .collect()
    }
    match samples {
        Samples::U8(v) => v.clone(),
        Samples::I8(v) => v.iter().map(|&x| x as u8).collect(),
        Samples::U16(v) => put(v, endian, u16::to_le_bytes, u16::to_be_bytes),
        Samples::I16(v) => put(v, endian, i16::to_le_bytes, i16::to_be_bytes),
        Samples::F32(v) => put(v, endian, f32::to_le_bytes, f32::to_be_bytes),
    }
}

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
        let max = f64::from((1u32 << bits) - 1);
        let mut data = Vec::with_capacity(self.samples.len());
        for i in 0..self.samples.len() {
            let v = self.value(i);
            if v.is_nan() {
                return Err(fmt(format!("voxel {i} is NaN")));
            }
            // Same literal order as Volume::requantize.
            data.push((((v - lo) / (hi - lo)).clamp(0.0, 1.0) * max).round() as u16);
        }
        Volume::new(self.dims, self.spacing, bits, data).map_err(|e| in_file(&self.path, e))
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
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("mhd") | Some("mha") => mhd::load(path),
        Some("nrrd") | Some("nhdr") => nrrd::load(path),
        Some("nii") => nifti::load(path),
        _ => Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: "unrecognised volume file extension (expected .mhd, .mha, .nrrd, \
                  .nhdr, .nii or .nii.gz, or a folder of DICOM files); for a headerless raw file give its raw \
                  parameters (dims, scalar type, endianness, spacing, header bytes)"
                .to_string(),
        }),
    }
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
        };
        FileVolume::new(&self.path, region.size, self.spacing, samples, self.rescale)
    }
}

/// Like [`load_path`], only the voxels of `region`. Uncompressed MetaImage
/// and raw NRRD data are read box row by box row (the rest of the file is
/// never read, and the whole file may exceed [`Volume::MAX_VOXELS`]: only
/// the box must not); compressed data, NIfTI and DICOM are read whole and
/// cropped.
pub fn load_path_region(path: &Path, region: &Region) -> Result<FileVolume, VolumeError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        _ if path.is_dir() => load_path(path)?.crop(region),
        Some("mhd") | Some("mha") => mhd::load_region(path, Some(region)),
        Some("nrrd") | Some("nhdr") => nrrd::load_region(path, Some(region)),
        _ => load_path(path)?.crop(region),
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
    /// Where the uncompressed voxel block lies, if it is one.
    pub(crate) block: Option<Block>,
}

/// An uncompressed voxel block in a file.
#[derive(Clone, Debug)]
pub(crate) struct Block {
    pub data_path: PathBuf,
    pub endian: Endian,
    pub offset: raw::DataOffset,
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
                let mut v = raw::read_block_region(
                    &b.data_path,
                    self.dims,
                    self.scalar,
                    b.endian,
                    self.spacing,
                    b.offset,
                    Some(region),
                )?;
                v.rescale = self.rescale;
                Ok(v)
            }
            None => load_path_region(&self.path, region),
        }
    }
}

/// The header of a MetaImage or NRRD file (`None` for other formats, which
/// are read whole).
pub fn probe_path(path: &Path) -> Result<Option<Probe>, VolumeError> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        _ if path.is_dir() => Ok(None),
        Some("mhd") | Some("mha") => mhd::probe(path).map(Some),
        Some("nrrd") | Some("nhdr") => nrrd::probe(path).map(Some),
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
    } else {
        Err(VolumeError::Format {
            path: out.to_path_buf(),
            msg: "unrecognised output format (use .mhd, .mha, .nrrd, .nhdr, .nii, .nii.gz, \
                  or a folder name ending in '/' for a DICOM series)"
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
