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
//! not change how the voxels are laid out (`content`, `kinds`, `space
//! origin`, `units`...) and unknown fields are ignored; everything that
//! would change the layout and is not supported (`ascii` / `hex` / `bzip2`
//! encodings, multi-file `data file: LIST`, 'none' axes...) is refused with
//! a message saying so.
//!
//! Like the MetaImage reader, every size is validated (with
//! [`crate::volume::checked_voxel_count`]) before any data is read, raw
//! data must have exactly the expected length, and gzip data is read
//! through [`Read::take`] capped at one byte more than expected, so neither
//! a hostile header nor a gzip bomb can make us allocate more than the
//! volume needs. The gzip helpers here are shared with the NIfTI reader.

use std::fs::File;
use std::io::{self, BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use flate2::bufread::MultiGzDecoder;
use flate2::write::GzEncoder;
use flate2::Compression;

use super::raw::{read_block, DataOffset};
use super::{decode, encode, in_file, io_err, Endian, FileVolume, ScalarType};
use crate::volume::{checked_voxel_count, Volume, VolumeError};

/// The largest header we parse. Real headers are well under a kilobyte; the
/// cap bounds memory use when a file is not a NRRD file at all.
pub const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The longest value of an interpreted field (bounds error messages, which
/// quote values).
const MAX_VALUE_BYTES: usize = 4096;

/// The fields we interpret, by their canonical (lower-case, spaced) names.
const FIELDS: [&str; 11] = [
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
    let file = File::open(path).map_err(io_err(path))?;
    let header = read_header(path, file)?;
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
            "unsupported NRRD type {type_name} (precast reads uint8, int8, uint16, int16 \
             and float voxels)"
        ))
    })?;

    let dims: [u32; 3] = parse_three(need("sizes")?, "sizes", |s| {
        s.parse::<u32>()
            .ok()
            .filter(|&d| d > 0)
            .ok_or_else(|| format!("'{s}' is not a whole number in 1..={}", u32::MAX))
    })
    .map_err(fmt)?;
    checked_voxel_count(dims).map_err(|e| in_file(path, e))?;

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

    match encoding {
        Encoding::Raw => {
            let offset = match byte_skip {
                DataOffset::At(n) => DataOffset::At(
                    start
                        .checked_add(n)
                        .ok_or_else(|| fmt(format!("byte skip: {n} overflows the file offset")))?,
                ),
                DataOffset::FromEnd => DataOffset::FromEnd,
            };
            read_block(&data_path, dims, scalar, endian, spacing, offset)
        }
        Encoding::Gzip => {
            let skip = match byte_skip {
                DataOffset::At(n) => n,
                // Refused above.
                DataOffset::FromEnd => 0,
            };
            read_gzip(&data_path, start, skip, dims, scalar, endian, spacing)
        }
    }
}

