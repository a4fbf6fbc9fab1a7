//! NRRD (`.nrrd` / `.nhdr`) reader and writer.
//!
//! NRRD ("nearly raw raster data") is the format of Teem, defined at
//! <http://teem.sourceforge.net/nrrd/format.html>. A file starts with the
//! magic `NRRD000X` (X = 1..=5), then one `field: description` per line,
//! `# comment` lines and `key:=value` pairs; a blank line ends the header.
//! The data either follows that blank line in the same file (attached
//! header, `.nrrd`), or lives in the file named by `data file: NAME`,
//! relative to the header's folder (detached header, usually `.nhdr`).
//!
//! Only what `precast` needs is implemented: `dimension: 3`, `sizes`,
//! `type` 8- or 16-bit unsigned (all the spec's spellings), `endian`
//! (required for 16-bit data), `encoding` `raw` or `gzip` (`gz`), spacing
//! from `spacings` or from the lengths of the `space directions` vectors
//! (default 1), `line skip` (lines skipped in the data file before the
//! data; for gzip, before decompression) and `byte skip` (for raw data,
//! bytes skipped after the lines, `-1` meaning "the data is the last bytes
//! of the file"; for gzip, bytes skipped in the decompressed stream, as the
//! spec says, and `-1` is refused). Field identifiers and type / encoding
//! names are matched case-insensitively, as the spec allows. Fields that do
//! not change how the voxels are laid out (`content`, `kinds`, `units`...)
//! and unknown fields are ignored; `space`, `space directions` and `space
//! origin` give the orientation (see `orientation`); everything that
//! would change the layout and is not supported (`ascii` / `hex` / `bzip2`
//! encodings, multi-file `data file: LIST`, 'none' axes...) is refused with
//! a message saying so.
//!
//! Like the MetaImage reader, every size is validated (with
//! [`crate::volume::checked_voxel_count`]) before any data is read, raw
//! data must have exactly the expected length, and gzip data is read
//! through [`Read::take`] capped at one byte more than expected, so neither
//! a hostile header nor a gzip bomb can make us allocate more than the
//! volume needs (`formats::body`, shared with the MetaImage reader).

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use flate2::bufread::MultiGzDecoder;
use flate2::write::GzEncoder;
use flate2::Compression;

use super::body::{stream_err, Data, Layout};
use super::raw::DataOffset;
use super::{encode, io_err, shorten, Endian, FileVolume, HeaderLines, Region, ScalarType};
use crate::orientation::Orientation;
use crate::volume::{Volume, VolumeError};
use glam::{DMat3, DVec3};

mod header;
mod write;

use header::*;
pub use write::{write, write_samples};

/// The largest header we parse. Real headers are well under a kilobyte; the
/// cap bounds memory use when a file is not a NRRD file at all.
pub const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The longest value of an interpreted field (bounds error messages, which
/// quote values).
const MAX_VALUE_BYTES: usize = 4096;

/// The fields we interpret, by their canonical (lower-case, spaced) names.
const FIELDS: [&str; 13] = [
    "type",
    "dimension",
    "sizes",
    "endian",
    "encoding",
    "spacings",
    "space directions",
    "space dimension",
    "byte skip",
    "line skip",
    "data file",
    "space",
    "space origin",
];

/// Values of the fields in [`FIELDS`] and where the header text ends.
struct RawHeader {
    values: [Option<String>; FIELDS.len()],
    /// Bytes of header text, including the blank line if there is one.
    header_len: u64,
    /// Whether a blank line ended the header (attached data follows it).
    blank_line: bool,
}

impl RawHeader {
    fn get(&self, field: &str) -> Option<&str> {
        let i = FIELDS.iter().position(|f| *f == field)?;
        self.values[i].as_deref()
    }
}

/// How the voxel block is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Encoding {
    Raw,
    Gzip,
}

/// Reads a NRRD volume: `.nrrd` with the data attached after the header, or
/// a header (usually `.nhdr`) whose `data file` names the data.
///
/// Errors name the file at fault: the header for [`VolumeError::Format`]
/// problems in it (bad magic, non-UTF-8 line, unsupported type, encoding or
/// dimension, invalid sizes or spacing...), the data file for problems with
/// the data (missing, wrong length, corrupt gzip stream).
pub fn read(path: &Path) -> Result<Volume, VolumeError> {
    load(path)?.to_volume(None, None)
}

/// Like [`read`], without converting the values (any [`ScalarType`]).
pub fn load(path: &Path) -> Result<FileVolume, VolumeError> {
    load_region(path, None)
}

