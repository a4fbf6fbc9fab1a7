//! DICOM series reader and writer: one folder, one series, one file per
//! slice, parsed with dicom-rs (`dicom-object`). A file's header becomes
//! slices in `slices`, its pixel data values in `pixels`: native, RLE
//! Lossless, JPEG baseline and lossless and JPEG 2000 in Rust and JPEG-LS
//! through CharLS (`dicom-pixeldata`), JPEG Extended 8 and 12-bit here
//! (`jpeg`, which no Rust crate decodes at 12 bits).
//!
//! Assembling a volume from slices follows DICOM PS3.3 C.7.6.2 (Image Plane
//! Module): `ImageOrientationPatient` gives the row and column direction
//! cosines, their cross product is the slice normal, and each slice's
//! `ImagePositionPatient` projected on that normal orders the slices
//! (file names and `InstanceNumber` are not trusted: scanners and
//! anonymisers reorder them). `PixelSpacing` is (row spacing, column
//! spacing), i.e. (y, x). The slice spacing is the gap between consecutive
//! positions, which must be uniform: a gap of zero is a duplicated slice
//! and a gap more than 1% off the series' median gap is a missing (or
//! stray) slice, both refused naming the two files, since stacking them
//! anyway would give a silently sheared image. The volume's axes are the
//! row, column and normal directions, converted from DICOM's LPS to the
//! RAS of [`crate::orientation`], with the first slice's position as the
//! origin.
//!
//! Rescale Slope / Intercept (the Modality LUT) become the
//! [`FileVolume::rescale`] when every slice has the same; otherwise each
//! slice is rescaled into `f32` values. A CT's HU window is then given in
//! the scene (`window = [lo, hi]`), like any signed or rescaled data.
//!
//! Strictness, written down: every regular, non-hidden file in the folder
//! except `DICOMDIR` must be a DICOM file of the same series (one
//! `SeriesInstanceUID`, rows, columns, pixel spacing, orientation, bits
//! allocated and pixel representation); anything else is an error naming
//! the file. Subfolders are ignored. A single file given as the path
//! (`.dcm`, `.dicom`, `.ima`, or any name with the `DICM` magic) is read
//! alone: the folder is the way to the series.
//!
//! A multi-frame file (NumberOfFrames > 1) is its frames as slices, each
//! placed by its Per-frame Functional Groups (Plane Position; orientation,
//! pixel measures and pixel value transformation from the per-frame, then
//! the shared groups, then the top level, PS3.3 C.7.6.16), or for an RT
//! Dose by Grid Frame Offset Vector along the normal from the Image
//! Position (C.8.8.3.2), with Dose Grid Scaling as the slope where there is
//! no Rescale Slope; frames that say nowhere where they lie are refused.
//! Then they are sorted and checked as a series' slices are. Pixels are 1
//! (a segmentation's bitmap, native only), 8, 16 or 32 bits (32-bit ones
//! read from the decoded bytes, or for RLE decoded here, masked to Bits
//! Stored and sign-extended); only grayscale (MONOCHROME1/2) images; the
//! deflated syntax is inflated (through a 1032:1 cap) for the structure
//! check and parsed by dicom-rs. A
//! single-frame image with no Pixel Spacing (Imager Pixel Spacing taken
//! where given), Image Orientation or Image Position (a CR, a secondary
//! capture) reads with 1 mm pixels, axes along the patient's, at 0: a
//! multi-frame one or a series needs them.

use std::path::{Path, PathBuf};

use dicom_core::header::HasLength;
use dicom_core::value::PrimitiveValue;
use dicom_core::{DataElement, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject, OpenFileOptions};
use dicom_pixeldata::{ConvertOptions, ModalityLutOption, PixelDecoder};
use glam::DVec3;

use super::{FileVolume, Samples, ScalarType};
use crate::orientation::Orientation;
use crate::volume::{checked_voxel_count, VolumeError};

mod jpeg;
mod pixels;
mod slices;
mod structure;
mod write;

use slices::read_slices;

pub use structure::check_structure;
pub use write::write_series;

/// Relative tolerance on slice gaps (see the module notes).
pub const GAP_TOLERANCE: f64 = 0.01;

