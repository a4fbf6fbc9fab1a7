//! Inputs the fuzz targets (`fuzz/`) found problems with, kept as
//! regression tests: each runs through the same path as its target and
//! must now end in a clear error (the text listed here), not a crash, an
//! abort or a multi-gigabyte allocation.
//!
//! - dicom/huge-claimed-length: an 839-byte file whose element claims
//!   55769 bytes (and, in its mutations, up to 4 GB); dicom-parser allocated
//!   and zeroed the claimed length before reading, so such files cost
//!   gigabytes (3.5 GB RSS, 4 inputs/s under the fuzzer). Now refused by
//!   `formats::dicom::check_structure` before parsing.
//! - dicom/unknown-vr-long-length: an element with the unknown VR "U@",
//!   which dicom-parser reads as UN (4-byte length, here 4292345853) while the
//!   structure check read a 2-byte length; dicom-parser then asked for a 4 GB
//!   buffer. The check now treats every VR outside PS3.5's 2-byte-length list
//!   as having a 4-byte length.
//! - dicom/binary-length-not-multiple: an SL element of 6 bytes;
//!   dicom-parser reads one 4-byte value and continues mid-value, taking
//!   text for the next header and its length (775 MB). The structure check
//!   now refuses binary values whose length is not a whole number of values.
//! - dicom/meta-group-off-group-tag: a tag of another group inside the file
//!   meta group. dicom-object reads the meta group by its length (0002,0000),
//!   found the big-endian transfer syntax after that tag and parsed the data
//!   set as big endian, where a 402 MB length appears; the structure check
//!   stopped at the foreign tag and checked the data set as little endian.
//!   It now reads the meta group as dicom-object does.
//! - dicom/jpeg-frame-size: a JPEG Extended file whose JPEG frame header
//!   says 65498 x 65002 samples (Rows x Columns 21 x 37): the decoder
//!   allocated the frame (8.5 GB) before decoding it. The frame's size is
//!   now checked against Rows x Columns (and its blocks against the data's
//!   bits) first.
//! - (dicom_pixel_count_is_checked_before_decoding) Rows x Columns far
//!   beyond the pixel data made the decoders allocate up to 1.3 GB.

mod common;

use std::path::Path;

/// Splits at the fuzz targets' file marker (see fuzz/fuzz_targets/common.rs).
fn split(data: &[u8]) -> (&[u8], &[u8]) {
    match data.windows(3).position(|w| w == [0xFF, 0x00, 0xFF]) {
        Some(i) => (&data[..i], &data[i + 3..]),
        None => (data, &[]),
    }
}

/// A fresh folder holding a valid one-slice 3x2 16-bit series written by
/// precast (`slice0000.dcm`).
fn one_slice_series(name: &str) -> common::files::TempDir {
    let dir = common::files::temp_dir(name);
    let v = precast::formats::FileVolume::new(
        &dir,
        [3, 2, 1],
        [1.0; 3],
        precast::formats::Samples::U16(vec![1, 2, 3, 4, 5, 6]),
        (1.0, 0.0),
    )
    .unwrap();
    precast::formats::dicom::write_series(&dir, &v).unwrap();
    dir
}

#[test]
fn dicom_findings_are_clear_errors() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fuzz_regressions/dicom");
    let cases = [
        (
            "binary-length-not-multiple",
            "element (0020,0027) at byte 450 has VR SL but a length of 6 bytes, not a multiple of 4",
        ),
        (
            "huge-claimed-length",
            // Read as dicom-parser reads it (an unknown VR has a 4-byte
            // length), its first bad element is an earlier one than the
            // 55769-byte claim the first structure check reported.
            "element (D9D9,D9D9) at byte 430 claims 3654932953 bytes, but only 397 remain",
        ),
        (
            "jpeg-frame-size",
            "frame 1: the JPEG image is 65498x65002, Columns x Rows say 37x21",
        ),
        (
            "meta-group-off-group-tag",
            "element (0000,0000) at byte 358 claims 402653184 bytes, but only 24 remain",
        ),
        (
            "unknown-vr-long-length",
            "element (0028,0010) at byte 586 claims 4292345853 bytes, but only 120 remain",
        ),
    ];
    let listed: Vec<&str> = cases.iter().map(|c| c.0).collect();
    let mut on_disk: Vec<String> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    on_disk.sort();
    assert_eq!(on_disk, listed, "every kept input needs an expectation");
    for (name, needle) in cases {
        let data = std::fs::read(root.join(name)).unwrap();
        let dir = common::files::temp_dir(&format!("fuzz-dicom-{name}"));
        let (a, b) = split(&data);
        std::fs::write(dir.join("a.dcm"), a).unwrap();
        if !b.is_empty() {
            std::fs::write(dir.join("b.dcm"), b).unwrap();
        }
        let err = precast::formats::load_path(&dir).unwrap_err().to_string();
        assert!(err.contains(needle), "{name}: {err}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn dicom_structure_check_bounds_lengths_and_nesting() {
    use precast::formats::dicom::check_structure;
    // A valid slice written by precast passes.
    let dir = one_slice_series("fuzz-dicom-valid");
    let good = std::fs::read(dir.join("slice0000.dcm")).unwrap();
    assert_eq!(check_structure(&good), Ok(()));
    // Every truncation of it is refused or passes, without panicking.
    for n in 0..good.len() {
        let _ = check_structure(&good[..n]);
    }
    assert!(check_structure(&good[..100])
        .unwrap_err()
        .contains("Part 10"));
    // The pixel data claiming ~4 GB.
    let at = good
        .windows(6)
        .position(|w| w == b"\xe0\x7f\x10\x00OW")
        .unwrap();
    let mut huge = good.clone();
    huge[at + 8..at + 12].copy_from_slice(&0xFFFF_FFF0u32.to_le_bytes());
    let e = check_structure(&huge).unwrap_err();
    assert!(
        e.contains("(7FE0,0010)") && e.contains("claims 4294967280 bytes"),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A slice whose Rows x Columns claim far more pixels than its pixel data
/// holds is refused before any decoder allocates the claimed image (the
/// dicom fuzzer's inputs of a few KB cost up to 1.3 GB before this check).
#[test]
fn dicom_pixel_count_is_checked_before_decoding() {
    let dir = one_slice_series("fuzz-dicom-rows");
    let path = dir.join("slice0000.dcm");
    let mut bytes = std::fs::read(&path).unwrap();
    // (0028,0010) Rows, US, length 2: claim 60000 rows.
    let at = bytes
        .windows(8)
        .position(|w| w == b"\x28\x00\x10\x00US\x02\x00")
        .unwrap();
    bytes[at + 8..at + 10].copy_from_slice(&60000u16.to_le_bytes());
    std::fs::write(&path, &bytes).unwrap();
    let e = precast::formats::load_path(&dir).unwrap_err().to_string();
    assert!(
        e.contains("slice0000.dcm")
            && e.contains(
                "PixelData holds 12 bytes, 1 frame(s) of Rows x Columns = 3x60000 16-bit pixels need 360000"
            ),
        "{e}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