/// Reads the magic and the header lines up to the blank line (or the end of
/// a detached header).
fn read_header(path: &Path, file: File) -> Result<RawHeader, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let too_long = || {
        format!(
            "no blank line ending the header in the first {MAX_HEADER_BYTES} bytes \
             (header too long)"
        )
    };
    let mut reader = BufReader::new(file.take(MAX_HEADER_BYTES));
    let mut values: [Option<String>; FIELDS.len()] = Default::default();
    let mut header_len = 0u64;
    let mut line = Vec::new();
    let mut number = 0u64;
    loop {
        number += 1;
        line.clear();
        let n = reader.read_until(b'\n', &mut line).map_err(io_err(path))?;
        if n == 0 {
            if number == 1 {
                return Err(fmt(
                    "empty file: bad magic (expected NRRD0001 to NRRD0005)".to_string()
                ));
            }
            if header_len >= MAX_HEADER_BYTES {
                return Err(fmt(too_long()));
            }
            // End of a header with no blank line: fine for a detached
            // header, checked by the caller for attached data.
            return Ok(RawHeader {
                values,
                header_len,
                blank_line: false,
            });
        }
        header_len += n as u64;
        let body = line.strip_suffix(b"\n").unwrap_or(&line);
        let body = body.strip_suffix(b"\r").unwrap_or(body);
        if number == 1 {
            check_magic(body).map_err(fmt)?;
        }
        if !line.ends_with(b"\n") && header_len >= MAX_HEADER_BYTES {
            // The cap cut this line short: the header is too long.
            return Err(fmt(too_long()));
        }
        if number == 1 {
            continue;
        }
        if body.is_empty() {
            return Ok(RawHeader {
                values,
                header_len,
                blank_line: true,
            });
        }
        let text = std::str::from_utf8(body).map_err(|e| {
            fmt(format!(
                "header line {number} is not valid UTF-8 (bad byte at column {})",
                e.valid_up_to() + 1
            ))
        })?;
        let text = text.trim();
        if text.is_empty() || text.starts_with('#') {
            continue;
        }
        let (name, value) = match split_line(text) {
            Line::KeyValue => continue,
            Line::Field(name, value) => (name, value),
            Line::Bad => {
                return Err(fmt(format!(
                    "header line {number} is not 'field: value', 'key:=value' or a \
                     '#' comment: {:?}",
                    shorten(text)
                )))
            }
        };
        let name = canonical_field(name);
        let Some(i) = FIELDS.iter().position(|f| *f == name) else {
            continue;
        };
        if value.len() > MAX_VALUE_BYTES {
            return Err(fmt(format!(
                "header line {number}: the value of {name} is longer than {MAX_VALUE_BYTES} bytes"
            )));
        }
        if values[i].is_some() {
            return Err(fmt(format!(
                "header line {number}: duplicate field '{name}'"
            )));
        }
        values[i] = Some(value.to_string());
    }
}

/// Checks the first line: `NRRD0001` to `NRRD0005`.
fn check_magic(line: &[u8]) -> Result<(), String> {
    let shown = || shorten(&String::from_utf8_lossy(&line[..line.len().min(64)]));
    match line.strip_prefix(b"NRRD") {
        Some(b"0001" | b"0002" | b"0003" | b"0004" | b"0005") => Ok(()),
        Some(_) => Err(format!(
            "unsupported NRRD version in magic {:?} (precast reads NRRD0001 to NRRD0005)",
            shown()
        )),
        None => Err(format!(
            "bad magic {:?}: not a NRRD file (the first line must be NRRD0001 to NRRD0005)",
            shown()
        )),
    }
}

/// One non-comment header line.
enum Line<'a> {
    /// `key:=value` metadata, which we ignore.
    KeyValue,
    /// `field: description`.
    Field(&'a str, &'a str),
    /// Neither.
    Bad,
}

/// Classifies a trimmed, non-empty, non-comment header line. A `:=` before
/// any `: ` makes a key/value pair (keys may contain `:` but not `:=`);
/// otherwise the field identifier ends at the first `: ` (or a final `:`
/// with an empty description).
fn split_line(text: &str) -> Line<'_> {
    let field_sep = text.find(": ");
    if let Some(kv) = text.find(":=") {
        if field_sep.is_none_or(|f| kv < f) {
            return Line::KeyValue;
        }
    }
    match field_sep {
        Some(i) => Line::Field(&text[..i], text[i + 2..].trim()),
        None => match text.strip_suffix(':') {
            Some(name) => Line::Field(name, ""),
            None => Line::Bad,
        },
    }
}

/// Lower-cased field identifier with the spec's alternate spellings mapped
/// to the names in [`FIELDS`].
fn canonical_field(name: &str) -> String {
    let name = name.trim().to_ascii_lowercase();
    match name.as_str() {
        "datafile" => "data file".to_string(),
        "lineskip" => "line skip".to_string(),
        "byteskip" => "byte skip".to_string(),
        _ => name,
    }
}

