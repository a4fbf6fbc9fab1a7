#![no_main]
//! TIFF: the input is the whole (multi-page) file.
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let p = common::scratch().join("x.tif");
    if std::fs::write(&p, data).is_ok() {
        if let Ok(v) = precast::formats::load_path(&p) {
            common::convert(&v);
        }
    }
});
