//! Helpers of the NRRD and NIfTI-1 tests: hand-written files and the
//! expected volumes.

use std::io::Write;
use std::path::{Path, PathBuf};

pub const SPACING: [f64; 3] = [1.0, 0.5, 2.5];

pub fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::default());
    e.write_all(bytes).unwrap();
    e.finish().unwrap()
}

pub fn put(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    path
}

/// An attached NRRD: `header` (its lines, without the blank line), the
/// blank line, then `data`.
pub fn nrrd_file(dir: &Path, name: &str, header: &str, data: &[u8]) -> PathBuf {
    let mut bytes = header.as_bytes().to_vec();
    bytes.push(b'\n');
    bytes.extend_from_slice(data);
    put(dir, name, &bytes)
}

/// A valid 4x3x2 uint8 attached header (24 voxels), one field per line.
pub const GOOD: &str = "NRRD0004\n\
                    type: uint8\n\
                    dimension: 3\n\
                    sizes: 4 3 2\n\
                    spacings: 1 0.5 2.5\n\
                    encoding: raw\n";

/// `GOOD` with the line starting with `field` replaced by `line` (or
/// removed when `line` is empty).
pub fn good_with(field: &str, line: &str) -> String {
    let mut out = String::new();
    for l in GOOD.lines() {
        if l.starts_with(field) {
            if !line.is_empty() {
                out.push_str(line);
                out.push('\n');
            }
        } else {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

/// Fields of a NIfTI-1 header, written by hand from the nifti1.h layout
/// (independently of `nifti::write`).
#[derive(Clone)]
pub struct Nii {
    pub big_endian: bool,
    pub sizeof_hdr: i32,
    pub dim: [i16; 8],
    pub datatype: i16,
    pub bitpix: i16,
    pub pixdim: [f32; 8],
    pub vox_offset: f32,
    pub slope: f32,
    pub inter: f32,
    pub magic: [u8; 4],
}

impl Nii {
    /// A valid little-endian 4x3x2 uint8 header with spacing 1, 0.5, 2.5.
    pub fn good() -> Nii {
        Nii {
            big_endian: false,
            sizeof_hdr: 348,
            dim: [3, 4, 3, 2, 1, 1, 1, 1],
            datatype: 2,
            bitpix: 8,
            pixdim: [1.0, 1.0, 0.5, 2.5, 1.0, 1.0, 1.0, 1.0],
            vox_offset: 352.0,
            slope: 0.0,
            inter: 0.0,
            magic: *b"n+1\0",
        }
    }

    /// The header (padded with zeros up to `vox_offset`, or to 352) then
    /// `data`.
    pub fn bytes(&self, data: &[u8]) -> Vec<u8> {
        let len = if self.vox_offset.is_finite() && self.vox_offset >= 352.0 {
            (self.vox_offset as usize).min(1 << 16)
        } else {
            352
        };
        let mut h = vec![0u8; len];
        let be = self.big_endian;
        let mut set = |o: usize, b: &[u8]| h[o..o + b.len()].copy_from_slice(b);
        let i32b = |v: i32| if be { v.to_be_bytes() } else { v.to_le_bytes() };
        let i16b = |v: i16| if be { v.to_be_bytes() } else { v.to_le_bytes() };
        let f32b = |v: f32| if be { v.to_be_bytes() } else { v.to_le_bytes() };
        set(0, &i32b(self.sizeof_hdr));
        for (i, d) in self.dim.iter().enumerate() {
            set(40 + 2 * i, &i16b(*d));
        }
        set(70, &i16b(self.datatype));
        set(72, &i16b(self.bitpix));
        for (i, p) in self.pixdim.iter().enumerate() {
            set(76 + 4 * i, &f32b(*p));
        }
        set(108, &f32b(self.vox_offset));
        set(112, &f32b(self.slope));
        set(116, &f32b(self.inter));
        set(344, &self.magic);
        h.extend_from_slice(data);
        h
    }
}
