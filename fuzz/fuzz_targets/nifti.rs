#![no_main]
//! NIfTI-1: the input is the whole file (gzip is detected from its content).
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch().join("x.nii");
    if std::fs::write(&p, data).is_ok() {
        if let Ok(v) = precast::formats::load_path(&p) {
            common::convert(&v);
        }
    }
});
