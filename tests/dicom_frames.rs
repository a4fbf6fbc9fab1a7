//! DICOM beyond one slice per file: an enhanced multi-frame object (its
//! frames placed by the Per-frame Functional Groups, stored out of order),
//! an RT Dose (frames at Grid Frame Offset Vector, 32-bit values scaled by
//! Dose Grid Scaling), and a single file given as the path. Each reads back
//! the volume it was built from, voxel for voxel and place for place; a
//! multi-frame file that does not say where its frames lie is refused.

mod common;

use std::path::{Path, PathBuf};

use common::files::{assert_format, temp_dir};
use dicom_core::value::{DataSetSequence, PrimitiveValue};
use dicom_core::{DataElement, Length, VR};
use dicom_dictionary_std::{tags, uids};
use dicom_object::{FileMetaTableBuilder, InMemDicomObject};
use glam::DVec3;
use precast::formats::{load_path, Samples};

const COLS: u16 = 4;
const ROWS: u16 = 3;

fn ds(v: f64) -> String {
    format!("{v}")
}

fn strs(v: &[f64]) -> PrimitiveValue {
    PrimitiveValue::Strs(v.iter().map(|&x| ds(x)).collect())
}

fn item(elements: Vec<DataElement<InMemDicomObject>>) -> InMemDicomObject {
    InMemDicomObject::from_element_iter(elements)
}

fn sequence(tag: dicom_core::Tag, items: Vec<InMemDicomObject>) -> DataElement<InMemDicomObject> {
    DataElement::new(tag, VR::SQ, DataSetSequence::new(items, Length::UNDEFINED))
}

/// The elements every test file shares: grayscale, `frames` frames of
/// COLS x ROWS pixels of `bits` bits, unsigned.
fn image(frames: u32, bits: u16, pixel: Vec<u8>) -> Vec<DataElement<InMemDicomObject>> {
    vec![
        DataElement::new(tags::SOP_CLASS_UID, VR::UI, uids::ENHANCED_CT_IMAGE_STORAGE),
        DataElement::new(tags::SOP_INSTANCE_UID, VR::UI, "2.25.7"),
        DataElement::new(tags::SERIES_INSTANCE_UID, VR::UI, "2.25.8"),
        DataElement::new(tags::SAMPLES_PER_PIXEL, VR::US, PrimitiveValue::from(1u16)),
        DataElement::new(tags::PHOTOMETRIC_INTERPRETATION, VR::CS, "MONOCHROME2"),
        DataElement::new(
            tags::NUMBER_OF_FRAMES,
            VR::IS,
            PrimitiveValue::from(frames.to_string()),
        ),
        DataElement::new(tags::ROWS, VR::US, PrimitiveValue::from(ROWS)),
        DataElement::new(tags::COLUMNS, VR::US, PrimitiveValue::from(COLS)),
        DataElement::new(tags::BITS_ALLOCATED, VR::US, PrimitiveValue::from(bits)),
        DataElement::new(tags::BITS_STORED, VR::US, PrimitiveValue::from(bits)),
        DataElement::new(tags::HIGH_BIT, VR::US, PrimitiveValue::from(bits - 1)),
        DataElement::new(
            tags::PIXEL_REPRESENTATION,
            VR::US,
            PrimitiveValue::from(0u16),
        ),
        DataElement::new(tags::PIXEL_DATA, VR::OW, PrimitiveValue::from(pixel)),
    ]
}

fn write(path: &Path, elements: Vec<DataElement<InMemDicomObject>>) -> PathBuf {
    let obj = InMemDicomObject::from_element_iter(elements)
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(uids::EXPLICIT_VR_LITTLE_ENDIAN))
        .unwrap();
    obj.write_to_file(path).unwrap();
    path.to_path_buf()
}

/// Frame `f`'s pixel `p` value: distinct everywhere.
fn value(f: usize, p: usize) -> u16 {
    (100 * f + p) as u16 + 7
}

