//! Writing a volume as a DICOM CT series.

use super::*;

/// Writes `vol` as a DICOM CT series into folder `dir` (created if
/// missing): files `slice0000.dcm`, ... in Explicit VR Little Endian, the
/// orientation as Image Orientation (Patient) from the i and j axes and
/// each slice's Image Position (Patient) `origin + k * spacing[2] * k_axis`
/// (LPS), the rescale as Rescale Slope / Intercept. `f32` samples are
/// refused (DICOM CT pixels are integers). DICOM's slices run along the
/// normal `i x j`: where the k axis runs against it, the reader gets the
/// slices back in the other order (the same voxels at the same places).
pub fn write_series(dir: &Path, vol: &FileVolume) -> Result<(), VolumeError> {
    let err = |msg: String| format_err(dir, msg);
    let (bits, signed) = match vol.samples.scalar() {
        ScalarType::U8 => (8u16, 0u16),
        ScalarType::I8 => (8, 1),
        ScalarType::U16 => (16, 0),
        ScalarType::I16 => (16, 1),
        ScalarType::F32 | ScalarType::F64 => {
            return Err(err(format!(
                "DICOM pixel data is integer: {} samples cannot be written (convert with \
                 --window to 8 or 16 bits)",
                vol.samples.scalar().name()
            )))
        }
        ScalarType::I32 | ScalarType::U32 => {
            return Err(err(format!(
                "{} samples cannot be written as DICOM: precast writes 8- and 16-bit pixels \
                 (convert with --window to 8 or 16 bits)",
                vol.samples.scalar().name()
            )))
        }
    };
    std::fs::create_dir_all(dir).map_err(crate::formats::io_err(dir))?;
    let [nx, ny, nz] = vol.dims;
    let (rows, cols) = (
        u16::try_from(ny).map_err(|_| err(format!("{ny} rows do not fit DICOM")))?,
        u16::try_from(nx).map_err(|_| err(format!("{nx} columns do not fit DICOM")))?,
    );
    let per = nx as usize * ny as usize;
    let ds = decimal_string;
    let (axes, origin) = vol.orientation.to_lps();
    let iop: Vec<String> = [axes.x_axis, axes.y_axis]
        .iter()
        .flat_map(|v| v.to_array())
        .map(ds)
        .collect();
    let series = series_uid(vol);
    let series = series.as_str();
    for k in 0..nz as usize {
        let range = k * per..(k + 1) * per;
        let pixel = match &vol.samples {
            Samples::U8(v) => {
                let mut b = v[range].to_vec();
                if b.len() % 2 == 1 {
                    b.push(0); // DICOM values have even length
                }
                DataElement::new(tags::PIXEL_DATA, VR::OB, PrimitiveValue::from(b))
            }
            Samples::I8(v) => {
                let mut b: Vec<u8> = v[range].iter().map(|&x| x as u8).collect();
                if b.len() % 2 == 1 {
                    b.push(0);
                }
                DataElement::new(tags::PIXEL_DATA, VR::OB, PrimitiveValue::from(b))
            }
            Samples::U16(v) => DataElement::new(
                tags::PIXEL_DATA,
                VR::OW,
                PrimitiveValue::U16(v[range].iter().copied().collect()),
            ),
            Samples::I16(v) => DataElement::new(
                tags::PIXEL_DATA,
                VR::OW,
                PrimitiveValue::U16(v[range].iter().map(|&x| x as u16).collect()),
            ),
            Samples::F32(_) | Samples::F64(_) | Samples::I32(_) | Samples::U32(_) => {
                unwritable(dir, vol.samples.scalar())?
            }
        };
        let instance = format!("{series}.{}", k + 1);
        let at = origin + axes.z_axis * (k as f64 * vol.spacing[2]);
        let obj = InMemDicomObject::from_element_iter([
            DataElement::new(tags::SOP_CLASS_UID, VR::UI, uids::CT_IMAGE_STORAGE),
            DataElement::new(tags::SOP_INSTANCE_UID, VR::UI, instance.as_str()),
            DataElement::new(tags::MODALITY, VR::CS, "CT"),
            DataElement::new(tags::STUDY_INSTANCE_UID, VR::UI, "2.25.1"),
            DataElement::new(tags::SERIES_INSTANCE_UID, VR::UI, series),
            DataElement::new(
                tags::INSTANCE_NUMBER,
                VR::IS,
                PrimitiveValue::from((k + 1).to_string()),
            ),
            DataElement::new(
                tags::SLICE_THICKNESS,
                VR::DS,
                PrimitiveValue::from(ds(vol.spacing[2])),
            ),
            DataElement::new(
                tags::IMAGE_POSITION_PATIENT,
                VR::DS,
                PrimitiveValue::Strs(at.to_array().into_iter().map(ds).collect()),
            ),
            DataElement::new(
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                PrimitiveValue::Strs(iop.iter().cloned().collect()),
            ),
            DataElement::new(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16)),
            DataElement::new(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2"),
            DataElement::new(tags::ROWS, VR::US, PrimitiveValue::from(rows)),
            DataElement::new(tags::COLUMNS, VR::US, PrimitiveValue::from(cols)),
            DataElement::new(
                tags::PIXEL_SPACING,
                VR::DS,
                PrimitiveValue::Strs(
                    [ds(vol.spacing[1]), ds(vol.spacing[0])]
                        .into_iter()
                        .collect(),
                ),
            ),
            DataElement::new(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(bits)),
            DataElement::new(tags::BITS_STORED, VR::US, PrimitiveValue::from(bits)),
            DataElement::new(tags::HIGH_BIT, VR::US, PrimitiveValue::from(bits - 1)),
            DataElement::new(
                tags::PIXEL_REPRESENTATION,
                VR::US,
                PrimitiveValue::from(signed),
            ),
            DataElement::new(
                tags::RESCALE_INTERCEPT,
                VR::DS,
                PrimitiveValue::from(ds(vol.rescale.1)),
            ),
            DataElement::new(
                tags::RESCALE_SLOPE,
                VR::DS,
                PrimitiveValue::from(ds(vol.rescale.0)),
            ),
            pixel,
        ]);
        let file = obj
            .with_meta(FileMetaTableBuilder::new().transfer_syntax(uids::EXPLICIT_VR_LITTLE_ENDIAN))
            .map_err(|e| err(format!("cannot build the file meta group: {e}")))?;
        let path = dir.join(format!("slice{k:04}.dcm"));
        file.write_to_file(&path)
            .map_err(|e| format_err(&path, format!("cannot write DICOM: {e}")))?;
    }
    Ok(())
}

