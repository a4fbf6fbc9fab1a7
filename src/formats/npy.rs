//! NumPy `.npy` arrays (the format `numpy.save` writes, versions 1.0, 2.0
//! and 3.0 of NEP 1): a magic string, a version, a little-endian header
//! length (u16 for 1.0, u32 after), and a Python dict literal with `descr`,
//! `fortran_order` and `shape`; the data follows uncompressed.
//!
//! **Axes.** The array is read in its memory order, never copied or
//! transposed: the fastest-varying axis in memory is x. For a C-order
//! array that is the last axis (`a[z, y, x]`, as SimpleITK's
//! `GetArrayFromImage` gives), for a Fortran-order one the first
//! (`a[x, y, z]`, as nibabel's arrays usually are). A 2-D array is one
//! slice. The file stores no spacing or orientation: spacing 1, RAS axes.
//!
//! Refused with the field named: an `descr` that is not one of the
//! element types precast reads (`b1`, complex, `O` object arrays,
//! structured dtypes, strings), a shape of other than 2 or 3 axes or with
//! a zero, a header that is not a dict literal, data shorter or longer
//! than the shape needs.

use std::convert::Infallible;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;

use super::body::{Data, Layout};
use super::raw::DataOffset;
use super::{
    encode, in_file, io_err, shorten, Endian, FileVolume, Probe, Region, Samples, ScalarType,
};
use crate::orientation::Orientation;
use crate::volume::{checked_voxel_count, VolumeError};

const MAGIC: &[u8; 6] = b"\x93NUMPY";

/// Headers longer than this are not arrays a volume comes in (NumPy's own
/// limit for reading is 10000 bytes by default).
const MAX_HEADER: u64 = 1 << 16;

/// Reads the array of `path`.
pub fn load(path: &Path) -> Result<FileVolume, VolumeError> {
    load_region(path, None)
}

/// The voxels of `region` (all for `None`), read row by row from the file.
pub fn load_region(path: &Path, region: Option<&Region>) -> Result<FileVolume, VolumeError> {
    parse(path)?.load_region(path, region, |_, never| match *never {})
}

/// The header of `path` as a [`Probe`] (its data can stream box by box).
pub fn probe(path: &Path) -> Result<Probe, VolumeError> {
    Ok(parse(path)?.probe(path))
}

/// Parses and checks the header of `path`.
fn parse(path: &Path) -> Result<Layout<Infallible>, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let mut file = std::fs::File::open(path).map_err(io_err(path))?;
    let mut head = [0u8; 12];
    let got = read_up_to(&mut file, &mut head).map_err(io_err(path))?;
    if got < 10 || &head[..6] != MAGIC {
        return Err(fmt(
            "not a NumPy .npy file (no \\x93NUMPY magic at its start)".to_string(),
        ));
    }
    let (major, minor) = (head[6], head[7]);
    let (len, start) = match major {
        1 => (u64::from(u16::from_le_bytes([head[8], head[9]])), 10u64),
        2 | 3 if got >= 12 => (
            u64::from(u32::from_le_bytes([head[8], head[9], head[10], head[11]])),
            12,
        ),
        _ => {
            return Err(fmt(format!(
                ".npy version {major}.{minor} is not one precast reads (1.0, 2.0, 3.0)"
            )))
        }
    };
    if len > MAX_HEADER {
        return Err(fmt(format!(
            "header length {len} exceeds {MAX_HEADER} bytes: not a volume's header"
        )));
    }
    let mut text = vec![0u8; len as usize];
    file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
    if read_up_to(&mut file, &mut text).map_err(io_err(path))? < text.len() {
        return Err(fmt(format!(
            "truncated: the header of {len} bytes ends early"
        )));
    }
    let text = std::str::from_utf8(&text)
        .map_err(|_| fmt("the header is not text (UTF-8)".to_string()))?;
    let header = Header::parse(text).map_err(fmt)?;
    let (scalar, endian) = dtype(&header.descr).map_err(fmt)?;
    // Memory order, fastest first (module notes).
    let sh = &header.shape;
    let dims = match (sh.len(), header.fortran) {
        (3, false) => Some([sh[2], sh[1], sh[0]]),
        (3, true) => Some([sh[0], sh[1], sh[2]]),
        (2, false) => Some([sh[1], sh[0], 1]),
        (2, true) => Some([sh[0], sh[1], 1]),
        _ => None,
    }
    .ok_or_else(|| {
        fmt(format!(
            "shape {sh:?} has {} axes: precast reads 3-D arrays (or 2-D, as one slice)",
            sh.len()
        ))
    })?;
    let dims = dims
        .iter()
        .map(|&n| u32::try_from(n).ok().filter(|&n| n > 0))
        .collect::<Option<Vec<u32>>>()
        .ok_or_else(|| {
            fmt(format!(
                "shape {:?}: every axis must be 1..=4294967295",
                header.shape
            ))
        })?;
    let dims = [dims[0], dims[1], dims[2]];
    checked_voxel_count(dims).map_err(|e| in_file(path, e))?;
    Ok(Layout {
        dims,
        spacing: [1.0; 3],
        scalar,
        endian,
        data_path: path.to_path_buf(),
        data: Data::Raw(DataOffset::At(start + len)),
        orientation: Orientation::default(),
    })
}

