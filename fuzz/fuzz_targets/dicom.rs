#![no_main]
//! DICOM series: the input, split at the marker, is two slice files of one
//! folder (so series assembly is exercised as well as parsing).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let dir = common::scratch().join("series");
    let _ = std::fs::remove_dir_all(&dir);
    if std::fs::create_dir_all(&dir).is_err() {
        return;
    }
    let (a, b) = common::split(data);
    let _ = std::fs::write(dir.join("a.dcm"), a);
    if !b.is_empty() {
        let _ = std::fs::write(dir.join("b.dcm"), b);
    }
    if let Ok(v) = precast::formats::load_path(&dir) {
        common::convert(&v);
    }
});