/// The f32 case is refused before the loop; this keeps the match total
/// without a panic.
pub(super) fn unwritable<T>(dir: &Path, scalar: ScalarType) -> Result<T, VolumeError> {
    Err(format_err(
        dir,
        format!("{} samples cannot be written as DICOM", scalar.name()),
    ))
}

/// A Series Instance UID for `vol`: `2.25.` and a 128-bit FNV-1a hash of
/// its grid, placement and values as a decimal (PS3.5 B.2: a UUID-style
/// UID), so that different volumes written into one folder are different
/// series while writing the same volume twice gives the same files.
fn series_uid(vol: &FileVolume) -> String {
    let mut h: u128 = 0x6c62272e07bb014262b821756295c58d;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u128::from(b);
            h = h.wrapping_mul(0x0000000001000000000000000000013b);
        }
    };
    for d in vol.dims {
        eat(&d.to_le_bytes());
    }
    for v in vol
        .spacing
        .iter()
        .chain(&vol.orientation.axes.to_cols_array())
    {
        eat(&v.to_le_bytes());
    }
    eat(&vol.orientation.origin.x.to_le_bytes());
    eat(&vol.orientation.origin.y.to_le_bytes());
    eat(&vol.orientation.origin.z.to_le_bytes());
    eat(&crate::formats::encode(
        &vol.samples,
        crate::formats::Endian::Little,
    ));
    format!("2.25.{h}")
}

/// `v` as a DICOM Decimal String: at most 16 characters (PS3.5 6.2), the
/// shortest text that reads back exactly where it fits, else the most
/// significant digits that fit; -0 as 0.
pub(super) fn decimal_string(v: f64) -> String {
    let v = v + 0.0;
    let exact = format!("{v}");
    if exact.len() <= 16 {
        return exact;
    }
    for digits in (1..=16).rev() {
        let t = format!("{:.*e}", digits - 1, v);
        let fixed = format!("{}", t.parse::<f64>().unwrap_or(v));
        if fixed.len() <= 16 {
            return fixed;
        }
        if t.len() <= 16 {
            return t;
        }
    }
    format!("{v:e}")
}