/// The column and row directions (LPS) of the test files: oblique, so that
/// a reader that ignored them would place the frames elsewhere.
const IOP: [f64; 6] = [0.8, 0.6, 0.0, 0.0, 0.0, -1.0];

/// Three frames stored in the order of positions 2, 0, 1 along the normal:
/// the reader sorts them, so voxel slice k is stored frame `ORDER[k]`.
#[test]
fn an_enhanced_multi_frame_file_reads_as_its_frames() {
    let dir = temp_dir("enhanced");
    let spacing_z = 2.5;
    let normal = DVec3::new(IOP[0], IOP[1], IOP[2]).cross(DVec3::new(IOP[3], IOP[4], IOP[5]));
    let origin = DVec3::new(-10.0, 20.0, 30.0);
    let depth = [2.0, 0.0, 1.0]; // stored frame f lies at depth[f] gaps
    let mut pixel = Vec::new();
    for f in 0..3 {
        for p in 0..(COLS * ROWS) as usize {
            pixel.extend(value(f, p).to_le_bytes());
        }
    }
    let per_frame = (0..3)
        .map(|f| {
            let at = origin + normal * (depth[f] * spacing_z);
            item(vec![sequence(
                tags::PLANE_POSITION_SEQUENCE,
                vec![item(vec![DataElement::new(
                    tags::IMAGE_POSITION_PATIENT,
                    VR::DS,
                    strs(&at.to_array()),
                )])],
            )])
        })
        .collect();
    let shared = item(vec![
        sequence(
            tags::PIXEL_MEASURES_SEQUENCE,
            vec![item(vec![
                DataElement::new(tags::PIXEL_SPACING, VR::DS, strs(&[0.75, 0.5])),
                DataElement::new(tags::SLICE_THICKNESS, VR::DS, strs(&[spacing_z])),
            ])],
        ),
        sequence(
            tags::PLANE_ORIENTATION_SEQUENCE,
            vec![item(vec![DataElement::new(
                tags::IMAGE_ORIENTATION_PATIENT,
                VR::DS,
                strs(&IOP),
            )])],
        ),
        sequence(
            tags::PIXEL_VALUE_TRANSFORMATION_SEQUENCE,
            vec![item(vec![
                DataElement::new(tags::RESCALE_INTERCEPT, VR::DS, strs(&[-1024.0])),
                DataElement::new(tags::RESCALE_SLOPE, VR::DS, strs(&[1.0])),
            ])],
        ),
    ]);
    let mut elements = image(3, 16, pixel);
    elements.push(sequence(
        tags::SHARED_FUNCTIONAL_GROUPS_SEQUENCE,
        vec![shared],
    ));
    elements.push(sequence(
        tags::PER_FRAME_FUNCTIONAL_GROUPS_SEQUENCE,
        per_frame,
    ));
    let path = write(&dir.join("enhanced.dcm"), elements);
    let v = load_path(&path).unwrap();
    assert_eq!(v.dims, [u32::from(COLS), u32::from(ROWS), 3]);
    // The slice gap is measured from the positions' text (1e-15 off).
    assert_eq!(v.spacing[..2], [0.5, 0.75]);
    assert!((v.spacing[2] - spacing_z).abs() < 1e-9, "{:?}", v.spacing);
    assert_eq!(v.rescale, (1.0, -1024.0));
    let order = [1, 2, 0]; // slice k is the frame at depth k
    let Samples::U16(got) = &v.samples else {
        panic!("{:?}", v.samples.scalar())
    };
    for (k, &f) in order.iter().enumerate() {
        for p in 0..(COLS * ROWS) as usize {
            assert_eq!(
                got[k * (COLS * ROWS) as usize + p],
                value(f, p),
                "slice {k} pixel {p}"
            );
        }
    }
    // Voxel 0 at the shallowest frame's position (RAS = LPS with x, y negated).
    let want = origin;
    let o = v.orientation.origin;
    assert!(
        (o - DVec3::new(-want.x, -want.y, want.z)).length() < 1e-9,
        "{o}"
    );
    // The same frames without their positions cannot be placed.
    let mut bare = image(3, 16, vec![0; 3 * 2 * (COLS * ROWS) as usize]);
    bare.push(DataElement::new(
        tags::PIXEL_SPACING,
        VR::DS,
        strs(&[1.0, 1.0]),
    ));
    bare.push(DataElement::new(
        tags::IMAGE_ORIENTATION_PATIENT,
        VR::DS,
        strs(&IOP),
    ));
    let path = write(&dir.join("bare.dcm"), bare);
    assert_format(
        load_path(&path).unwrap_err(),
        "bare.dcm",
        &["NumberOfFrames = 3", "position"],
    );
}