/// One parsed slice.
struct Slice {
    path: PathBuf,
    series: String,
    rows: u32,
    cols: u32,
    /// (row spacing, column spacing) = (y, x).
    pixel_spacing: [f64; 2],
    orientation: [f64; 6],
    position: DVec3,
    bits_allocated: u16,
    signed: bool,
    rescale: (f64, f64),
    thickness: Option<f64>,
    /// Stored values, row by row.
    values: Vec<f64>,
}

fn format_err(path: &Path, msg: String) -> VolumeError {
    VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    }
}

/// Which series of a folder holding several to read: by its position in
/// [`list_series`]' order (from 0) or by its Series Instance UID.
#[derive(Clone, Debug, PartialEq, Eq, serde::Deserialize)]
#[serde(untagged)]
pub enum SeriesChoice {
    Index(usize),
    Uid(String),
}

/// One series of a folder, as [`list_series`] describes it.
#[derive(Clone, Debug, PartialEq)]
pub struct SeriesInfo {
    pub uid: String,
    pub number: Option<i64>,
    pub modality: String,
    pub description: String,
    /// Its files, sorted by name.
    pub files: Vec<PathBuf>,
}

impl std::fmt::Display for SeriesInfo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let first = self
            .files
            .first()
            .and_then(|p| p.file_name())
            .unwrap_or_default();
        write!(
            f,
            "{} ({}, {} file(s) from {}",
            self.uid,
            self.modality,
            self.files.len(),
            first.to_string_lossy()
        )?;
        if !self.description.is_empty() {
            write!(f, ", \"{}\"", self.description)?;
        }
        write!(f, ")")
    }
}

/// The files of folder `dir` a series is read from: every regular,
/// non-hidden file but `DICOMDIR`, sorted by name.
fn folder_files(dir: &Path) -> Result<Vec<PathBuf>, VolumeError> {
    let entries = std::fs::read_dir(dir).map_err(super::io_err(dir))?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(super::io_err(dir))?;
        let name = entry.file_name();
        let name = name.to_string_lossy();
        if name.starts_with('.') || name.eq_ignore_ascii_case("DICOMDIR") {
            continue;
        }
        let path = entry.path();
        if path.is_file() {
            files.push(path);
        }
    }
    files.sort();
    if files.is_empty() {
        return Err(format_err(dir, "folder holds no DICOM files".to_string()));
    }
    Ok(files)
}

/// The series in folder `dir`, by Series Number then UID (the order
/// [`SeriesChoice::Index`] counts in). Reads the headers only; a file that
/// is not DICOM is an error naming it.
pub fn list_series(dir: &Path) -> Result<Vec<SeriesInfo>, VolumeError> {
    let mut series: Vec<SeriesInfo> = Vec::new();
    for path in folder_files(dir)? {
        let err = |msg: String| format_err(&path, msg);
        let bytes = std::fs::read(&path).map_err(super::io_err(&path))?;
        check_structure(&bytes).map_err(&err)?;
        drop(bytes);
        let obj = OpenFileOptions::new()
            .read_preamble(dicom_object::file::ReadPreamble::Always)
            .read_until(tags::PIXEL_DATA)
            .open_file(&path)
            .map_err(|e| err(format!("not a readable DICOM file: {e}")))?;
        let text = |tag| -> String {
            obj.element_opt(tag)
                .ok()
                .flatten()
                .and_then(|e| {
                    e.to_str()
                        .ok()
                        .map(|s| s.trim_end_matches(['\0', ' ']).to_string())
                })
                .unwrap_or_default()
        };
        let uid = text(tags::SERIES_INSTANCE_UID);
        if uid.is_empty() {
            return Err(err(
                "missing SeriesInstanceUID, needed to build a volume".to_string()
            ));
        }
        match series.iter_mut().find(|s| s.uid == uid) {
            Some(s) => s.files.push(path.clone()),
            None => series.push(SeriesInfo {
                number: text(tags::SERIES_NUMBER).trim().parse().ok(),
                modality: text(tags::MODALITY),
                description: text(tags::SERIES_DESCRIPTION),
                uid,
                files: vec![path.clone()],
            }),
        }
    }
    series.sort_by(|a, b| (a.number, &a.uid).cmp(&(b.number, &b.uid)));
    Ok(series)
}