/// Reads until `buf` is full or the stream ends; the bytes read.
fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

/// The dict of a `.npy` header.
#[derive(Debug, PartialEq)]
struct Header {
    descr: String,
    fortran: bool,
    shape: Vec<u64>,
}

impl Header {
    /// Parses `{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }`
    /// (keys in any order, either quote, trailing commas and spaces).
    fn parse(text: &str) -> Result<Header, String> {
        let t = text.trim_end_matches(['\n', ' ', '\0']).trim();
        let inner = t
            .strip_prefix('{')
            .and_then(|s| s.strip_suffix('}'))
            .ok_or_else(|| format!("the header is not a dict literal: {}", shorten(t)))?;
        let (mut descr, mut fortran, mut shape) = (None, None, None);
        let mut rest = inner.trim_start();
        while !rest.is_empty() {
            let (key, after) = quoted(rest).ok_or_else(|| {
                format!(
                    "the header's keys must be quoted strings: {}",
                    shorten(rest)
                )
            })?;
            let after = after
                .trim_start()
                .strip_prefix(':')
                .ok_or_else(|| format!("no ':' after the header key '{key}'"))?
                .trim_start();
            let after = match key.as_str() {
                "descr" => {
                    let (v, a) = quoted(after).ok_or_else(|| {
                        format!(
                            "descr: {}: not a simple dtype string (structured arrays are not volumes)",
                            shorten(after)
                        )
                    })?;
                    descr = Some(v);
                    a
                }
                "fortran_order" => {
                    let (v, a) = if let Some(a) = after.strip_prefix("True") {
                        (true, a)
                    } else if let Some(a) = after.strip_prefix("False") {
                        (false, a)
                    } else {
                        return Err(format!(
                            "fortran_order: {}: expected True or False",
                            shorten(after)
                        ));
                    };
                    fortran = Some(v);
                    a
                }
                "shape" => {
                    let close = after
                        .strip_prefix('(')
                        .and_then(|s| s.find(')').map(|i| (&s[..i], &s[i + 1..])))
                        .ok_or_else(|| format!("shape: {}: expected a tuple", shorten(after)))?;
                    let dims = close
                        .0
                        .split(',')
                        .map(str::trim)
                        .filter(|s| !s.is_empty())
                        .map(|s| s.trim_end_matches('L').parse::<u64>())
                        .collect::<Result<Vec<u64>, _>>()
                        .map_err(|_| format!("shape: ({}): expected whole numbers", close.0))?;
                    shape = Some(dims);
                    close.1
                }
                other => return Err(format!("unknown header key '{other}'")),
            };
            rest = after.trim_start();
            rest = rest.strip_prefix(',').unwrap_or(rest).trim_start();
        }
        Ok(Header {
            descr: descr.ok_or("the header has no 'descr'")?,
            fortran: fortran.ok_or("the header has no 'fortran_order'")?,
            shape: shape.ok_or("the header has no 'shape'")?,
        })
    }
}

/// The string literal at the start of `s` ('...' or "...", no escapes) and
/// what follows it.
fn quoted(s: &str) -> Option<(String, &str)> {
    let q = s.chars().next().filter(|&c| c == '\'' || c == '"')?;
    let body = &s[1..];
    let end = body.find(q)?;
    Some((body[..end].to_string(), &body[end + 1..]))
}

