#![no_main]
//! NRRD: attached `.nrrd`, or `.nhdr` with detached data files.
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let dir = common::scratch();
    let (header, detached) = common::split(data);
    for name in ["d.raw", "d.raw.gz", "x.raw"] {
        let _ = std::fs::write(dir.join(name), detached);
    }
    for name in ["x.nrrd", "x.nhdr"] {
        let p = dir.join(name);
        if std::fs::write(&p, header).is_ok() {
            if let Ok(v) = precast::formats::load_path(&p) {
                common::convert(&v);
            }
        }
    }
});