/// The supported NRRD type names (case and inner spacing ignored).
fn scalar_from_nrrd(name: &str) -> Option<ScalarType> {
    let words: Vec<String> = name
        .split_whitespace()
        .map(str::to_ascii_lowercase)
        .collect();
    match words.join(" ").as_str() {
        "uchar" | "unsigned char" | "uint8" | "uint8_t" => Some(ScalarType::U8),
        "signed char" | "int8" | "int8_t" => Some(ScalarType::I8),
        "ushort" | "unsigned short" | "unsigned short int" | "uint16" | "uint16_t" => {
            Some(ScalarType::U16)
        }
        "short" | "short int" | "signed short" | "signed short int" | "int16" | "int16_t" => {
            Some(ScalarType::I16)
        }
        "float" => Some(ScalarType::F32),
        _ => None,
    }
}

/// The NRRD name we write for a scalar type.
fn nrrd_name(scalar: ScalarType) -> &'static str {
    match scalar {
        ScalarType::U8 => "uint8",
        ScalarType::I8 => "int8",
        ScalarType::U16 => "uint16",
        ScalarType::I16 => "int16",
        ScalarType::F32 => "float",
    }
}

/// Parses exactly three whitespace-separated values of `field`.
fn parse_three<T: Copy + Default>(
    text: &str,
    field: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<[T; 3], String> {
    let mut out = [T::default(); 3];
    let mut count = 0usize;
    for token in text.split_whitespace() {
        if count < 3 {
            out[count] = parse(token).map_err(|e| format!("{field}: {text}: {e}"))?;
        }
        count += 1;
    }
    if count == 3 {
        Ok(out)
    } else {
        Err(format!(
            "{field}: {text}: expected 3 values (dimension: 3), found {count}"
        ))
    }
}

/// Axis spacings from `space directions`: the length of each of the three
/// `(x,y,...)` vectors. `none` (a non-spatial axis) is refused, since all
/// three axes of a volume are spatial; every vector must have the same
/// number of components, equal to `space dimension` when that is given.
fn parse_directions(text: &str, space_dim: Option<usize>) -> Result<[f64; 3], String> {
    let bad = |why: String| format!("space directions: {text}: {why}");
    let mut out = [0.0; 3];
    let mut count = 0usize;
    let mut components: Option<usize> = space_dim;
    let mut rest = text.trim_start();
    while !rest.is_empty() {
        if rest
            .get(..4)
            .is_some_and(|w| w.eq_ignore_ascii_case("none"))
        {
            return Err(bad(format!(
                "axis {count} is 'none' (non-spatial); precast needs 3 spatial axes"
            )));
        }
        let Some(after_open) = rest.strip_prefix('(') else {
            return Err(bad("expected '(x,y,z)' vectors".to_string()));
        };
        let Some(close) = after_open.find(')') else {
            return Err(bad("a '(' has no matching ')'".to_string()));
        };
        let inner = &after_open[..close];
        let mut sum = 0.0f64;
        let mut n = 0usize;
        for c in inner.split(',') {
            let c = c.trim();
            let v = c
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| bad(format!("'{c}' is not a finite number")))?;
            sum += v * v;
            n += 1;
        }
        match components {
            Some(m) if m != n => {
                return Err(bad(format!(
                    "vector ({inner}) has {n} components, expected {m}"
                )))
            }
            _ => components = Some(n),
        }
        let len = sum.sqrt();
        if !(len.is_finite() && len > 0.0) {
            return Err(bad(format!(
                "axis {count} vector ({inner}) has length {len}, not a finite spacing > 0"
            )));
        }
        if count < 3 {
            out[count] = len;
        }
        count += 1;
        rest = after_open[close + 1..].trim_start();
    }
    if count == 3 {
        Ok(out)
    } else {
        Err(bad(format!(
            "expected 3 vectors (dimension: 3), found {count}"
        )))
    }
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

/// Reads gzip-compressed voxels from `path`: the stream starts at byte
/// `start`; `skip` decompressed bytes are dropped before the voxels, which
/// must then be exactly as many as `dims` and `scalar` say.
fn read_gzip(
    path: &Path,
    start: u64,
    skip: u64,
    dims: [u32; 3],
    scalar: ScalarType,
    endian: Endian,
    spacing: [f64; 3],
) -> Result<FileVolume, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let voxels = checked_voxel_count(dims).map_err(|e| in_file(path, e))?;
    // Cannot overflow: voxels <= 2^31 and the element size is small.
    let data_bytes = voxels * scalar.size_bytes();
    let mut file = File::open(path).map_err(io_err(path))?;
    file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
    let mut decoder = MultiGzDecoder::new(BufReader::new(file));
    let skipped =
        io::copy(&mut (&mut decoder).take(skip), &mut io::sink()).map_err(gzip_err(path))?;
    if skipped < skip {
        return Err(fmt(format!(
            "gzip data ends after {skipped} bytes, before the byte skip of {skip} bytes"
        )));
    }
    let bytes = read_at_most(&mut decoder, data_bytes + 1).map_err(gzip_err(path))?;
    check_decoded_len(path, bytes.len(), dims, scalar, "gzip data")?;
    FileVolume::new(
        path,
        dims,
        spacing,
        decode(&bytes, scalar, endian),
        (1.0, 0.0),
    )
}