/// The element type and byte order of a dtype string (`<u2`, `>f8`,
/// `|u1`, `u1`, `=i2`: `=` is the writer's native order, little endian on
/// every machine NumPy ships wheels for).
fn dtype(descr: &str) -> Result<(ScalarType, Endian), String> {
    let (order, code) = match descr.chars().next() {
        Some('<') | Some('|') | Some('=') => (Endian::Little, &descr[1..]),
        Some('>') => (Endian::Big, &descr[1..]),
        _ => (Endian::Little, descr),
    };
    let scalar = match code {
        "u1" | "B" => ScalarType::U8,
        "i1" | "b" => ScalarType::I8,
        "u2" | "H" => ScalarType::U16,
        "i2" | "h" => ScalarType::I16,
        "u4" | "I" => ScalarType::U32,
        "i4" | "i" => ScalarType::I32,
        "f4" | "f" => ScalarType::F32,
        "f8" | "d" => ScalarType::F64,
        _ => {
            let what = match code.chars().next() {
                Some('O') => "an object array (Python objects, not numbers)",
                Some('b') | Some('?') => "a boolean array",
                Some('c') => "a complex array",
                Some('U') | Some('S') | Some('a') => "a string array",
                Some('M') | Some('m') => "a date/time array",
                _ => "an element type precast does not read",
            };
            return Err(format!(
                "descr '{descr}' is {what}: precast reads u1, i1, u2, i2, u4, i4, f4 and f8"
            ));
        }
    };
    Ok((scalar, order))
}

/// Writes `vol` as a C-order `.npy` array of shape `(nz, ny, nx)`, little
/// endian, version 1.0 (the voxels in their order, x fastest). The array
/// holds no spacing, orientation or rescale: a rescaled volume is written
/// as its physical values in `f64` (`slope * stored + intercept`, what
/// nibabel's `get_fdata` and pydicom's modality LUT give), others as
/// stored.
pub fn write_samples(path: &Path, vol: &FileVolume) -> Result<(), VolumeError> {
    let physical;
    let samples = if vol.rescale == (1.0, 0.0) {
        &vol.samples
    } else {
        physical = Samples::F64((0..vol.samples.len()).map(|i| vol.value(i)).collect());
        &physical
    };
    let code = match samples.scalar() {
        ScalarType::U8 => "|u1",
        ScalarType::I8 => "|i1",
        ScalarType::U16 => "<u2",
        ScalarType::I16 => "<i2",
        ScalarType::U32 => "<u4",
        ScalarType::I32 => "<i4",
        ScalarType::F32 => "<f4",
        ScalarType::F64 => "<f8",
    };
    let [nx, ny, nz] = vol.dims;
    let mut dict =
        format!("{{'descr': '{code}', 'fortran_order': False, 'shape': ({nz}, {ny}, {nx}), }}");
    // The data starts on a multiple of 64 bytes; the header ends in '\n'.
    while (10 + dict.len() + 1) % 64 != 0 {
        dict.push(' ');
    }
    dict.push('\n');
    let mut out = Vec::with_capacity(10 + dict.len() + samples.len() * 8);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&[1, 0]);
    // Cannot overflow: the dict is well under 64 KiB.
    out.extend_from_slice(&(dict.len() as u16).to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.extend_from_slice(&encode(samples, Endian::Little));
    std::fs::write(path, out).map_err(io_err(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_parse_as_numpy_writes_them() {
        let h =
            Header::parse("{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }   \n")
                .unwrap();
        assert_eq!(
            h,
            Header {
                descr: "<u2".into(),
                fortran: false,
                shape: vec![3, 4, 5]
            }
        );
        let h = Header::parse("{\"shape\": (7,8), \"fortran_order\": True, \"descr\": \">f8\"}")
            .unwrap();
        assert_eq!(
            (h.shape, h.fortran, h.descr.as_str()),
            (vec![7, 8], true, ">f8")
        );
        for bad in [
            "['descr']",
            "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2,)}",
            "{'descr': '<f4', 'fortran_order': maybe, 'shape': (2,)}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2, x)}",
            "{'descr': '<f4', 'fortran_order': False}",
            "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), 'extra': 1}",
        ] {
            assert!(Header::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn dtypes_and_their_refusals() {
        assert_eq!(dtype("<u2"), Ok((ScalarType::U16, Endian::Little)));
        assert_eq!(dtype(">i4"), Ok((ScalarType::I32, Endian::Big)));
        assert_eq!(dtype("|u1"), Ok((ScalarType::U8, Endian::Little)));
        assert_eq!(dtype("<f8"), Ok((ScalarType::F64, Endian::Little)));
        for (d, why) in [
            ("|O", "object"),
            ("|b1", "boolean"),
            ("<c8", "complex"),
            ("<U3", "string"),
            ("<i8", "does not read"),
        ] {
            let e = dtype(d).unwrap_err();
            assert!(e.contains(why) && e.contains(d), "{d}: {e}");
        }
    }
}
