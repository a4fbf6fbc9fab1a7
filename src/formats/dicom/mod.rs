//! DICOM series reader and writer: one folder, one series, one file per
//! slice, parsed with dicom-rs (`dicom-object`; pixel data decoded by
//! `dicom-pixeldata`: native, RLE Lossless, 8-bit JPEG (baseline,
//! lossless) and JPEG 2000 in Rust, JPEG-LS through CharLS; 12-bit JPEG,
//! which no Rust decoder reads, is refused by name).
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

mod structure;
mod write;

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

/// An element of a functional group: `seq` (a functional group macro's
/// sequence, e.g. Plane Position) of the first of `groups` that holds it,
/// its first item's `tag`.
fn group_element<'a>(
    groups: &[Option<&'a InMemDicomObject>],
    seq: dicom_core::Tag,
    tag: dicom_core::Tag,
) -> Option<&'a dicom_object::mem::InMemElement> {
    groups.iter().flatten().find_map(|g| {
        let item = g.element_opt(seq).ok()??.items()?.first()?;
        item.element_opt(tag).ok()?
    })
}

/// The 32-bit pixels of RLE Lossless `fragments` (PS3.5 Annex G): one
/// fragment per frame, each a 64-byte header (the segment count, 4, and
/// their offsets) then four PackBits segments, the most significant byte
/// first.
fn rle_words(fragments: &[Vec<u8>], frames: u32, per: u64) -> Result<Vec<u32>, String> {
    if fragments.len() != frames as usize {
        return Err(format!(
            "RLE PixelData has {} fragments for {frames} frame(s): precast reads one per frame",
            fragments.len()
        ));
    }
    let per = per as usize;
    let mut out = Vec::with_capacity(per * frames as usize);
    for (f, frag) in fragments.iter().enumerate() {
        let word = |i: usize| {
            frag.get(4 * i..4 * i + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        };
        if word(0) != Some(4) {
            return Err(format!(
                "RLE frame {f}: {:?} segments, 32-bit pixels need 4",
                word(0)
            ));
        }
        let mut planes = Vec::with_capacity(4);
        for seg in 0..4 {
            let start = word(1 + seg).unwrap_or(usize::MAX);
            let end = if seg == 3 {
                frag.len()
            } else {
                word(2 + seg).unwrap_or(usize::MAX)
            };
            let data = frag
                .get(start..end)
                .ok_or_else(|| format!("RLE frame {f}: segment {seg} lies outside the fragment"))?;
            let plane = packbits(data, per);
            if plane.len() < per {
                return Err(format!(
                    "RLE frame {f}: segment {seg} decodes to {} of {per} bytes",
                    plane.len()
                ));
            }
            planes.push(plane);
        }
        out.extend(
            (0..per).map(|i| {
                u32::from_be_bytes([planes[0][i], planes[1][i], planes[2][i], planes[3][i]])
            }),
        );
    }
    Ok(out)
}

/// A PackBits stream decoded to at most `limit` bytes.
fn packbits(data: &[u8], limit: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(limit);
    let mut i = 0;
    while i < data.len() && out.len() < limit {
        let n = data[i] as i8;
        i += 1;
        if n >= 0 {
            let k = (n as usize + 1).min(data.len() - i);
            out.extend_from_slice(&data[i..i + k]);
            i += k;
        } else if n != -128 {
            if let Some(&b) = data.get(i) {
                out.extend(std::iter::repeat_n(b, (1 - isize::from(n)) as usize));
            }
            i += 1;
        }
    }
    out.truncate(limit);
    out
}

/// The numbers an element holds: none for an empty one (a Type 2
/// attribute left blank), a Decimal String's text where a file stores it
/// as bytes of unknown VR (UN), else its values.
fn floats_of(e: &dicom_object::mem::InMemElement) -> Result<Vec<f64>, String> {
    match e.value().primitive() {
        Some(PrimitiveValue::Empty) => Ok(Vec::new()),
        Some(PrimitiveValue::U8(bytes)) if e.vr() == VR::UN => {
            let text =
                std::str::from_utf8(bytes).map_err(|_| "bytes that are not text".to_string())?;
            text.trim_end_matches(['\0', ' '])
                .split('\\')
                .map(|t| {
                    t.trim()
                        .parse::<f64>()
                        .map_err(|_| format!("'{t}' is not a number"))
                })
                .collect()
        }
        _ => e.to_multi_float64().map_err(|err| err.to_string()),
    }
}

/// The numbers of `e` (`name` in errors): `n` finite values.
fn numbers(e: &dicom_object::mem::InMemElement, name: &str, n: usize) -> Result<Vec<f64>, String> {
    let v = floats_of(e).map_err(|err| format!("{name} is not numeric: {err}"))?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        return Err(format!("{name} must be {n} finite numbers, got {v:?}"));
    }
    Ok(v)
}