/// Reads at most `limit` bytes from `reader` (through [`Read::take`]);
/// callers pass one byte more than they expect, so that a stream longer
/// than expected is detected without reading it all. The buffer grows with
/// what actually arrives, never beyond `limit`, so a short or bogus stream
/// allocates little and a gzip bomb no more than the cap.
pub(crate) fn read_at_most(reader: impl Read, limit: u64) -> io::Result<Vec<u8>> {
    let mut reader = reader.take(limit);
    let mut out: Vec<u8> = Vec::new();
    let mut filled = 0usize;
    loop {
        if filled == out.len() {
            let room = limit - filled as u64;
            if room == 0 {
                break;
            }
            let grow = usize::try_from(room)
                .unwrap_or(usize::MAX)
                .min(out.len().max(1 << 16));
            out.reserve_exact(grow);
            out.resize(filled + grow, 0);
        }
        match reader.read(&mut out[filled..]) {
            Ok(0) => break,
            Ok(n) => filled += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    out.truncate(filled);
    Ok(out)
}

/// Checks that `got` decoded bytes (read with [`read_at_most`]) are exactly
/// the voxel bytes of `dims` x `scalar`; `what` names the stream.
pub(crate) fn check_decoded_len(
    path: &Path,
    got: usize,
    dims: [u32; 3],
    scalar: ScalarType,
    what: &str,
) -> Result<(), VolumeError> {
    let voxels: u64 = dims.iter().map(|&d| u64::from(d)).product();
    let expected = voxels.saturating_mul(scalar.size_bytes());
    let got = got as u64;
    if got == expected {
        return Ok(());
    }
    let describe = format!(
        "{voxels} voxels ({}x{}x{}) of {} bytes = {expected} bytes",
        dims[0],
        dims[1],
        dims[2],
        scalar.size_bytes()
    );
    let msg = if got < expected {
        format!("{what} is truncated: expected {describe}, but it decompresses to {got} bytes")
    } else {
        format!(
            "{what} is longer than expected: expected {describe}, \
             but it decompresses to more than {expected} bytes"
        )
    };
    Err(VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    })
}

/// Maps an error from a gzip decoder reading `path`: a corrupt or truncated
/// stream becomes a [`VolumeError::Format`] saying so, anything else (a
/// failing disk...) stays a [`VolumeError::Io`].
pub(crate) fn gzip_err(path: &Path) -> impl FnOnce(io::Error) -> VolumeError + '_ {
    move |cause| match cause.kind() {
        io::ErrorKind::InvalidInput | io::ErrorKind::InvalidData | io::ErrorKind::UnexpectedEof => {
            VolumeError::Format {
                path: path.to_path_buf(),
                msg: format!("gzip stream is corrupt or truncated ({cause})"),
            }
        }
        _ => VolumeError::Io {
            path: path.to_path_buf(),
            cause,
        },
    }
}