/// An RT Dose: 32-bit frames along Grid Frame Offset Vector from the Image
/// Position, Dose Grid Scaling as the rescale slope.
#[test]
fn an_rt_dose_reads_its_grid_and_scaling() {
    let dir = temp_dir("rtdose");
    let mut pixel = Vec::new();
    let big = |f: usize, p: usize| 3_000_000_000u32 + (1000 * f + p) as u32;
    for f in 0..4 {
        for p in 0..(COLS * ROWS) as usize {
            pixel.extend(big(f, p).to_le_bytes());
        }
    }
    let mut elements = image(4, 32, pixel);
    elements.extend([
        DataElement::new(tags::PIXEL_SPACING, VR::DS, strs(&[2.0, 2.0])),
        DataElement::new(
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            strs(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        ),
        DataElement::new(
            tags::IMAGE_POSITION_PATIENT,
            VR::DS,
            strs(&[-5.0, -6.0, 40.0]),
        ),
        DataElement::new(
            tags::GRID_FRAME_OFFSET_VECTOR,
            VR::DS,
            strs(&[0.0, 3.0, 6.0, 9.0]),
        ),
        DataElement::new(tags::DOSE_GRID_SCALING, VR::DS, strs(&[2.5e-5])),
        DataElement::new(tags::SLICE_THICKNESS, VR::DS, PrimitiveValue::Empty),
    ]);
    let path = write(&dir.join("dose.dcm"), elements);
    let v = load_path(&path).unwrap();
    assert_eq!(v.dims, [u32::from(COLS), u32::from(ROWS), 4]);
    assert_eq!(v.spacing, [2.0, 2.0, 3.0]);
    assert_eq!(v.rescale, (2.5e-5, 0.0));
    let Samples::U32(got) = &v.samples else {
        panic!("{:?}", v.samples.scalar())
    };
    assert_eq!(got[0], big(0, 0));
    assert_eq!(got[(COLS * ROWS) as usize * 3 + 5], big(3, 5));
    let o = v.orientation.origin;
    assert!((o - DVec3::new(5.0, 6.0, 40.0)).length() < 1e-9, "{o}");
}

/// A folder holding two series: read without a choice it is refused with
/// both listed; `series = N` (the listing's order) and `series = "UID"`
/// pick one, in the scene as on the command line, and `inspect` lists
/// them.
#[test]
fn a_folder_of_two_series_is_read_by_choice() {
    use precast::formats::dicom::{self, SeriesChoice};
    use precast::formats::{FileVolume, Pick};
    let dir = temp_dir("two-series");
    let make = |value: u16| {
        FileVolume::new(
            Path::new("x"),
            [4, 3, 2],
            [1.0, 1.0, 2.0],
            Samples::U16(vec![value; 24]),
            (1.0, 0.0),
        )
        .unwrap()
    };
    let (a, b) = (make(10), make(20));
    let both = dir.join("both");
    dicom::write_series(&dir.join("a"), &a).unwrap();
    dicom::write_series(&dir.join("b"), &b).unwrap();
    std::fs::create_dir_all(&both).unwrap();
    for (from, prefix) in [("a", "a"), ("b", "b")] {
        for f in std::fs::read_dir(dir.join(from)).unwrap() {
            let f = f.unwrap().path();
            let name = format!("{prefix}-{}", f.file_name().unwrap().to_str().unwrap());
            std::fs::copy(&f, both.join(name)).unwrap();
        }
    }
    let listed = dicom::list_series(&both).unwrap();
    assert_eq!(listed.len(), 2);
    assert_ne!(
        listed[0].uid, listed[1].uid,
        "each written volume is its own series"
    );
    let e = load_path(&both).unwrap_err().to_string();
    assert!(
        e.contains("2 series") && e.contains(&listed[0].uid) && e.contains(&listed[1].uid),
        "{e}"
    );
    assert!(e.contains("series = N"), "{e}");
    let value_of = |pick: Pick| match precast::formats::load_path_picked(&both, &pick)
        .unwrap()
        .samples
    {
        Samples::U16(v) => v[0],
        other => panic!("{:?}", other.scalar()),
    };
    let first = value_of(Pick {
        frame: None,
        series: Some(SeriesChoice::Index(0)),
    });
    let second = value_of(Pick {
        frame: None,
        series: Some(SeriesChoice::Index(1)),
    });
    assert_eq!([first.min(second), first.max(second)], [10, 20]);
    let by_uid = value_of(Pick {
        frame: None,
        series: Some(SeriesChoice::Uid(listed[1].uid.clone())),
    });
    assert_eq!(by_uid, second);
    let e = precast::formats::load_path_picked(
        &both,
        &Pick {
            frame: None,
            series: Some(SeriesChoice::Index(2)),
        },
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("series = 2") && e.contains("holds 2"), "{e}");
    // The scene's key, as an index and as a UID.
    for choice in ["1".to_string(), format!("\"{}\"", listed[1].uid)] {
        let text = format!(
            "[volume]\nkind = \"file\"\npath = \"{}\"\nseries = {choice}\n\n[camera]\neye = [0.0, 0.0, 50.0]\n\
             up = [0.0, 1.0, 0.0]\nheight = 10.0\n\n[[iso]]\nvalue = 15.5\nopacity = 1.0\nthickness = 1.0\n",
            both.display()
        );
        let s = precast::scene::Scene::parse(&text, Path::new("s.toml"), Path::new(".")).unwrap();
        assert_eq!(s.volume.dims(), [4, 3, 2]);
    }
    // inspect lists both.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_precast"))
        .arg("inspect")
        .arg(&both)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("2 series") && text.contains("[1]"),
        "{text}"
    );
}

