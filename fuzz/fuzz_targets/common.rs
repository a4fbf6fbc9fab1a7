//! Shared by the file-reader targets: readers take paths (headers name
//! detached data files), so each input is written to files in a private
//! folder under /dev/shm (memory, not disk) and read back through the
//! public API, then converted the two ways a scene can ask for.

#![allow(dead_code)] // each target uses part of this

use std::path::{Path, PathBuf};

use precast::formats::FileVolume;

/// This process's scratch folder.
pub fn scratch() -> PathBuf {
    let base = if Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let dir = base.join(format!("precast-fuzz-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    dir
}

/// Splits `data` at the first `0xFF 0x00 0xFF` marker into (first file,
/// second file), so one input can hold a header and a detached data file.
pub fn split(data: &[u8]) -> (&[u8], &[u8]) {
    match data.windows(3).position(|w| w == [0xFF, 0x00, 0xFF]) {
        Some(i) => (&data[..i], &data[i + 3..]),
        None => (data, &[]),
    }
}

/// Exercises conversion of a successfully read volume.
pub fn convert(v: &FileVolume) {
    let _ = v.to_volume(None, None);
    let _ = v.to_volume(Some([-1000.0, 3000.0]), Some(8));
}
