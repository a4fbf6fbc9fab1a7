//! Integration tests for the raw and MetaImage readers and writers.
//!
//! Bad inputs are written to a fresh folder under `std::env::temp_dir()`;
//! every error test checks both the variant and that the message names the
//! file and the problem.

mod common;
use common::files::{assert_format, assert_io, pattern, temp_dir};

use std::path::{Path, PathBuf};

use precast::formats::mhd;
use precast::formats::raw::{self, RawSpec};
use precast::formats::{read_path, Endian, ScalarType};
use precast::volume::constant;

fn write_header(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A valid 4x3x2 MET_UCHAR header with `extra` lines spliced in before
/// `ElementDataFile`, and its 24-byte data file.
fn header_with(dir: &Path, name: &str, lines: &[&str]) -> PathBuf {
    std::fs::write(dir.join("d.raw"), [7u8; 24]).unwrap();
    let mut text = String::new();
    for l in lines {
        text.push_str(l);
        text.push('\n');
    }
    write_header(dir, name, &text)
}

const GOOD: [&str; 5] = [
    "NDims = 3",
    "DimSize = 4 3 2",
    "ElementSpacing = 1 1 1",
    "ElementType = MET_UCHAR",
    "ElementDataFile = d.raw",
];

/// `GOOD` with the line starting with `key` replaced by `line` (or removed
/// when `line` is empty).
fn good_with(key: &str, line: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for l in GOOD {
        if l.starts_with(key) {
            if !line.is_empty() {
                out.push(line.to_string());
            }
        } else {
            out.push(l.to_string());
        }
    }
    out
}

fn header_lines(dir: &Path, name: &str, lines: &[String]) -> PathBuf {
    let refs: Vec<&str> = lines.iter().map(String::as_str).collect();
    header_with(dir, name, &refs)
}

// ---------------------------------------------------------------- raw I/O

#[test]
fn raw_round_trip_all_types_and_endians() {
    let dir = temp_dir("raw_round_trip");
    for (bits, scalar) in [(8, ScalarType::U8), (16, ScalarType::U16)] {
        for endian in [Endian::Little, Endian::Big] {
            let vol = pattern([7, 5, 3], bits, [0.1, 3.2, 1.5]);
            let path = dir.join(format!("v{bits}_{endian:?}.raw"));
            raw::write(&path, &vol, endian).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            assert_eq!(bytes.len() as u64, vol.voxel_count() * (bits as u64 / 8));
            if bits == 16 {
                let first = match endian {
                    Endian::Little => vol.data[1].to_le_bytes(),
                    Endian::Big => vol.data[1].to_be_bytes(),
                };
                assert_eq!(&bytes[2..4], &first[..]);
            }
            let spec = RawSpec {
                dims: vol.dims,
                scalar,
                endian,
                spacing: vol.spacing,
                header_bytes: 0,
            };
            let back = raw::read(&path, &spec).unwrap();
            assert_eq!(back, vol);

            // The same data behind a 13-byte header.
            let with_header = dir.join(format!("h{bits}_{endian:?}.raw"));
            let mut b = vec![0xEEu8; 13];
            b.extend_from_slice(&bytes);
            std::fs::write(&with_header, b).unwrap();
            let spec = RawSpec {
                header_bytes: 13,
                ..spec
            };
            assert_eq!(raw::read(&with_header, &spec).unwrap(), vol);
        }
    }
    // Big- and little-endian files of 16-bit data differ.
    assert_ne!(
        std::fs::read(dir.join("v16_Little.raw")).unwrap(),
        std::fs::read(dir.join("v16_Big.raw")).unwrap()
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn spec(dims: [u32; 3], scalar: ScalarType) -> RawSpec {
    RawSpec {
        dims,
        scalar,
        endian: Endian::Little,
        spacing: [1.0; 3],
        header_bytes: 0,
    }
}

#[test]
fn raw_bad_inputs() {
    let dir = temp_dir("raw_bad");
    let p = dir.join("short.raw");
    std::fs::write(&p, [0u8; 100]).unwrap();

    // Truncated: 5x5x5 u8 needs 125 bytes.
    let e = raw::read(&p, &spec([5, 5, 5], ScalarType::U8)).unwrap_err();
    assert_format(
        e,
        "short.raw",
        &["truncated", "expected 125 bytes", "has 100 bytes"],
    );
    // 16-bit doubles the need.
    let e = raw::read(&p, &spec([10, 6, 1], ScalarType::U16)).unwrap_err();
    assert_format(
        e,
        "short.raw",
        &["truncated", "expected 120 bytes", "of 2 bytes"],
    );
    // Too long: dims disagree with the file size the other way.
    let e = raw::read(&p, &spec([9, 11, 1], ScalarType::U8)).unwrap_err();
    assert_format(
        e,
        "short.raw",
        &["longer", "expected 99 bytes", "has 100 bytes"],
    );
    // Header bytes count towards the expected size.
    let s = RawSpec {
        header_bytes: 10,
        ..spec([10, 10, 1], ScalarType::U8)
    };
    let e = raw::read(&p, &s).unwrap_err();
    assert_format(e, "short.raw", &["expected 110 bytes", "10 header bytes"]);
    let s = RawSpec {
        header_bytes: u64::MAX,
        ..spec([10, 10, 1], ScalarType::U8)
    };
    assert_format(raw::read(&p, &s).unwrap_err(), "short.raw", &["overflow"]);

    // Enormous dims fail at once, before touching (or allocating for) the file.
    let t = std::time::Instant::now();
    for dims in [[100_000; 3], [u32::MAX; 3], [2048, 1024, 1025]] {
        let e = raw::read(&p, &spec(dims, ScalarType::U16)).unwrap_err();
        assert_format(e, "short.raw", &["exceed", "voxels"]);
    }
    // Exactly MAX_VOXELS is allowed, and then fails on the file length
    // without allocating 4 GiB.
    let e = raw::read(&p, &spec([2048, 1024, 1024], ScalarType::U16)).unwrap_err();
    assert_format(e, "short.raw", &["truncated", "expected 4294967296 bytes"]);
    assert!(
        t.elapsed().as_secs() < 2,
        "size checks must not read or allocate"
    );
    // Validation happens before the file is opened.
    let e = raw::read(&dir.join("nope.raw"), &spec([100_000; 3], ScalarType::U8)).unwrap_err();
    assert_format(e, "nope.raw", &["exceed"]);

    // Zero dim.
    let e = raw::read(&p, &spec([0, 10, 10], ScalarType::U8)).unwrap_err();
    assert_format(e, "short.raw", &["zero"]);
    // Bad spacing.
    for bad in [0.0, -2.0, f64::NAN, f64::NEG_INFINITY] {
        let s = RawSpec {
            spacing: [1.0, 1.0, bad],
            ..spec([10, 10, 1], ScalarType::U8)
        };
        assert_format(raw::read(&p, &s).unwrap_err(), "short.raw", &["spacing"]);
    }
    // Missing file.
    let e = raw::read(&dir.join("missing.raw"), &spec([1, 1, 1], ScalarType::U8)).unwrap_err();
    assert_io(e, "missing.raw", std::io::ErrorKind::NotFound);
    // read_path refuses raw files and says what to do instead.
    assert_format(read_path(&p).unwrap_err(), "short.raw", &["raw parameters"]);
    // A raw file has nowhere to keep a rescale: refused, not dropped.
    let v = constant([1, 1, 1], 8, 0).unwrap();
    let mut fv = precast::formats::FileVolume::from_volume(&dir.join("w.raw"), &v);
    fv.rescale = (2.0, 0.0);
    assert_format(
        raw::write_samples(&dir.join("w.raw"), &fv, Endian::Little).unwrap_err(),
        "w.raw",
        &["cannot record a value rescale"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

// ---------------------------------------------------------- MetaImage I/O

#[test]
fn mhd_round_trip() {
    let dir = temp_dir("mhd_round_trip");
    for bits in [8, 16] {
        let vol = pattern([9, 4, 6], bits, [0.1, 3.2, 1.0 / 3.0]);
        let path = dir.join(format!("vol{bits}.mhd"));
        mhd::write(&path, &vol).unwrap();
        assert!(dir.join(format!("vol{bits}.raw")).exists());
        assert_eq!(mhd::read(&path).unwrap(), vol);
        assert_eq!(read_path(&path).unwrap(), vol);
        // Single-file .mha with LOCAL data.
        let mha = dir.join(format!("vol{bits}.MHA"));
        mhd::write(&mha, &vol).unwrap();
        let text = std::fs::read(&mha).unwrap();
        assert!(text.windows(23).any(|w| w == b"ElementDataFile = LOCAL"));
        assert_eq!(read_path(&mha).unwrap(), vol);
    }
    assert_format(
        mhd::write(&dir.join("x.raw"), &constant([1, 1, 1], 8, 0).unwrap()).unwrap_err(),
        "x.raw",
        &[".raw"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mhd_header_variants() {
    let dir = temp_dir("mhd_variants");
    // Big endian 16-bit via BinaryDataByteOrderMSB, a 5-byte HeaderSize,
    // CRLF line endings, extra spaces, unknown keys and ElementSize fallback.
    let vals: Vec<u16> = (0..8).map(|i| 0x0102 * i + 3).collect();
    let mut bytes = vec![9u8; 5];
    for v in &vals {
        bytes.extend_from_slice(&v.to_be_bytes());
    }
    std::fs::write(dir.join("be.dat"), &bytes).unwrap();
    write_header(
        &dir,
        "be.mhd",
        "ObjectType = Image\r\nNDims=3\r\n  DimSize =  2 2   2 \r\nAnatomicalOrientation = RAI\r\n\
         ElementSize = 0.5 0.5 2\r\nElementType = MET_USHORT\r\nBinaryDataByteOrderMSB = True\r\n\
         BinaryData = True\r\nCompressedData = False\r\nHeaderSize = 5\r\nElementDataFile = be.dat\r\n",
    );
    let v = mhd::read(&dir.join("be.mhd")).unwrap();
    assert_eq!(v.dims, [2, 2, 2]);
    assert_eq!(v.spacing, [0.5, 0.5, 2.0]);
    assert_eq!(v.bits, 16);
    assert_eq!(v.data, vals);

    // HeaderSize = -1: the data is the last bytes; ElementSpacing wins over
    // ElementSize; no spacing at all means 1 1 1.
    write_header(
        &dir,
        "tail.mhd",
        "NDims = 3\nDimSize = 2 2 2\nElementSize = 9 9 9\nElementSpacing = 1 2 3\n\
         ElementType = MET_USHORT\nElementByteOrderMSB = True\nHeaderSize = -1\nElementDataFile = be.dat",
    );
    let t = mhd::read(&dir.join("tail.mhd")).unwrap();
    assert_eq!(t.spacing, [1.0, 2.0, 3.0]);
    assert_eq!(t.data, vals);
    std::fs::write(dir.join("d.raw"), [7u8; 24]).unwrap();
    let p = header_lines(&dir, "nospacing.mhd", &good_with("ElementSpacing", ""));
    assert_eq!(mhd::read(&p).unwrap().spacing, [1.0; 3]);

    // A hand-made .mha: data right after the header line.
    let mut mha =
        b"NDims = 3\nDimSize = 3 1 1\nElementType = MET_UCHAR\nElementDataFile = LOCAL\n".to_vec();
    mha.extend_from_slice(&[1, 2, 250]);
    std::fs::write(dir.join("local.mha"), &mha).unwrap();
    assert_eq!(
        mhd::read(&dir.join("local.mha")).unwrap().data,
        vec![1, 2, 250]
    );
    // ... with one byte missing.
    mha.pop();
    std::fs::write(dir.join("short.mha"), &mha).unwrap();
    assert_format(
        mhd::read(&dir.join("short.mha")).unwrap_err(),
        "short.mha",
        &["truncated", "expected 77 bytes", "has 76 bytes"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn mhd_bad_inputs() {
    let dir = temp_dir("mhd_bad");
    let read = |name: &str| mhd::read(&dir.join(name)).unwrap_err();

    // Baseline sanity: the good header reads.
    let p = header_with(&dir, "good.mhd", &GOOD);
    assert_eq!(mhd::read(&p).unwrap().data, vec![7; 24]);

    // Spacing: negative, zero, NaN, infinite, not a number, wrong count.
    for (i, bad) in ["1 -1 1", "0 1 1", "1 1 NaN", "inf 1 1", "1 one 1", "1 1"]
        .iter()
        .enumerate()
    {
        let name = format!("spacing{i}.mhd");
        header_lines(
            &dir,
            &name,
            &good_with("ElementSpacing", &format!("ElementSpacing = {bad}")),
        );
        assert_format(read(&name), &name, &["ElementSpacing", bad]);
    }
    header_lines(
        &dir,
        "size.mhd",
        &good_with("ElementSpacing", "ElementSize = 1 0 1"),
    );
    assert_format(read("size.mhd"), "size.mhd", &["ElementSize", "> 0"]);

    // Element types.
    header_lines(
        &dir,
        "float.mhd",
        &good_with("ElementType", "ElementType = MET_LONG_LONG"),
    );
    assert_format(
        read("float.mhd"),
        "float.mhd",
        &["unsupported element type MET_LONG_LONG", "MET_DOUBLE"],
    );
    header_lines(
        &dir,
        "lower.mhd",
        &good_with("ElementType", "ElementType = met_uchar"),
    );
    assert_format(
        read("lower.mhd"),
        "lower.mhd",
        &["unsupported element type met_uchar"],
    );
    header_lines(&dir, "notype.mhd", &good_with("ElementType", ""));
    assert_format(read("notype.mhd"), "notype.mhd", &["missing ElementType"]);

    // Dimensionality and dims.
    header_lines(&dir, "ndims2.mhd", &good_with("NDims", "NDims = 2"));
    assert_format(read("ndims2.mhd"), "ndims2.mhd", &["NDims = 2", "3-D"]);
    header_lines(&dir, "nondims.mhd", &good_with("NDims", ""));
    assert_format(read("nondims.mhd"), "nondims.mhd", &["missing NDims"]);
    header_lines(&dir, "dim0.mhd", &good_with("DimSize", "DimSize = 4 0 2"));
    assert_format(read("dim0.mhd"), "dim0.mhd", &["DimSize", "'0'"]);
    header_lines(
        &dir,
        "dimneg.mhd",
        &good_with("DimSize", "DimSize = 4 -3 2"),
    );
    assert_format(read("dimneg.mhd"), "dimneg.mhd", &["DimSize", "'-3'"]);
    header_lines(&dir, "dim2.mhd", &good_with("DimSize", "DimSize = 4 3"));
    assert_format(
        read("dim2.mhd"),
        "dim2.mhd",
        &["expected 3 values", "found 2"],
    );
    header_lines(&dir, "nodim.mhd", &good_with("DimSize", ""));
    assert_format(read("nodim.mhd"), "nodim.mhd", &["missing DimSize"]);
    let t = std::time::Instant::now();
    header_lines(
        &dir,
        "huge.mhd",
        &good_with("DimSize", "DimSize = 100000 100000 100000"),
    );
    assert_format(read("huge.mhd"), "huge.mhd", &["exceed"]);
    header_lines(
        &dir,
        "max.mhd",
        &good_with("DimSize", "DimSize = 4294967295 4294967295 4294967295"),
    );
    assert_format(read("max.mhd"), "max.mhd", &["exceed"]);
    header_lines(
        &dir,
        "big.mhd",
        &good_with("DimSize", "DimSize = 4294967296 1 1"),
    );
    assert_format(read("big.mhd"), "big.mhd", &["'4294967296'"]);
    assert!(t.elapsed().as_secs() < 2);
    // Dims that disagree with the data file: the message names the data file.
    header_lines(
        &dir,
        "mismatch.mhd",
        &good_with("DimSize", "DimSize = 4 3 3"),
    );
    assert_format(
        read("mismatch.mhd"),
        "d.raw",
        &["expected 36 bytes", "has 24 bytes"],
    );

    // ElementDataFile missing, empty, unsupported forms, or pointing nowhere.
    header_lines(&dir, "nodata.mhd", &good_with("ElementDataFile", ""));
    assert_format(
        read("nodata.mhd"),
        "nodata.mhd",
        &["missing ElementDataFile"],
    );
    header_lines(
        &dir,
        "emptydata.mhd",
        &good_with("ElementDataFile", "ElementDataFile ="),
    );
    assert_format(
        read("emptydata.mhd"),
        "emptydata.mhd",
        &["ElementDataFile is empty"],
    );
    header_lines(
        &dir,
        "list.mhd",
        &good_with("ElementDataFile", "ElementDataFile = LIST"),
    );
    assert_format(read("list.mhd"), "list.mhd", &["LIST"]);
    header_lines(
        &dir,
        "pattern.mhd",
        &good_with("ElementDataFile", "ElementDataFile = s%03d.raw 1 2 1"),
    );
    assert_format(read("pattern.mhd"), "pattern.mhd", &["not supported"]);
    header_lines(
        &dir,
        "gone.mhd",
        &good_with("ElementDataFile", "ElementDataFile = gone.raw"),
    );
    assert_io(read("gone.mhd"), "gone.raw", std::io::ErrorKind::NotFound);

    // Compression and other unsupported encodings.
    let mut lines = good_with("ElementDataFile", "CompressedData = True");
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "zip.mhd", &lines);
    // d.raw holds plain bytes, not a zlib stream.
    assert_format(read("zip.mhd"), "d.raw", &["zlib stream is corrupt"]);
    let mut lines = good_with("ElementDataFile", "BinaryData = False");
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "ascii.mhd", &lines);
    assert_format(read("ascii.mhd"), "ascii.mhd", &["BinaryData = False"]);
    let mut lines = good_with("ElementDataFile", "ElementNumberOfChannels = 3");
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "rgb.mhd", &lines);
    assert_format(read("rgb.mhd"), "rgb.mhd", &["ElementNumberOfChannels = 3"]);
    let mut lines = good_with("ElementDataFile", "ElementByteOrderMSB = maybe");
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "msb.mhd", &lines);
    assert_format(read("msb.mhd"), "msb.mhd", &["ElementByteOrderMSB = maybe"]);
    let mut lines = good_with("ElementDataFile", "ElementByteOrderMSB = True");
    lines.push("BinaryDataByteOrderMSB = False".into());
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "msb2.mhd", &lines);
    assert_format(read("msb2.mhd"), "msb2.mhd", &["disagree"]);
    let mut lines = good_with("ElementDataFile", "HeaderSize = -7");
    lines.push("ElementDataFile = d.raw".into());
    header_lines(&dir, "hs.mhd", &lines);
    assert_format(read("hs.mhd"), "hs.mhd", &["HeaderSize = -7"]);
    header_lines(
        &dir,
        "tube.mhd",
        &good_with("NDims", "ObjectType = Tube\nNDims = 3"),
    );
    assert_format(read("tube.mhd"), "tube.mhd", &["ObjectType = Tube"]);

    // Malformed lines: no '=', duplicate key, keys are case-sensitive.
    header_lines(&dir, "noeq.mhd", &good_with("NDims", "NDims 3"));
    assert_format(read("noeq.mhd"), "noeq.mhd", &["line 1", "Key = Value"]);
    header_lines(&dir, "dup.mhd", &good_with("NDims", "NDims = 3\nNDims = 3"));
    assert_format(
        read("dup.mhd"),
        "dup.mhd",
        &["line 2", "duplicate key NDims"],
    );
    header_lines(&dir, "case.mhd", &good_with("NDims", "ndims = 3"));
    assert_format(read("case.mhd"), "case.mhd", &["missing NDims"]);

    // Non-UTF-8 bytes in the header.
    let mut bytes = b"NDims = 3\nDimSize = 4 3 2\nElementType = MET_UCHAR\nComment = caf".to_vec();
    bytes.extend_from_slice(&[0xE9, 0xFF, b'\n']);
    bytes.extend_from_slice(b"ElementDataFile = d.raw\n");
    std::fs::write(dir.join("latin1.mhd"), &bytes).unwrap();
    assert_format(
        read("latin1.mhd"),
        "latin1.mhd",
        &["line 4", "not valid UTF-8"],
    );
    // Binary junk with no newline: bounded read, clear error, no hang.
    std::fs::write(dir.join("junk.mhd"), vec![b'A'; 3 << 20]).unwrap();
    assert_format(
        read("junk.mhd"),
        "junk.mhd",
        &["no ElementDataFile in the first 1048576 bytes"],
    );
    std::fs::write(dir.join("long.mhd"), "Comment = x\n".repeat(100_000)).unwrap();
    assert_format(
        read("long.mhd"),
        "long.mhd",
        &["no ElementDataFile in the first"],
    );
    let long_value = format!("NDims = 3\nElementType = {}\n", "X".repeat(5000));
    std::fs::write(dir.join("longvalue.mhd"), long_value).unwrap();
    assert_format(
        read("longvalue.mhd"),
        "longvalue.mhd",
        &["line 2", "ElementType", "longer than 4096"],
    );
    std::fs::write(dir.join("empty.mhd"), b"").unwrap();
    assert_format(read("empty.mhd"), "empty.mhd", &["missing ElementDataFile"]);

    // A missing header.
    assert_io(
        read("absent.mhd"),
        "absent.mhd",
        std::io::ErrorKind::NotFound,
    );
    assert_io(
        read_path(&dir.join("absent.mha")).unwrap_err(),
        "absent.mha",
        std::io::ErrorKind::NotFound,
    );
    let _ = std::fs::remove_dir_all(&dir);
}
