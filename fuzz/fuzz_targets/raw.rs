#![no_main]
//! Headerless raw: the first 16 bytes choose the spec (dims, type, byte
//! order, header bytes, spacing), the rest is the file; the same bytes
//! also choose a box read with `load_region`, which must be the crop of
//! the whole where both read.
use libfuzzer_sys::fuzz_target;
use precast::formats::{raw, Endian, Region, ScalarType};

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    if data.len() < 16 {
        return;
    }
    let (spec, file) = data.split_at(16);
    let spec_bytes = spec;
    let d = |i: usize| u32::from(u16::from_le_bytes([spec[i], spec[i + 1]]));
    let spec = raw::RawSpec {
        dims: [d(0), d(2), d(4)],
        scalar: ScalarType::ALL[usize::from(spec[6]) % ScalarType::ALL.len()],
        endian: if spec[7] & 1 == 0 { Endian::Little } else { Endian::Big },
        spacing: [
            f64::from(spec[8]) / 16.0,
            f64::from(spec[9]) / 16.0,
            f64::from(i8::from_le_bytes([spec[10]])) / 16.0,
        ],
        header_bytes: u64::from(u32::from_le_bytes([spec[12], spec[13], spec[14], spec[15]])),
    };
    let p = common::scratch().join("x.raw");
    if std::fs::write(&p, file).is_ok() {
        let whole = raw::load(&p, &spec);
        if let Ok(v) = &whole {
            common::convert(v);
        }
        let b = |i: usize| u32::from(spec_bytes[i]);
        let region = Region {
            start: [b(0) % 4, b(2) % 4, b(4) % 4],
            size: [b(1) % 5, b(3) % 5, b(5) % 5],
        };
        if let Ok(part) = raw::load_region(&p, &spec, Some(&region)) {
            if let Ok(v) = &whole {
                assert_eq!(v.crop(&region).ok(), Some(part), "a box is the crop of the whole");
            }
        }
    }
});