/// First 60 characters of `s`, for error messages.
fn shorten(s: &str) -> String {
    match s.char_indices().nth(60) {
        Some((i, _)) => format!("{}...", &s[..i]),
        None => s.to_string(),
    }
}

/// Writes `vol` as NRRD (`NRRD0004`), little endian, `uint8` if
/// `vol.bits == 8` else `uint16`, with `spacings` (written exactly), and
/// the voxels `raw` or, if `gzip`, gzip-compressed.
///
/// For `NAME.nhdr` (any case) a detached header is written to `path` and the
/// data to `NAME.raw` (`NAME.raw.gz` if `gzip`) beside it; for any other
/// name (normally `NAME.nrrd`) the data is attached after the header.
pub fn write(path: &Path, vol: &Volume, gzip: bool) -> Result<(), VolumeError> {
    write_samples(path, &FileVolume::from_volume(path, vol), gzip)
}

/// Writes the stored values of `vol` (any type) as NRRD. A non-identity
/// rescale is refused rather than lost (plain NRRD has no field for it).
pub fn write_samples(path: &Path, vol: &FileVolume, gzip: bool) -> Result<(), VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    if vol.rescale != (1.0, 0.0) {
        return Err(fmt("NRRD cannot record a value rescale".to_string()));
    }
    let scalar = vol.samples.scalar();
    let detached = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("nhdr"));
    let data_path = path.with_extension(if gzip { "raw.gz" } else { "raw" });
    let [nx, ny, nz] = vol.dims;
    let [sx, sy, sz] = vol.spacing;
    // `{}` on f64 prints the shortest text that parses back to the same
    // value, so spacing round-trips exactly.
    let mut header = format!(
        "NRRD0004\n\
         # Complete NRRD file format specification at:\n\
         # http://teem.sourceforge.net/nrrd/format.html\n\
         type: {}\n\
         dimension: 3\n\
         sizes: {nx} {ny} {nz}\n\
         spacings: {sx} {sy} {sz}\n",
        nrrd_name(scalar)
    );
    if scalar.size_bytes() > 1 {
        header.push_str("endian: little\n");
    }
    header.push_str(if gzip {
        "encoding: gzip\n"
    } else {
        "encoding: raw\n"
    });
    let data = encode(&vol.samples, Endian::Little);
    if detached {
        let name =
            match data_path.file_name().and_then(|n| n.to_str()) {
                Some(n) if n.trim() == n && !n.contains(['\n', '\r', '%']) => n.to_string(),
                _ => return Err(fmt(
                    "data file name must be UTF-8 without '%', line breaks or surrounding spaces"
                        .to_string(),
                )),
            };
        header.push_str(&format!("data file: {name}\n"));
        write_file(&data_path, &[], &data, gzip)?;
        write_file(path, header.as_bytes(), &[], false)
    } else {
        // The blank line ends the header; the data follows at once.
        header.push('\n');
        write_file(path, header.as_bytes(), &data, gzip)
    }
}

/// Writes `prefix` then `data` (gzip-compressed if `gzip`) to `path`.
fn write_file(path: &Path, prefix: &[u8], data: &[u8], gzip: bool) -> Result<(), VolumeError> {
    let file = File::create(path).map_err(io_err(path))?;
    let mut out = BufWriter::new(file);
    out.write_all(prefix).map_err(io_err(path))?;
    if gzip {
        let mut encoder = GzEncoder::new(&mut out, Compression::default());
        encoder.write_all(data).map_err(io_err(path))?;
        encoder.finish().map_err(io_err(path))?;
    } else {
        out.write_all(data).map_err(io_err(path))?;
    }
    out.flush().map_err(io_err(path))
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
        for n in ["char", "double", "uint32", "block", ""] {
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
