#![no_main]
//! MetaImage: `.mha` with attached data, or `.mhd` with a detached file.
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let dir = common::scratch();
    let (header, detached) = common::split(data);
    let _ = std::fs::write(dir.join("d.raw"), detached);
    for name in ["x.mha", "x.mhd"] {
        let p = dir.join(name);
        if std::fs::write(&p, header).is_ok() {
            if let Ok(v) = precast::formats::load_path(&p) {
                common::convert(&v);
            }
        }
    }
});