/// Like [`load`], only the voxels of `region`: read row by row from raw
/// data (the whole file may then exceed [`Volume::MAX_VOXELS`]),
/// decompressed whole and cropped from gzip data.
pub fn load_region(path: &Path, region: Option<&Region>) -> Result<FileVolume, VolumeError> {
    parse(path)?.load_region(path, region, read_gzip)
}

/// Where gzip data lies: the stream from byte `start` of the data file,
/// `skip` decompressed bytes ahead of the voxels.
pub(super) struct Gzip {
    start: u64,
    skip: u64,
}

/// What a NRRD header says: the grid, the element type and the data.
type Parsed = Layout<Gzip>;

/// Parses and checks the header of `path` (its [`Layout::probe`] is
/// [`super::probe_path`]'s).
pub(super) fn parse(path: &Path) -> Result<Parsed, VolumeError> {
    let header = read_header(path)?;
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let need = |field: &str| {
        header
            .get(field)
            .ok_or_else(|| fmt(format!("missing '{field}' field")))
    };

    let dimension = need("dimension")?;
    if dimension != "3" {
        return Err(fmt(format!(
            "dimension: {dimension}: only 3-D volumes (dimension: 3) are supported"
        )));
    }

    let type_name = need("type")?;
    let scalar = scalar_from_nrrd(type_name).ok_or_else(|| {
        fmt(format!(
            "unsupported NRRD type {type_name} (precast reads uint8, int8, uint16, int16, \
             int32, uint32, float and double voxels)"
        ))
    })?;

    let dims: [u32; 3] = parse_three(need("sizes")?, "sizes", |s| {
        s.parse::<u32>()
            .ok()
            .filter(|&d| d > 0)
            .ok_or_else(|| format!("'{s}' is not a whole number in 1..={}", u32::MAX))
    })
    .map_err(fmt)?;

    let encoding_name = need("encoding")?;
    let encoding = match encoding_name.to_ascii_lowercase().as_str() {
        "raw" => Encoding::Raw,
        "gzip" | "gz" => Encoding::Gzip,
        "ascii" | "text" | "txt" | "hex" | "bzip2" | "bz2" => {
            return Err(fmt(format!(
                "unsupported encoding {encoding_name} (precast reads raw and gzip NRRD data)"
            )))
        }
        _ => {
            return Err(fmt(format!(
                "unknown encoding {encoding_name} (precast reads raw and gzip NRRD data)"
            )))
        }
    };

    let endian = match header.get("endian") {
        Some(e) if e.eq_ignore_ascii_case("little") => Some(Endian::Little),
        Some(e) if e.eq_ignore_ascii_case("big") => Some(Endian::Big),
        Some(e) => return Err(fmt(format!("endian: {e} is not 'little' or 'big'"))),
        None => None,
    };
    let endian = match (scalar, endian) {
        (_, Some(e)) => e,
        // Single bytes have no byte order.
        (ScalarType::U8 | ScalarType::I8, None) => Endian::Little,
        (s, None) => {
            return Err(fmt(format!(
                "missing 'endian' field (required for {}-byte data)",
                s.size_bytes()
            )))
        }
    };

    let spacing = match (header.get("space directions"), header.get("spacings")) {
        (Some(dirs), spacings) => {
            let space_dim = header
                .get("space dimension")
                .map(|s| {
                    s.parse::<usize>().ok().filter(|&n| n > 0).ok_or_else(|| {
                        fmt(format!("space dimension: {s} is not a whole number > 0"))
                    })
                })
                .transpose()?;
            if let Some(s) = spacings {
                if s.split_whitespace().any(|t| !t.eq_ignore_ascii_case("nan")) {
                    return Err(fmt(format!(
                        "both 'spacings: {s}' and 'space directions' are given; the spec \
                         allows spacings only as NaN alongside space directions"
                    )));
                }
            }
            parse_directions(dirs, space_dim).map_err(fmt)?
        }
        (None, Some(s)) => parse_three(s, "spacings", |t| {
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v > 0.0)
                .ok_or_else(|| format!("'{t}' is not a finite number > 0"))
        })
        .map_err(fmt)?,
        (None, None) => [1.0; 3],
    };

    let byte_skip = match header.get("byte skip") {
        None => DataOffset::At(0),
        Some("-1") if encoding == Encoding::Gzip => {
            return Err(fmt(
                "byte skip: -1 (data at the end of the file) is not supported with gzip \
                 encoding; give the number of decompressed bytes to skip"
                    .to_string(),
            ))
        }
        Some("-1") => DataOffset::FromEnd,
        Some(v) => DataOffset::At(v.parse::<u64>().map_err(|_| {
            fmt(format!(
                "byte skip: {v} is not a byte count (a whole number >= 0, or -1)"
            ))
        })?),
    };
    let line_skip = match header.get("line skip") {
        None => 0,
        Some(v) => v.parse::<u64>().map_err(|_| {
            fmt(format!(
                "line skip: {v} is not a line count (a whole number >= 0)"
            ))
        })?,
    };

    let (data_path, start): (PathBuf, u64) = match header.get("data file") {
        Some(name) => {
            if name.split_whitespace().next() == Some("LIST") || name.contains('%') {
                return Err(fmt(format!(
                    "data file: {name}: multi-file (LIST or pattern) data is not supported"
                )));
            }
            let dir = path.parent().unwrap_or_else(|| Path::new(""));
            (dir.join(name), 0)
        }
        None if header.blank_line => (path.to_path_buf(), header.header_len),
        None => {
            return Err(fmt(
                "no 'data file' field and no blank line ending the header \
                 (attached data must follow a blank line)"
                    .to_string(),
            ))
        }
    };
    let start = if line_skip > 0 {
        skip_lines(&data_path, start, line_skip)?
    } else {
        start
    };

    let data = match encoding {
        Encoding::Raw => Data::Raw(match byte_skip {
            DataOffset::At(n) => DataOffset::At(
                start
                    .checked_add(n)
                    .ok_or_else(|| fmt(format!("byte skip: {n} overflows the file offset")))?,
            ),
            DataOffset::FromEnd => DataOffset::FromEnd,
        }),
        Encoding::Gzip => Data::Compressed(Gzip {
            start,
            skip: match byte_skip {
                DataOffset::At(n) => n,
                // Refused above.
                DataOffset::FromEnd => 0,
            },
        }),
    };
    let orientation = orientation(&header).map_err(fmt)?;
    Ok(Parsed {
        dims,
        spacing,
        scalar,
        endian,
        data_path,
        data,
        orientation,
    })
}