/// Reads the DICOM series in folder `dir` (see the module notes): its only
/// series, or the one `choice` names where it holds several.
pub fn load_series(dir: &Path, choice: Option<&SeriesChoice>) -> Result<FileVolume, VolumeError> {
    let all = list_series(dir)?;
    let listing = || {
        all.iter()
            .enumerate()
            .map(|(i, s)| format!("[{i}] {s}"))
            .collect::<Vec<_>>()
            .join("; ")
    };
    let chosen = match choice {
        None if all.len() == 1 => &all[0],
        None => {
            return Err(format_err(
                dir,
                format!(
                    "folder holds {} series: {}; choose one with `series = N` or \
                     `series = \"UID\"` in the scene's [volume] table (or --series)",
                    all.len(),
                    listing()
                ),
            ))
        }
        Some(SeriesChoice::Index(i)) => all.get(*i).ok_or_else(|| {
            format_err(
                dir,
                format!(
                    "series = {i}: the folder holds {}: {}",
                    all.len(),
                    listing()
                ),
            )
        })?,
        Some(SeriesChoice::Uid(u)) => all.iter().find(|s| &s.uid == u).ok_or_else(|| {
            format_err(
                dir,
                format!("series = \"{u}\" is not in the folder: {}", listing()),
            )
        })?,
    };
    load_files(dir, &chosen.files)
}

/// Reads the DICOM series in folder `dir`: [`load_series`] with no choice.
pub fn load(dir: &Path) -> Result<FileVolume, VolumeError> {
    load_series(dir, None)
}

/// Reads one DICOM file as a volume: a single slice is one voxel deep (its
/// Slice Thickness, else 1 mm, as the spacing along the normal). The file
/// alone is read, not its series: a folder reads the series.
pub fn load_file(path: &Path) -> Result<FileVolume, VolumeError> {
    load_files(path, &[path.to_path_buf()])
}

/// True when `path` starts as a DICOM Part 10 file does (128 bytes of
/// preamble, then `DICM`).
pub fn has_magic(path: &Path) -> bool {
    use std::io::Read;
    let mut head = [0u8; 132];
    std::fs::File::open(path)
        .and_then(|mut f| f.read_exact(&mut head))
        .is_ok_and(|()| &head[128..] == b"DICM")
}