/// Parses one file into its slices: one for a single-frame file, one per
/// frame of a multi-frame one (each frame's position from the Per-frame
/// Functional Groups, or for an RT Dose from Grid Frame Offset Vector).
fn read_slices(path: &Path, lone: bool) -> Result<Vec<Slice>, VolumeError> {
    let err = |msg: String| format_err(path, msg);
    let bytes = std::fs::read(path).map_err(super::io_err(path))?;
    check_structure(&bytes).map_err(&err)?;
    drop(bytes);
    let obj = OpenFileOptions::new()
        .read_preamble(dicom_object::file::ReadPreamble::Always)
        .open_file(path)
        .map_err(|e| err(format!("not a readable DICOM file: {e}")))?;
    let get = |tag, name: &str| {
        obj.element_opt(tag)
            .map_err(|e| err(format!("{name}: {e}")))
    };
    let need = |tag, name: &str| {
        get(tag, name)?.ok_or_else(|| err(format!("missing {name}, needed to build a volume")))
    };
    let uint = |tag, name: &str| -> Result<u32, VolumeError> {
        need(tag, name)?
            .to_int::<u32>()
            .map_err(|e| err(format!("{name} is not a whole number: {e}")))
    };
    let opt_float = |e: Option<&dicom_object::mem::InMemElement>,
                     name: &str|
     -> Result<Option<f64>, VolumeError> {
        match e {
            None => Ok(None),
            Some(e) => {
                let v = floats_of(e).map_err(|e| err(format!("{name} is not numeric: {e}")))?;
                match v.first() {
                    None => Ok(None),
                    Some(v) if v.is_finite() => Ok(Some(*v)),
                    Some(v) => Err(err(format!("{name} is {v}"))),
                }
            }
        }
    };

    // A lone file needs no series to belong to.
    let series = match get(tags::SERIES_INSTANCE_UID, "SeriesInstanceUID")? {
        None if lone => String::new(),
        _ => need(tags::SERIES_INSTANCE_UID, "SeriesInstanceUID")?
            .to_str()
            .map_err(|e| err(format!("SeriesInstanceUID: {e}")))?
            .trim_end_matches(['\0', ' '])
            .to_string(),
    };
    let rows = uint(tags::ROWS, "Rows")?;
    let cols = uint(tags::COLUMNS, "Columns")?;
    if rows == 0 || cols == 0 {
        return Err(err(format!("image is {cols}x{rows} pixels")));
    }
    let samples = uint(tags::SAMPLES_PER_PIXEL, "SamplesPerPixel")?;
    if samples != 1 {
        return Err(err(format!(
            "SamplesPerPixel = {samples}: only single-channel (grayscale) images are supported"
        )));
    }
    if let Some(e) = get(
        tags::PHOTOMETRIC_INTERPRETATION,
        "PhotometricInterpretation",
    )? {
        let pi = e.to_str().unwrap_or_default();
        let pi = pi.trim_end_matches(['\0', ' ']);
        if pi != "MONOCHROME1" && pi != "MONOCHROME2" {
            return Err(err(format!(
                "PhotometricInterpretation = {pi}: precast reads grayscale images (MONOCHROME1, \
                 MONOCHROME2), not palette or colour ones"
            )));
        }
    }
    let frames = match get(tags::NUMBER_OF_FRAMES, "NumberOfFrames")? {
        None => 1,
        Some(f) => f.to_int::<u32>().ok().filter(|&n| n >= 1).ok_or_else(|| {
            err(format!(
                "NumberOfFrames = {}: not a frame count",
                f.to_str().unwrap_or_default()
            ))
        })?,
    };
    let bits_allocated = uint(tags::BITS_ALLOCATED, "BitsAllocated")?;
    if ![1, 8, 16, 32].contains(&bits_allocated) {
        return Err(err(format!(
            "BitsAllocated = {bits_allocated}: precast reads 1-bit (segmentation), 8-, 16- and \
             32-bit pixels"
        )));
    }
    let signed = match uint(tags::PIXEL_REPRESENTATION, "PixelRepresentation")? {
        0 => false,
        1 => true,
        other => {
            return Err(err(format!(
                "PixelRepresentation = {other} (must be 0 or 1)"
            )))
        }
    };

    // Geometry per frame: the frame's own functional groups, then the
    // shared ones, then the top-level attributes (PS3.3 C.7.6.16).
    let item = |tag| -> Option<Vec<&InMemDicomObject>> {
        Some(obj.element_opt(tag).ok()??.items()?.iter().collect())
    };
    let shared = item(tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE).and_then(|v| v.first().copied());
    let per_frame = item(tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE).unwrap_or_default();
    if frames > 1 && !per_frame.is_empty() && per_frame.len() != frames as usize {
        return Err(err(format!(
            "PerFrameFunctionalGroupsSequence has {} items for NumberOfFrames = {frames}",
            per_frame.len()
        )));
    }
    let top: &InMemDicomObject = &obj;
    let groups = |f: usize| [per_frame.get(f).copied(), shared, Some(top)];
    let lookup = |f: usize, seq, tag| {
        group_element(&groups(f), seq, tag).or_else(|| top.element_opt(tag).ok().flatten())
    };
    let single = frames == 1;
    let ps = match lookup(0, tags::PIXEL_MEASURES_SEQUENCE, tags::PIXEL_SPACING)
        .or_else(|| top.element_opt(tags::IMAGER_PIXEL_SPACING).ok().flatten())
    {
        Some(e) => numbers(e, "PixelSpacing", 2).map_err(&err)?,
        // A lone projection image (CR, DX, secondary capture) may carry
        // none: 1 mm, as the pixel's size in an image with no scale.
        None if single => vec![1.0, 1.0],
        None => {
            return Err(err(
                "missing PixelSpacing, needed to build a volume".to_string()
            ))
        }
    };
    if ps.iter().any(|&s| s <= 0.0) {
        return Err(err(format!("PixelSpacing {ps:?} must be > 0")));
    }
    let iop = match lookup(
        0,
        tags::PLANE_ORIENTATION_SEQUENCE,
        tags::IMAGE_ORIENTATION_PATIENT,
    ) {
        Some(e) => numbers(e, "ImageOrientationPatient", 6).map_err(&err)?,
        None if single => vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        None => {
            return Err(err(
                "missing ImageOrientationPatient, needed to build a volume".to_string(),
            ))
        }
    };
    let (r, c) = (
        DVec3::new(iop[0], iop[1], iop[2]),
        DVec3::new(iop[3], iop[4], iop[5]),
    );
    if (r.length() - 1.0).abs() > 1e-3 || (c.length() - 1.0).abs() > 1e-3 || r.dot(c).abs() > 1e-3 {
        return Err(err(format!(
            "ImageOrientationPatient {iop:?} is not two orthogonal unit vectors"
        )));
    }
    let normal = r.cross(c);
    // RT Dose: frames at Grid Frame Offset Vector along the normal from
    // the Image Position (PS3.3 C.8.8.3.2; offsets relative to the first).
    let offsets = match get(tags::GRID_FRAME_OFFSET_VECTOR, "GridFrameOffsetVector")? {
        Some(e) if frames > 1 => {
            Some(numbers(e, "GridFrameOffsetVector", frames as usize).map_err(&err)?)
        }
        _ => None,
    };
    let mut positions = Vec::with_capacity(frames as usize);
    for f in 0..frames as usize {
        let own = group_element(
            &[per_frame.get(f).copied(), shared],
            tags::PLANE_POSITION_SEQUENCE,
            tags::IMAGE_POSITION_PATIENT,
        );
        let p = match (own, &offsets) {
            (Some(e), _) => {
                DVec3::from_slice(&numbers(e, "ImagePositionPatient", 3).map_err(&err)?)
            }
            (None, Some(o)) => {
                let e = need(tags::IMAGE_POSITION_PATIENT, "ImagePositionPatient")?;
                let p0 = DVec3::from_slice(&numbers(e, "ImagePositionPatient", 3).map_err(&err)?);
                p0 + normal * (o[f] - o[0])
            }
            (None, None) if single => {
                match get(tags::IMAGE_POSITION_PATIENT, "ImagePositionPatient")? {
                    Some(e) => {
                        DVec3::from_slice(&numbers(e, "ImagePositionPatient", 3).map_err(&err)?)
                    }
                    None => DVec3::ZERO,
                }
            }
            (None, None) => {
                return Err(err(format!(
                    "NumberOfFrames = {frames} with no position per frame (no Plane Position \
                     functional group, no GridFrameOffsetVector): the frames cannot be placed"
                )))
            }
        };
        positions.push(p);
    }
    // Rescale: Pixel Value Transformation, the top level, or an RT Dose's
    // Dose Grid Scaling.
    let rescale_of = |f: usize| -> Result<(f64, f64), VolumeError> {
        let slope = opt_float(
            lookup(
                f,
                tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                tags::RESCALE_SLOPE,
            ),
            "RescaleSlope",
        )?;
        let dose = opt_float(
            top.element_opt(tags::DOSE_GRID_SCALING).ok().flatten(),
            "DoseGridScaling",
        )?;
        let slope = slope.or(dose).unwrap_or(1.0);
        let intercept = opt_float(
            lookup(
                f,
                tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
                tags::RESCALE_INTERCEPT,
            ),
            "RescaleIntercept",
        )?
        .unwrap_or(0.0);
        if slope == 0.0 {
            return Err(err("RescaleSlope is 0".to_string()));
        }
        Ok((slope, intercept))
    };
    let thickness = opt_float(
        lookup(0, tags::PIXEL_MEASURES_SEQUENCE, tags::SLICE_THICKNESS),
        "SliceThickness",
    )?
    .filter(|&t| t > 0.0);

    // The decoders allocate Rows x Columns samples (and precast 8 bytes per
    // sample) from the header's word alone: check that the pixel data can
    // hold that many before decoding, so a small file claiming a huge image
    // fails fast (a fuzz finding: inputs of a few KB cost up to 1.3 GB).
    let ts = obj
        .meta()
        .transfer_syntax()
        .trim_end_matches('\0')
        .to_string();
    // Bits Stored (1..=BitsAllocated; BitsAllocated where absent or out of
    // range): what 32-bit words are masked to, signed values extended from.
    let stored = match get(tags::BITS_STORED, "BitsStored")? {
        Some(e) => e
            .to_int::<u32>()
            .ok()
            .filter(|b| (1..=bits_allocated).contains(b)),
        None => None,
    }
    .unwrap_or(bits_allocated);
    let pixel = need(tags::PIXEL_DATA, "PixelData")?;
    let per = u64::from(rows) * u64::from(cols);
    // 1-bit pixels are packed 8 to a byte across frames (PS3.5 8.1.1).
    let want = (per * u64::from(frames) * u64::from(bits_allocated)).div_ceil(8);
    match pixel.value() {
        dicom_core::value::Value::PixelSequence(seq) => {
            // Encapsulated: a PackBits (RLE) run of 2 bytes decodes to at
            // most 128, so an RLE frame holds at most 64x its compressed
            // size; JPEG and JPEG 2000 reach further (a flat 8x8 block in a
            // few bits), so they get 4096x: still a bound on what a small
            // file can make the decoders allocate.
            let have: u64 = seq.fragments().iter().map(|f| f.len() as u64).sum();
            let rle = ts == "1.2.840.10008.1.2.5";
            let ratio = if rle { 64 } else { 4096 };
            if want > ratio * have + 64 {
                return Err(err(format!(
                    "PixelData is {have} compressed bytes, too few for {frames} frame(s) of \
                     {cols}x{rows} {bits_allocated}-bit pixels ({want} bytes)"
                )));
            }
        }
        _ => {
            let have = pixel.header().length().get().map(u64::from);
            // Odd lengths are padded to even (PS3.5 7.1.1); bytes beyond
            // the frames (trailing padding, as pydicom also allows) are
            // not read.
            if have.is_none_or(|h| h < want) {
                return Err(err(format!(
                    "PixelData holds {} bytes, {frames} frame(s) of Rows x Columns = {cols}x{rows} \
                     {bits_allocated}-bit pixels need {want}",
                    have.map_or("an undefined number of".to_string(), |h| h.to_string())
                )));
            }
        }
    }
    // dicom-rs 0.10 decodes RLE Lossless up to 16 bits: 32-bit RLE frames
    // are decoded here (`rle_words`).
    let rle32 = bits_allocated == 32 && ts == "1.2.840.10008.1.2.5";
    let decoded = if rle32 {
        None
    } else {
        Some(obj.decode_pixel_data().map_err(|e| {
            let why = match ts.as_str() {
                "1.2.840.10008.1.2.4.51" => " (JPEG extended: 12-bit JPEG is not decoded)",
                _ => "",
            };
            err(format!(
                "cannot decode PixelData of transfer syntax {ts}{why}: {e}"
            ))
        })?)
    };
    let decoded_bytes = || decoded.as_ref().map_or(&[][..], |d| d.data());
    let options = ConvertOptions::new().with_modality_lut(ModalityLutOption::None);
    let mut values: Vec<f64> = if bits_allocated == 32 {
        // dicom-pixeldata 0.10 converts 1-, 8- and 16-bit samples only: the
        // 32-bit words are read here, masked to BitsStored and sign-extended
        // as PS3.5 8.1.1 says.
        let shift = 32 - stored;
        let big = ts == "1.2.840.10008.1.2.2";
        let words: Vec<u32> = if rle32 {
            let dicom_core::value::Value::PixelSequence(seq) = pixel.value() else {
                return Err(err("RLE PixelData is not encapsulated".to_string()));
            };
            rle_words(seq.fragments(), frames, per).map_err(&err)?
        } else {
            decoded_bytes()
                .chunks_exact(4)
                .map(|c| {
                    // dicom-object swaps an OW value's 16-bit words into
                    // native order, leaving a big-endian file's word pairs
                    // high word first.
                    if big {
                        (u32::from(u16::from_le_bytes([c[0], c[1]])) << 16)
                            | u32::from(u16::from_le_bytes([c[2], c[3]]))
                    } else {
                        u32::from_le_bytes([c[0], c[1], c[2], c[3]])
                    }
                })
                .collect()
        };
        words
            .into_iter()
            .map(|w| {
                let w = w << shift;
                if signed {
                    f64::from((w as i32) >> shift)
                } else {
                    f64::from(w >> shift)
                }
            })
            .collect()
    } else if bits_allocated == 1 {
        // Packed 8 to a byte, the first pixel in the lowest bit (PS3.5
        // 8.1.1, 8.2); dicom-pixeldata 0.10 does not convert 1-bit data.
        // Native (uncompressed) data only: the element's bytes.
        let bytes = pixel
            .to_bytes()
            .map_err(|e| err(format!("1-bit PixelData: {e}")))?;
        bytes
            .iter()
            .flat_map(|&byte| (0..8).map(move |bit| f64::from((byte >> bit) & 1)))
            .collect()
    } else {
        decoded
            .as_ref()
            .ok_or_else(|| err("PixelData was not decoded".to_string()))?
            .to_vec_with_options(&options)
            .map_err(|e| err(format!("cannot convert PixelData: {e}")))?
    };
    if signed && bits_allocated < 32 {
        // Values a signed BitsStored cannot hold are its two's complement
        // read unsigned: dicom-pixeldata 0.10 yields signed 8-bit samples as
        // their bytes (0..=255), and a JPEG 2000 codestream may say unsigned
        // where Pixel Representation says signed (pydicom, too, follows
        // the data set).
        let full = f64::from(1u32 << stored);
        for v in &mut values {
            if *v >= full / 2.0 {
                *v -= full;
            }
        }
    }
    let expected = per * u64::from(frames);
    if (values.len() as u64) < expected {
        return Err(err(format!(
            "PixelData holds {} pixels, {frames} frame(s) of Rows x Columns = {cols}x{rows} need \
             {expected}",
            values.len()
        )));
    }
    values.truncate(expected as usize);
    let mut out = Vec::with_capacity(frames as usize);
    for (f, chunk) in values.chunks_exact(per as usize).enumerate() {
        out.push(Slice {
            path: if single {
                path.to_path_buf()
            } else {
                PathBuf::from(format!("{} (frame {})", path.display(), f + 1))
            },
            series: series.clone(),
            rows,
            cols,
            pixel_spacing: [ps[0], ps[1]],
            orientation: [iop[0], iop[1], iop[2], iop[3], iop[4], iop[5]],
            position: positions[f],
            bits_allocated: bits_allocated as u16,
            signed,
            rescale: rescale_of(f)?,
            thickness,
            values: chunk.to_vec(),
        });
    }
    Ok(out)
}