/// The orientation of a header: `space directions` (their directions; the
/// lengths are the spacing) and `space origin`, in the coordinates of
/// `space` converted to RAS ([`space_to_ras`]; coordinates with no `space`
/// are taken as RAS). Without `space directions` the axes are R, A, S.
fn orientation(header: &RawHeader) -> Result<Orientation, String> {
    let flip = match header.get("space") {
        Some(space) => space_to_ras(space).ok_or_else(|| {
            format!(
                "space: {}: not a space precast knows (right-anterior-superior, \
                 left-anterior-superior, left-posterior-superior, scanner-xyz, \
                 3D-right-handed, 3D-left-handed, their -time forms or RAS, LAS, LPS)",
                shorten(space)
            )
        })?,
        None => DVec3::ONE,
    };
    let origin = match header.get("space origin") {
        Some(text) => parse_origin(text)?,
        None => DVec3::ZERO,
    };
    let axes = match header.get("space directions").and_then(direction_vectors) {
        Some(v) => v,
        None => [DVec3::X, DVec3::Y, DVec3::Z],
    };
    // Checked in the file's own space (its numbers in the message), then
    // converted: a sign flip per axis commutes with the checks.
    let o = Orientation::new(axes, origin).map_err(|e| format!("space directions: {e}"))?;
    let flip = DMat3::from_diagonal(flip);
    Ok(Orientation {
        axes: flip * o.axes,
        origin: flip * o.origin,
    })
}

/// The offset in `path` just after `lines` newlines counted from `start`
/// (NRRD `line skip`).
fn skip_lines(path: &Path, start: u64, lines: u64) -> Result<u64, VolumeError> {
    let mut file = File::open(path).map_err(io_err(path))?;
    file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
    let mut reader = BufReader::new(file);
    let mut pos = start;
    let mut left = lines;
    while left > 0 {
        let buf = reader.fill_buf().map_err(io_err(path))?;
        if buf.is_empty() {
            return Err(VolumeError::Format {
                path: path.to_path_buf(),
                msg: format!(
                    "line skip: {lines} goes past the end of the file (only {} lines after \
                     byte {start})",
                    lines - left
                ),
            });
        }
        let used = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => {
                left -= 1;
                i + 1
            }
            None => buf.len(),
        };
        reader.consume(used);
        pos += used as u64;
    }
    Ok(pos)
}