/// PackBits as PS3.5 G.3.1 (and Apple's TN1023) define it: a run
/// `1 - n` long for `n < 0`, `n + 1` literals for `n >= 0`, -128 a no-op.
fn packbits(bytes: &[u8]) -> Vec<u8> {
    // One literal run of at most 128 bytes at a time: the simplest valid
    // encoding, and the decoder's literal path.
    let mut out = Vec::new();
    for chunk in bytes.chunks(128) {
        out.push((chunk.len() - 1) as u8);
        out.extend_from_slice(chunk);
    }
    out
}

/// A 32-bit RLE Lossless RT Dose (dicom-rs decodes RLE to 16 bits; precast
/// decodes the four byte planes itself), two frames, each a fragment with
/// its 64-byte segment header; one plane uses replicate runs and a -128
/// no-op, so both PackBits paths are exercised.
#[test]
fn a_32_bit_rle_file_reads_its_frames() {
    use dicom_core::value::PixelFragmentSequence;
    let dir = temp_dir("rle32");
    let n = (COLS * ROWS) as usize;
    // The first 4 pixels share their top byte, for a replicate run.
    let value = |f: usize, p: usize| match p {
        0..4 => 0x7f00_0000 + (16 * f + p) as u32,
        _ => 0x0102_0304u32.wrapping_mul((f * n + p + 1) as u32),
    };
    let mut fragments = Vec::new();
    for f in 0..2 {
        let planes: Vec<Vec<u8>> = (0..4)
            .map(|b| (0..n).map(|p| value(f, p).to_be_bytes()[b]).collect())
            .collect();
        let mut segments: Vec<Vec<u8>> = planes.iter().map(|p| packbits(p)).collect();
        // The top plane of frame 1 as a -128 no-op, a replicate run of the
        // first byte (when the plane starts with a repeat) and literals.
        if f == 1 {
            let p = &planes[0];
            let mut s = vec![0x80];
            let same = p.iter().take_while(|&&b| b == p[0]).count().min(128);
            assert_eq!(same, 4, "the replicate run the test means to write");
            if same >= 2 {
                s.push((1i8 - same as i8) as u8);
                s.push(p[0]);
                s.extend(packbits(&p[same..]));
            } else {
                s.extend(packbits(p));
            }
            segments[0] = s;
        }
        let mut frag = vec![0u8; 64];
        frag[..4].copy_from_slice(&4u32.to_le_bytes());
        let mut at = 64u32;
        for (k, seg) in segments.iter().enumerate() {
            frag[4 + 4 * k..8 + 4 * k].copy_from_slice(&at.to_le_bytes());
            at += seg.len() as u32;
        }
        for seg in &segments {
            frag.extend_from_slice(seg);
        }
        if frag.len() % 2 == 1 {
            frag.push(0);
        }
        fragments.push(frag);
    }
    let mut elements = image(2, 32, Vec::new());
    elements.retain(|e| e.header().tag != tags::PIXEL_DATA);
    elements.push(DataElement::new(
        tags::PIXEL_DATA,
        VR::OB,
        PixelFragmentSequence::new(Vec::<u32>::new(), fragments),
    ));
    elements.extend([
        DataElement::new(tags::PIXEL_SPACING, VR::DS, strs(&[2.0, 2.0])),
        DataElement::new(
            tags::IMAGE_ORIENTATION_PATIENT,
            VR::DS,
            strs(&[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]),
        ),
        DataElement::new(tags::IMAGE_POSITION_PATIENT, VR::DS, strs(&[0.0, 0.0, 0.0])),
        DataElement::new(tags::GRID_FRAME_OFFSET_VECTOR, VR::DS, strs(&[0.0, 4.0])),
    ]);
    let path = dir.join("rle.dcm");
    InMemDicomObject::from_element_iter(elements)
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(uids::RLE_LOSSLESS))
        .unwrap()
        .write_to_file(&path)
        .unwrap();
    let v = load_path(&path).unwrap();
    let Samples::U32(got) = &v.samples else {
        panic!("{:?}", v.samples.scalar())
    };
    let want: Vec<u32> = (0..2)
        .flat_map(|f| (0..n).map(move |p| value(f, p)))
        .collect();
    assert_eq!(got, &want);
    assert_eq!(v.spacing, [2.0, 2.0, 4.0]);
}

