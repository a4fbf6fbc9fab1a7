//! NRRD header parsing: the magic, `field: value` lines, the fields
//! precast interprets and their values.

use super::*;
use glam::DVec3;

/// Reads the magic and the header lines up to the blank line (or the end of
/// a detached header).
pub(super) fn read_header(path: &Path) -> Result<RawHeader, VolumeError> {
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
    let mut lines = HeaderLines::open(path, MAX_HEADER_BYTES)?;
    let mut values: [Option<String>; FIELDS.len()] = Default::default();
    loop {
        if !lines.advance(path)? {
            if lines.number == 1 {
                return Err(fmt(
                    "empty file: bad magic (expected NRRD0001 to NRRD0005)".to_string()
                ));
            }
            if lines.at_cap() {
                return Err(fmt(too_long()));
            }
            // End of a header with no blank line: fine for a detached
            // header, checked by the caller for attached data.
            return Ok(RawHeader {
                values,
                header_len: lines.len,
                blank_line: false,
            });
        }
        let (number, header_len) = (lines.number, lines.len);
        let line = lines.line();
        let body = line.strip_suffix(b"\n").unwrap_or(line);
        let body = body.strip_suffix(b"\r").unwrap_or(body);
        if number == 1 {
            check_magic(body).map_err(fmt)?;
        }
        if lines.cut_short() {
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
        let text = lines.text(body).map_err(fmt)?;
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
pub(super) fn check_magic(line: &[u8]) -> Result<(), String> {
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
pub(super) enum Line<'a> {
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
pub(super) fn split_line(text: &str) -> Line<'_> {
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
pub(super) fn canonical_field(name: &str) -> String {
    let name = name.trim().to_ascii_lowercase();
    match name.as_str() {
        "datafile" => "data file".to_string(),
        "lineskip" => "line skip".to_string(),
        "byteskip" => "byte skip".to_string(),
        _ => name,
    }
}

/// The supported NRRD type names (case and inner spacing ignored).
pub(super) fn scalar_from_nrrd(name: &str) -> Option<ScalarType> {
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
        "int" | "signed int" | "int32" | "int32_t" => Some(ScalarType::I32),
        "uint" | "unsigned int" | "uint32" | "uint32_t" => Some(ScalarType::U32),
        "double" => Some(ScalarType::F64),
        _ => None,
    }
}

/// The NRRD name we write for a scalar type.
pub(super) fn nrrd_name(scalar: ScalarType) -> &'static str {
    match scalar {
        ScalarType::U8 => "uint8",
        ScalarType::I8 => "int8",
        ScalarType::U16 => "uint16",
        ScalarType::I16 => "int16",
        ScalarType::F32 => "float",
        ScalarType::I32 => "int32",
        ScalarType::U32 => "uint32",
        ScalarType::F64 => "double",
    }
}

/// Parses exactly three whitespace-separated values of `field`.
pub(super) fn parse_three<T: Copy + Default>(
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
pub(super) fn parse_directions(text: &str, space_dim: Option<usize>) -> Result<[f64; 3], String> {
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

/// The three `space directions` vectors when each has three components
/// (a 3-D space), `None` otherwise; `text` has passed [`parse_directions`].
pub(super) fn direction_vectors(text: &str) -> Option<[DVec3; 3]> {
    let mut out = Vec::new();
    for part in text.split(')') {
        let inner = part.trim().strip_prefix('(')?;
        let v: Vec<f64> = inner
            .split(',')
            .map(|c| c.trim().parse::<f64>().ok())
            .collect::<Option<_>>()?;
        out.push(DVec3::new(*v.first()?, *v.get(1)?, *v.get(2)?));
        if v.len() != 3 {
            return None;
        }
        if out.len() == 3 {
            break;
        }
    }
    <[DVec3; 3]>::try_from(out).ok()
}

/// The `space origin` vector `(x,y,z)`.
pub(super) fn parse_origin(text: &str) -> Result<DVec3, String> {
    let bad = || {
        format!(
            "space origin: {}: expected one (x,y,z) vector of finite numbers",
            shorten(text)
        )
    };
    let inner = text
        .trim()
        .strip_prefix('(')
        .and_then(|t| t.strip_suffix(')'))
        .ok_or_else(bad)?;
    let v: Vec<f64> = inner
        .split(',')
        .map(|c| c.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()
        .ok_or_else(bad)?;
    match v[..] {
        [x, y, z] => Ok(DVec3::new(x, y, z)),
        _ => Err(bad()),
    }
}

/// The map from a NRRD `space`'s coordinates to RAS: `None` for a space
/// precast does not know. The anatomical spaces negate the axes that point
/// the other way; `scanner-xyz` and `3D-right-handed` are taken as RAS
/// (they have no anatomical labels, and RAS is the right-handed frame
/// precast renders in), `3D-left-handed` as RAS with z reversed (so it
/// stays a reflection of a right-handed frame, as written). The `-time`
/// variants are the same spaces with a time axis, which a volume lacks.
pub(super) fn space_to_ras(space: &str) -> Option<DVec3> {
    let s = space.trim().to_ascii_lowercase();
    let s = s.strip_suffix("-time").unwrap_or(&s);
    Some(match s {
        "right-anterior-superior" | "ras" | "scanner-xyz" | "3d-right-handed" => DVec3::ONE,
        "left-anterior-superior" | "las" => DVec3::new(-1.0, 1.0, 1.0),
        "left-posterior-superior" | "lps" => DVec3::new(-1.0, -1.0, 1.0),
        "3d-left-handed" => DVec3::new(1.0, 1.0, -1.0),
        _ => return None,
    })
}