/// Reads gzip-compressed voxels: the stream starts at byte `g.start` of
/// the data file; `g.skip` decompressed bytes are dropped before the
/// voxels, which must then be exactly as many as the grid and type say.
fn read_gzip(l: &Parsed, g: &Gzip) -> Result<FileVolume, VolumeError> {
    let path = l.data_path.as_path();
    let mut file = File::open(path).map_err(io_err(path))?;
    file.seek(SeekFrom::Start(g.start)).map_err(io_err(path))?;
    let mut decoder = MultiGzDecoder::new(BufReader::new(file));
    let skip = g.skip;
    let skipped = io::copy(&mut (&mut decoder).take(skip), &mut io::sink())
        .map_err(stream_err(path, "gzip"))?;
    if skipped < skip {
        return Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: format!(
                "gzip data ends after {skipped} bytes, before the byte skip of {skip} bytes"
            ),
        });
    }
    l.read_stream(decoder, "gzip")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_are_classified() {
        assert!(matches!(split_line("a:=b"), Line::KeyValue));
        assert!(matches!(split_line("a:b:=c: d"), Line::KeyValue));
        assert!(matches!(
            split_line("content: x:=y"),
            Line::Field("content", "x:=y")
        ));
        assert!(matches!(
            split_line("sizes:   1 2 3 "),
            Line::Field("sizes", "1 2 3")
        ));
        assert!(matches!(split_line("content:"), Line::Field("content", "")));
        assert!(matches!(split_line("sizes=1 2 3"), Line::Bad));
        assert_eq!(canonical_field(" DataFile "), "data file");
    }

    #[test]
    fn type_names() {
        for n in ["uchar", "unsigned char", "UINT8", "uint8_t"] {
            assert_eq!(scalar_from_nrrd(n), Some(ScalarType::U8), "{n}");
        }
        for n in [
            "ushort",
            "unsigned  short",
            "unsigned short int",
            "uint16",
            "uint16_t",
        ] {
            assert_eq!(scalar_from_nrrd(n), Some(ScalarType::U16), "{n}");
        }
        for n in ["signed char", "int8", "INT8_T"] {
            assert_eq!(scalar_from_nrrd(n), Some(ScalarType::I8), "{n}");
        }
        for n in [
            "short",
            "short int",
            "signed  short",
            "signed short int",
            "int16",
            "int16_t",
        ] {
            assert_eq!(scalar_from_nrrd(n), Some(ScalarType::I16), "{n}");
        }
        assert_eq!(scalar_from_nrrd("float"), Some(ScalarType::F32));
        assert_eq!(scalar_from_nrrd("double"), Some(ScalarType::F64));
        assert_eq!(scalar_from_nrrd("unsigned int"), Some(ScalarType::U32));
        assert_eq!(scalar_from_nrrd("int32_t"), Some(ScalarType::I32));
        for n in ["char", "int64", "long long", "block", ""] {
            assert_eq!(scalar_from_nrrd(n), None, "{n}");
        }
    }

    #[test]
    fn directions() {
        assert_eq!(
            parse_directions("(1,0,0) (0, 0.5 ,0)(0,0,-2.5)", Some(3)).unwrap(),
            [1.0, 0.5, 2.5]
        );
        assert_eq!(
            parse_directions("(3,4,0) (0,0,2) (1,0,0)", None).unwrap(),
            [5.0, 2.0, 1.0]
        );
        for (bad, needle) in [
            ("(1,0,0) none (0,0,1)", "'none'"),
            ("(1,0,0) (0,1,0)", "found 2"),
            ("(1,0,0) (0,1) (0,0,1)", "2 components"),
            ("(1,0,0) (0,0,0) (0,0,1)", "length 0"),
            ("(1,0,0) (0,nan,0) (0,0,1)", "'nan'"),
            ("(1,0,0 (0,1,0) (0,0,1)", "'0 (0'"),
            ("(1,0,0) (0,1,0) (0,0,1", "no matching"),
            ("1 0 0", "expected '(x,y,z)'"),
        ] {
            let e = parse_directions(bad, None).unwrap_err();
            assert!(e.contains(needle), "{bad}: {e}");
        }
        let e = parse_directions("(1,0) (0,1) (1,1)", Some(3)).unwrap_err();
        assert!(e.contains("expected 3"), "{e}");
    }

    #[test]
    fn capped_reads() {
        let data = vec![5u8; 200_000];
        use crate::formats::body::read_at_most;
        let v = read_at_most(&data[..], 200_001).unwrap();
        assert_eq!(v.len(), 200_000);
        assert!(v.capacity() <= 200_001);
        assert_eq!(read_at_most(&data[..], 1001).unwrap().len(), 1001);
        assert_eq!(read_at_most(&data[..], 0).unwrap().len(), 0);
        assert_eq!(read_at_most(&[0u8; 0][..], 5).unwrap().len(), 0);
        // A huge limit with a short stream allocates only what comes.
        let v = read_at_most(&data[..10], u64::MAX).unwrap();
        assert_eq!(v.len(), 10);
        assert!(v.capacity() <= 1 << 16);
    }
}
