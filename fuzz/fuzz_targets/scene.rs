#![no_main]
//! Scene files: any text through the strict TOML parser and validation.
//! Paths resolve against an empty scratch folder, so file volumes fail to
//! open (their readers have targets of their own); synthetic volumes are
//! built, which exercises the size checks.
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    if let Ok(text) = std::str::from_utf8(data) {
        let base = common::scratch().join("scenes");
        let _ = precast::scene::Scene::parse(text, std::path::Path::new("fuzz.toml"), &base);
    }
});
