//! One DICOM file as slices: its header's geometry (the Image Plane
//! Module, or an enhanced object's functional groups, or an RT Dose's grid
//! offsets), rescale and pixel values (`pixels`), one slice per frame.

use super::*;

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
pub(super) fn read_slices(path: &Path, lone: bool) -> Result<Vec<Slice>, VolumeError> {
    let err = |msg: String| format_err(path, msg);
    let bytes = std::fs::read(path).map_err(crate::formats::io_err(path))?;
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
    let shape = pixels::Shape {
        rows,
        cols,
        frames,
        bits_allocated,
        stored,
        signed,
    };
    let values = pixels::values(&obj, pixel, &shape, &err)?;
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
