//! DICOM series reader and writer: one folder, one series, one file per
//! slice, parsed with dicom-rs (`dicom-object`; pixel data decoded by
//! `dicom-pixeldata`: native, RLE Lossless, JPEG baseline, extended and
//! lossless, and JPEG 2000 transfer syntaxes, all pure Rust; JPEG-LS,
//! which only a C++ codec decodes, is refused with its name).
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
//! alone, a one-slice volume: the folder is the way to the series.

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

/// Reads the DICOM series in folder `dir` (see the module notes).
pub fn load(dir: &Path) -> Result<FileVolume, VolumeError> {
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
    load_files(dir, &files)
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
    let mut slices = files
        .iter()
        .map(|p| read_slice(p))
        .collect::<Result<Vec<_>, _>>()?;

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
            (8, false) => Samples::U8(all.map(|x| x as u8).collect()),
            (8, true) => Samples::I8(all.map(|x| x as i8).collect()),
            (16, false) => Samples::U16(all.map(|x| x as u16).collect()),
            _ => Samples::I16(all.map(|x| x as i16).collect()),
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

/// Parses one slice file.
fn read_slice(path: &Path) -> Result<Slice, VolumeError> {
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
    let floats = |tag, name: &str, n: usize| -> Result<Vec<f64>, VolumeError> {
        let v = need(tag, name)?
            .to_multi_float64()
            .map_err(|e| err(format!("{name} is not numeric: {e}")))?;
        if v.len() != n || v.iter().any(|x| !x.is_finite()) {
            return Err(err(format!("{name} must be {n} finite numbers, got {v:?}")));
        }
        Ok(v)
    };
    let opt_float = |tag, name: &str| -> Result<Option<f64>, VolumeError> {
        match get(tag, name)? {
            None => Ok(None),
            Some(e) => {
                let v = e
                    .to_float64()
                    .map_err(|e| err(format!("{name} is not numeric: {e}")))?;
                if v.is_finite() {
                    Ok(Some(v))
                } else {
                    Err(err(format!("{name} is {v}")))
                }
            }
        }
    };

    let series = need(tags::SERIES_INSTANCE_UID, "SeriesInstanceUID")?
        .to_str()
        .map_err(|e| err(format!("SeriesInstanceUID: {e}")))?
        .trim_end_matches(['\0', ' '])
        .to_string();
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
    if let Some(f) = get(tags::NUMBER_OF_FRAMES, "NumberOfFrames")? {
        let n = f.to_int::<u32>().unwrap_or(0);
        if n != 1 {
            return Err(err(format!(
                "NumberOfFrames = {}: multi-frame files are not supported (one slice per file)",
                f.to_str().unwrap_or_default()
            )));
        }
    }
    let bits_allocated = uint(tags::BITS_ALLOCATED, "BitsAllocated")?;
    if bits_allocated != 8 && bits_allocated != 16 {
        return Err(err(format!(
            "BitsAllocated = {bits_allocated}: precast reads 8- and 16-bit pixels"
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
    let ps = floats(tags::PIXEL_SPACING, "PixelSpacing", 2)?;
    if ps.iter().any(|&s| s <= 0.0) {
        return Err(err(format!("PixelSpacing {ps:?} must be > 0")));
    }
    let iop = floats(
        tags::IMAGE_ORIENTATION_PATIENT,
        "ImageOrientationPatient",
        6,
    )?;
    let (r, c) = (
        DVec3::new(iop[0], iop[1], iop[2]),
        DVec3::new(iop[3], iop[4], iop[5]),
    );
    if (r.length() - 1.0).abs() > 1e-3 || (c.length() - 1.0).abs() > 1e-3 || r.dot(c).abs() > 1e-3 {
        return Err(err(format!(
            "ImageOrientationPatient {iop:?} is not two orthogonal unit vectors"
        )));
    }
    let ipp = floats(tags::IMAGE_POSITION_PATIENT, "ImagePositionPatient", 3)?;
    let slope = opt_float(tags::RESCALE_SLOPE, "RescaleSlope")?.unwrap_or(1.0);
    let intercept = opt_float(tags::RESCALE_INTERCEPT, "RescaleIntercept")?.unwrap_or(0.0);
    if slope == 0.0 {
        return Err(err("RescaleSlope is 0".to_string()));
    }
    let thickness = opt_float(tags::SLICE_THICKNESS, "SliceThickness")?.filter(|&t| t > 0.0);

    // The decoders allocate Rows x Columns samples (and precast 8 bytes per
    // sample) from the header's word alone: check that the pixel data can
    // hold that many before decoding, so a small file claiming a huge image
    // fails fast (a fuzz finding: inputs of a few KB cost up to 1.3 GB).
    let pixel = need(tags::PIXEL_DATA, "PixelData")?;
    let want = u64::from(rows) * u64::from(cols) * u64::from(bits_allocated / 8);
    match pixel.value() {
        dicom_core::value::Value::PixelSequence(seq) => {
            // Encapsulated: a PackBits (RLE) run of 2 bytes decodes to at
            // most 128, so an RLE frame holds at most 64x its compressed
            // size; JPEG and JPEG 2000 reach further (a flat 8x8 block in a
            // few bits), so they get 4096x: still a bound on what a small
            // file can make the decoders allocate.
            let have: u64 = seq.fragments().iter().map(|f| f.len() as u64).sum();
            let rle = obj.meta().transfer_syntax().trim_end_matches('\0') == "1.2.840.10008.1.2.5";
            let ratio = if rle { 64 } else { 4096 };
            if want > ratio * have + 64 {
                return Err(err(format!(
                    "PixelData is {have} compressed bytes, too few for {cols}x{rows} \
                     {bits_allocated}-bit pixels ({want} bytes)"
                )));
            }
        }
        _ => {
            let have = pixel.header().length().get().map(u64::from);
            // Odd lengths are padded to even (PS3.5 7.1.1).
            if have != Some(want) && have != Some(want + 1) {
                return Err(err(format!(
                    "PixelData holds {} bytes, Rows x Columns = {cols}x{rows} \
                     {bits_allocated}-bit pixels need {want}",
                    have.map_or("an undefined number of".to_string(), |h| h.to_string())
                )));
            }
        }
    }
    let decoded = obj
        .decode_pixel_data()
        .map_err(|e| err(format!("cannot decode PixelData: {e}")))?;
    let options = ConvertOptions::new().with_modality_lut(ModalityLutOption::None);
    let mut values: Vec<f64> = decoded
        .to_vec_with_options(&options)
        .map_err(|e| err(format!("cannot convert PixelData: {e}")))?;
    if bits_allocated == 8 && signed {
        // dicom-pixeldata 0.10 yields signed 8-bit samples as their unsigned
        // bytes (0..=255); reinterpret them as two's complement.
        for v in &mut values {
            if *v > 127.0 {
                *v -= 256.0;
            }
        }
    }
    let expected = u64::from(rows) * u64::from(cols);
    if values.len() as u64 != expected {
        return Err(err(format!(
            "PixelData holds {} pixels, Rows x Columns = {cols}x{rows} need {expected}",
            values.len()
        )));
    }
    Ok(Slice {
        path: path.to_path_buf(),
        series,
        rows,
        cols,
        pixel_spacing: [ps[0], ps[1]],
        orientation: [iop[0], iop[1], iop[2], iop[3], iop[4], iop[5]],
        position: DVec3::new(ipp[0], ipp[1], ipp[2]),
        bits_allocated: bits_allocated as u16,
        signed,
        rescale: (slope, intercept),
        thickness,
        values,
    })
}