/// A 1-bit image (a segmentation's bitmap), packed 8 pixels to a byte,
/// the first in the lowest bit.
#[test]
fn a_1_bit_image_reads_as_zeros_and_ones() {
    let dir = temp_dir("onebit");
    let n = (COLS * ROWS) as usize; // 12 pixels: 2 bytes
    let bits: Vec<u8> = (0..n).map(|p| u8::from(p % 3 == 0 || p == 7)).collect();
    let mut packed = vec![0u8; n.div_ceil(8)];
    for (p, &b) in bits.iter().enumerate() {
        packed[p / 8] |= b << (p % 8);
    }
    let mut elements = image(1, 1, Vec::new());
    elements.retain(|e| e.header().tag != tags::PIXEL_DATA);
    elements.push(DataElement::new(
        tags::PIXEL_DATA,
        VR::OB,
        PrimitiveValue::from(packed),
    ));
    let path = write(&dir.join("bits.dcm"), elements);
    let v = load_path(&path).unwrap();
    assert_eq!(v.samples, Samples::U8(bits));
}

/// `elements` written to `path` in transfer syntax `uid`, transcoded from
/// native data by dicom-rs's encoders (checked to have happened).
fn transcoded(elements: Vec<DataElement<InMemDicomObject>>, uid: &str, path: &Path) -> PathBuf {
    use dicom_encoding::TransferSyntaxIndex;
    use dicom_pixeldata::Transcode;
    use dicom_transfer_syntax_registry::TransferSyntaxRegistry;
    let mut obj = InMemDicomObject::from_element_iter(elements)
        .with_meta(FileMetaTableBuilder::new().transfer_syntax(uids::EXPLICIT_VR_LITTLE_ENDIAN))
        .unwrap();
    obj.transcode(TransferSyntaxRegistry.get(uid).unwrap())
        .unwrap();
    assert_eq!(obj.meta().transfer_syntax().trim_end_matches('\0'), uid);
    obj.write_to_file(path).unwrap();
    path.to_path_buf()
}