/// The volume of the slices in `files` (one series), named `label` in
/// errors about the whole.
fn load_files(label: &Path, files: &[PathBuf]) -> Result<FileVolume, VolumeError> {
    let dir = label;
    let mut slices = Vec::new();
    for p in files {
        slices.extend(read_slices(p, files.len() == 1)?);
    }

    let first = &slices[0];
    for s in &slices[1..] {
        let differ = |what: &str, a: String, b: String| {
            format_err(
                &s.path,
                format!(
                    "{what} {b} differs from {a} in {} (one folder must hold one series)",
                    first.path.display()
                ),
            )
        };
        if s.series != first.series {
            return Err(differ(
                "SeriesInstanceUID",
                first.series.clone(),
                s.series.clone(),
            ));
        }
        if (s.rows, s.cols) != (first.rows, first.cols) {
            return Err(differ(
                "Rows x Columns",
                format!("{}x{}", first.rows, first.cols),
                format!("{}x{}", s.rows, s.cols),
            ));
        }
        if s.pixel_spacing != first.pixel_spacing {
            return Err(differ(
                "PixelSpacing",
                format!("{:?}", first.pixel_spacing),
                format!("{:?}", s.pixel_spacing),
            ));
        }
        if s.orientation
            .iter()
            .zip(&first.orientation)
            .any(|(a, b)| (a - b).abs() > 1e-4)
        {
            return Err(differ(
                "ImageOrientationPatient",
                format!("{:?}", first.orientation),
                format!("{:?}", s.orientation),
            ));
        }
        if (s.bits_allocated, s.signed) != (first.bits_allocated, first.signed) {
            return Err(differ(
                "BitsAllocated / PixelRepresentation",
                format!("{} / {}", first.bits_allocated, u8::from(first.signed)),
                format!("{} / {}", s.bits_allocated, u8::from(s.signed)),
            ));
        }
    }

    let (o, rows, cols, ps, bits_allocated, signed) = (
        first.orientation,
        first.rows,
        first.cols,
        first.pixel_spacing,
        first.bits_allocated,
        first.signed,
    );
    let normal = DVec3::new(o[0], o[1], o[2]).cross(DVec3::new(o[3], o[4], o[5]));
    let depth = |s: &Slice| s.position.dot(normal);
    slices.sort_by(|a, b| depth(a).total_cmp(&depth(b)));

    let dz = if slices.len() == 1 {
        slices[0].thickness.unwrap_or(1.0)
    } else {
        slice_gap(&slices, &depth)?
    };
    let dims = [cols, rows, slices.len() as u32];
    checked_voxel_count(dims).map_err(|e| super::in_file(dir, e))?;
    let spacing = [ps[1], ps[0], dz];

    let same_rescale = slices.iter().all(|s| s.rescale == slices[0].rescale);
    let all = slices.iter().flat_map(|s| s.values.iter().copied());
    let (samples, rescale) = if !same_rescale {
        let mut v = Vec::new();
        for s in &slices {
            v.extend(
                s.values
                    .iter()
                    .map(|&x| (s.rescale.0 * x + s.rescale.1) as f32),
            );
        }
        (Samples::F32(v), (1.0, 0.0))
    } else {
        // Stored values are integers in the declared type's range (the
        // decoder masks to BitsStored and sign-extends), so the casts are exact.
        let samples = match (bits_allocated, signed) {
            (1 | 8, false) => Samples::U8(all.map(|x| x as u8).collect()),
            (8, true) => Samples::I8(all.map(|x| x as i8).collect()),
            (16, false) => Samples::U16(all.map(|x| x as u16).collect()),
            (16, true) => Samples::I16(all.map(|x| x as i16).collect()),
            (_, false) => Samples::U32(all.map(|x| x as u32).collect()),
            (_, true) => Samples::I32(all.map(|x| x as i32).collect()),
        };
        (samples, slices[0].rescale)
    };
    let mut v = FileVolume::new(dir, dims, spacing, samples, rescale)?;
    let axes = [
        DVec3::new(o[0], o[1], o[2]),
        DVec3::new(o[3], o[4], o[5]),
        normal,
    ];
    v.orientation = Orientation::from_lps(axes, slices[0].position).map_err(|e| {
        format_err(
            &slices[0].path,
            format!("ImageOrientationPatient / ImagePositionPatient: {e}"),
        )
    })?;
    Ok(v)
}

/// The uniform gap between consecutive sorted slices, or the error naming
/// the two files around a duplicate or a missing slice.
fn slice_gap(slices: &[Slice], depth: &dyn Fn(&Slice) -> f64) -> Result<f64, VolumeError> {
    let gaps: Vec<f64> = slices
        .windows(2)
        .map(|w| depth(&w[1]) - depth(&w[0]))
        .collect();
    for (i, &g) in gaps.iter().enumerate() {
        if g.abs() < 1e-6 {
            return Err(format_err(
                &slices[i + 1].path,
                format!(
                    "duplicate slice: same position ({:.4} mm along the normal) as {}",
                    depth(&slices[i]),
                    slices[i].path.display()
                ),
            ));
        }
    }
    let mut sorted = gaps.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted[sorted.len() / 2];
    for (i, &g) in gaps.iter().enumerate() {
        if (g - median).abs() > GAP_TOLERANCE * median {
            let what = if g > median {
                "missing slice(s)"
            } else {
                "stray slice"
            };
            return Err(format_err(
                &slices[i + 1].path,
                format!(
                    "{what}: gap of {g:.4} mm after {} where the series spacing is {median:.4} mm",
                    slices[i].path.display()
                ),
            ));
        }
    }
    Ok(gaps.iter().sum::<f64>() / gaps.len() as f64)
}

/// Deepest nesting of sequences and items accepted (real files use a few).
const MAX_NESTING: usize = 32;
