//! File helpers shared by the volume-format tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use precast::volume::{checked_voxel_count, Volume, VolumeError};

// Also loaded by cli.rs: a test binary may include either helper or both.
#[allow(clippy::duplicate_mod)]
#[path = "temp.rs"]
mod temp;
pub use temp::TempDir;

/// A fresh, empty folder for one test (unique per test binary and
/// process), removed when the test passes.
pub fn temp_dir(test: &str) -> TempDir {
    TempDir::new(&format!(
        "precast-{}-{}-{}",
        env!("CARGO_CRATE_NAME"),
        std::process::id(),
        test
    ))
}

/// The shipped data folder.
pub fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/data")
}

/// Asserts `err` is a `Format` error for the file called `file` whose
/// message contains every one of `needles`.
#[track_caller]
pub fn assert_format(err: VolumeError, file: &str, needles: &[&str]) {
    let text = err.to_string();
    match &err {
        VolumeError::Format { path, .. } => {
            assert!(
                path.ends_with(file),
                "error path {} should be {file}: {text}",
                path.display()
            )
        }
        other => panic!("expected a Format error naming {file}, got {other:?}"),
    }
    assert!(text.contains(file), "message should name {file}: {text}");
    for n in needles {
        assert!(text.contains(n), "message should contain {n:?}: {text}");
    }
}

/// Asserts `err` is an `Io` error for the file called `file`.
#[track_caller]
pub fn assert_io(err: VolumeError, file: &str, kind: std::io::ErrorKind) {
    let text = err.to_string();
    match &err {
        VolumeError::Io { path, cause } => {
            assert!(path.ends_with(file), "path {} != {file}", path.display());
            assert_eq!(cause.kind(), kind, "{text}");
        }
        other => panic!("expected an Io error naming {file}, got {other:?}"),
    }
    assert!(text.contains(file), "message should name {file}: {text}");
}

/// A 16-bit pattern whose bytes differ, so byte-order mistakes show.
pub fn pattern(dims: [u32; 3], bits: u8, spacing: [f64; 3]) -> Volume {
    let n = checked_voxel_count(dims).unwrap();
    let mask = if bits == 8 { 0xff } else { 0xffff };
    let data = (0..n)
        .map(|i| ((i.wrapping_mul(2_654_435_761) >> 7) & mask) as u16)
        .collect();
    Volume::new(dims, spacing, bits, data).unwrap()
}