/// A JPEG-LS lossless file (transcoded by dicom-rs through CharLS) reads
/// back the values it was made from, exactly.
#[test]
fn a_jpeg_ls_file_reads_its_values() {
    let dir = temp_dir("jpegls");
    let n = (COLS * ROWS) as usize;
    let values: Vec<u16> = (0..n).map(|p| (p * 997 % 4096) as u16).collect();
    let mut elements = image(1, 16, values.iter().flat_map(|v| v.to_le_bytes()).collect());
    elements.retain(|e| e.header().tag != tags::BITS_STORED && e.header().tag != tags::HIGH_BIT);
    elements.push(DataElement::new(
        tags::BITS_STORED,
        VR::US,
        PrimitiveValue::from(12u16),
    ));
    elements.push(DataElement::new(
        tags::HIGH_BIT,
        VR::US,
        PrimitiveValue::from(11u16),
    ));
    let path = transcoded(elements, uids::JPEGLS_LOSSLESS, &dir.join("jpegls.dcm"));
    let v = load_path(&path).unwrap();
    assert_eq!(v.samples, Samples::U16(values));
}

/// A JPEG baseline file (8-bit, transcoded by dicom-rs's pure-Rust
/// encoder) reads within JPEG's loss of its source: a smooth 16 x 16 ramp,
/// whose DCT blocks lose little to quantisation, within 10 levels at every
/// pixel; a decoder reading the wrong component, bit depth or block order
/// misses by far more (the ramp spans 0..240).
#[test]
fn a_jpeg_baseline_file_reads_within_its_loss() {
    let dir = temp_dir("jpeg");
    let side = 16u16;
    let values: Vec<u8> = (0..side * side)
        .map(|p| ((p % side) * 8 + (p / side) * 7) as u8)
        .collect();
    let mut elements = image(1, 8, values.clone());
    elements.retain(|e| ![tags::ROWS, tags::COLUMNS].contains(&e.header().tag));
    elements.push(DataElement::new(
        tags::ROWS,
        VR::US,
        PrimitiveValue::from(side),
    ));
    elements.push(DataElement::new(
        tags::COLUMNS,
        VR::US,
        PrimitiveValue::from(side),
    ));
    let path = transcoded(elements, uids::JPEG_BASELINE8_BIT, &dir.join("jpeg.dcm"));
    let v = load_path(&path).unwrap();
    let Samples::U8(got) = &v.samples else {
        panic!("{:?}", v.samples.scalar())
    };
    let worst = got
        .iter()
        .zip(&values)
        .map(|(&a, &b)| a.abs_diff(b))
        .max()
        .unwrap();
    assert!(worst <= 10, "JPEG decoded {worst} levels off the source");
}
