//! MetaImage (`.mhd` / `.mha`) reader and writer.
//!
//! MetaImage is the text-header format of ITK's MetaIO library, documented
//! at the ITK wiki page "MetaIO/Documentation" (Kitware). A header is a list
//! of `Key = Value` lines; keys are case-sensitive; `ElementDataFile` must
//! be the last key, and its value is either the name of the data file
//! (relative to the header's folder) or `LOCAL`, meaning the binary data
//! follows the header in the same file (the usual `.mha` layout).
//!
//! Only what `precast` needs is implemented: `NDims = 3`, `DimSize`,
//! `ElementSpacing` (or `ElementSize` when spacing is absent; default
//! `1 1 1`), `ElementType` `MET_UCHAR` / `MET_CHAR` / `MET_USHORT` /
//! `MET_SHORT` / `MET_FLOAT`, `ElementByteOrderMSB` /
//! `BinaryDataByteOrderMSB`, `BinaryData = True`, `CompressedData` (zlib,
//! as MetaIO writes it; `CompressedDataSize` is not needed since the
//! stream is decoded to exactly the voxel bytes), `HeaderSize` (bytes to
//! skip before the data; `-1` means "the data is the last bytes of the
//! file", not allowed with compression), and one
//! `ElementDataFile`, and the orientation (`TransformMatrix`, `Offset`,
//! `AnatomicalOrientation`; see `orientation`). Everything else is either
//! ignored (comments...) or refused with a message saying what is not
//! supported. Unknown keys are ignored, as MetaIO does.
//!
//! The header is read line by line through a reader capped at
//! [`MAX_HEADER_BYTES`], and every size in it is validated (with
//! [`crate::volume::checked_voxel_count`]) before the data is read, so a
//! hostile header cannot make us allocate more than the data file holds.

use std::fs::File;
use std::io::{BufReader, Seek, SeekFrom, Write};

use flate2::read::ZlibDecoder;
use flate2::write::ZlibEncoder;
use flate2::Compression;
use std::path::{Path, PathBuf};

use super::body::{Data, Layout};
use super::raw::DataOffset;
use super::{encode, io_err, shorten, Endian, FileVolume, HeaderLines, Region, ScalarType};
use crate::orientation::Orientation;
use crate::volume::{Volume, VolumeError};
use glam::DVec3;

/// The largest header we parse. Real headers are a few hundred bytes; the
/// cap bounds memory use when a `.mha` has no `ElementDataFile` line or a
/// file is not a MetaImage at all.
pub const MAX_HEADER_BYTES: u64 = 1 << 20;

/// The longest header value we accept (bounds error messages, which quote
/// values).
const MAX_VALUE_BYTES: usize = 4096;

/// The header keys we interpret, in the order we validate them.
const KEYS: [&str; 21] = [
    "ObjectType",
    "NDims",
    "DimSize",
    "ElementSpacing",
    "ElementSize",
    "ElementType",
    "ElementByteOrderMSB",
    "BinaryDataByteOrderMSB",
    "BinaryData",
    "CompressedData",
    "CompressedDataSize",
    "HeaderSize",
    "ElementNumberOfChannels",
    "TransformMatrix",
    "Rotation",
    "Orientation",
    "Offset",
    "Position",
    "Origin",
    "CenterOfRotation",
    "AnatomicalOrientation",
];

/// Raw header values of the keys in [`KEYS`], plus `ElementDataFile` and the
/// byte length of the header text (where `LOCAL` data starts).
struct RawHeader {
    values: [Option<String>; KEYS.len()],
    data_file: String,
    header_len: u64,
}

impl RawHeader {
    fn get(&self, key: &str) -> Option<&str> {
        let i = KEYS.iter().position(|k| *k == key)?;
        self.values[i].as_deref()
    }
}

/// Reads a MetaImage volume (`.mhd` with a separate data file, or `.mha`
/// with `ElementDataFile = LOCAL`).
///
/// Errors name the file at fault: the header for [`VolumeError::Format`]
/// problems in it (malformed line, non-UTF-8 bytes, unsupported feature,
/// invalid dims or spacing...), the data file for problems with the data
/// (missing, wrong length).
pub fn read(path: &Path) -> Result<Volume, VolumeError> {
    load(path)?.to_volume(None, None)
}

/// Like [`read`], without converting the values (any [`ScalarType`]).
pub fn load(path: &Path) -> Result<FileVolume, VolumeError> {
    load_region(path, None)
}

/// Like [`load`], only the voxels of `region`: read row by row from
/// uncompressed data (the whole file may then exceed
/// [`Volume::MAX_VOXELS`]), decompressed whole and cropped otherwise.
pub fn load_region(path: &Path, region: Option<&Region>) -> Result<FileVolume, VolumeError> {
    parse(path)?.load_region(path, region, |l, offset| {
        let DataOffset::At(start) = *offset else {
            return Err(VolumeError::Format {
                path: path.to_path_buf(),
                msg: "HeaderSize = -1 cannot locate compressed data (the stream length is unknown)"
                    .into(),
            });
        };
        read_zlib(l, start)
    })
}

/// What a MetaImage header says: the grid, the element type and where the
/// voxels are; compressed (zlib) ones at the offset `HeaderSize` gives.
type Parsed = Layout<DataOffset>;

/// Parses and checks the header of `path` (its [`Layout::probe`] is
/// [`super::probe_path`]'s).
pub(super) fn parse(path: &Path) -> Result<Parsed, VolumeError> {
    let header = read_header(path)?;
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };

    if let Some(t) = header.get("ObjectType") {
        if t != "Image" {
            return Err(fmt(format!(
                "ObjectType = {t}: only Image objects are supported"
            )));
        }
    }
    let ndims = header
        .get("NDims")
        .ok_or_else(|| fmt("missing NDims (must be 3)".into()))?;
    if ndims != "3" {
        return Err(fmt(format!(
            "NDims = {ndims}: only 3-D volumes (NDims = 3) are supported"
        )));
    }

    let dim_text = header
        .get("DimSize")
        .ok_or_else(|| fmt("missing DimSize".into()))?;
    let dims: [u32; 3] = parse_three(dim_text, "DimSize", |s| {
        s.parse::<u32>()
            .ok()
            .filter(|&d| d > 0)
            .ok_or_else(|| format!("'{s}' is not a whole number in 1..={}", u32::MAX))
    })
    .map_err(fmt)?;

    let (spacing_key, spacing_text) =
        match (header.get("ElementSpacing"), header.get("ElementSize")) {
            (Some(s), _) => ("ElementSpacing", s),
            (None, Some(s)) => ("ElementSize", s),
            (None, None) => ("ElementSpacing", "1 1 1"),
        };
    let spacing: [f64; 3] = parse_three(spacing_text, spacing_key, |s| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| format!("'{s}' is not a finite number > 0"))
    })
    .map_err(fmt)?;

    let type_name = header
        .get("ElementType")
        .ok_or_else(|| fmt("missing ElementType".into()))?;
    let scalar = scalar_from_met(type_name).ok_or_else(|| {
        fmt(format!(
            "unsupported element type {type_name} (supported: MET_UCHAR, MET_CHAR, \
             MET_USHORT, MET_SHORT, MET_INT, MET_UINT, MET_FLOAT, MET_DOUBLE)"
        ))
    })?;

    let msb = |key: &str| -> Result<Option<bool>, VolumeError> {
        header
            .get(key)
            .map(|v| parse_bool(v).ok_or_else(|| fmt(format!("{key} = {v} is not True or False"))))
            .transpose()
    };
    let endian = match (msb("ElementByteOrderMSB")?, msb("BinaryDataByteOrderMSB")?) {
        (Some(a), Some(b)) if a != b => {
            return Err(fmt(
                "ElementByteOrderMSB and BinaryDataByteOrderMSB disagree".into(),
            ))
        }
        (Some(true), _) | (_, Some(true)) => Endian::Big,
        _ => Endian::Little,
    };
    if msb("BinaryData")? == Some(false) {
        return Err(fmt(
            "ASCII MetaImage data (BinaryData = False) is not supported".into(),
        ));
    }
    let compressed = msb("CompressedData")? == Some(true);
    if let Some(v) = header.get("CompressedDataSize") {
        if v.parse::<u64>().is_err() {
            return Err(fmt(format!("CompressedDataSize = {v} is not a byte count")));
        }
    }
    if let Some(c) = header.get("ElementNumberOfChannels") {
        if c != "1" {
            return Err(fmt(format!(
                "ElementNumberOfChannels = {c}: only single-channel volumes are supported"
            )));
        }
    }
    let skip = match header.get("HeaderSize") {
        None => DataOffset::At(0),
        Some("-1") => DataOffset::FromEnd,
        Some(v) => DataOffset::At(v.parse::<u64>().map_err(|_| {
            fmt(format!(
                "HeaderSize = {v} is not a byte count (a whole number >= 0, or -1)"
            ))
        })?),
    };

    let data_file = header.data_file.as_str();
    let (data_path, offset) = if data_file == "LOCAL" {
        let offset = match skip {
            DataOffset::At(n) => DataOffset::At(header.header_len.saturating_add(n)),
            DataOffset::FromEnd => DataOffset::FromEnd,
        };
        (path.to_path_buf(), offset)
    } else if data_file == "LIST" || data_file.contains('%') {
        return Err(fmt(format!(
            "ElementDataFile = {data_file}: multi-file (LIST or pattern) data is not supported"
        )));
    } else {
        let dir = path.parent().unwrap_or_else(|| Path::new(""));
        (dir.join(data_file), skip)
    };
    let orientation = orientation(&header).map_err(fmt)?;
    Ok(Parsed {
        dims,
        spacing,
        scalar,
        endian,
        data_path,
        orientation,
        data: if compressed {
            Data::Compressed(offset)
        } else {
            Data::Raw(offset)
        },
    })
}

/// The orientation of a header: MetaIO's `TransformMatrix` (or its
/// synonyms `Rotation`, `Orientation`), nine numbers whose consecutive
/// triples are the LPS directions of the index axes (as ITK's MetaImageIO
/// reads them), and `Offset` (or `Position`, `Origin`), the LPS position of
/// voxel 0. Without a matrix, `AnatomicalOrientation` gives the axes in
/// ITK's letters (each names the side an axis runs *from*: `RAI` is LPS).
/// `CenterOfRotation` does not move an image (ITK ignores it for images
/// too) and is only checked to be three numbers.
fn orientation(header: &RawHeader) -> Result<Orientation, String> {
    let first = |keys: &[&'static str]| keys.iter().find_map(|k| header.get(k).map(|v| (*k, v)));
    let numbers = |key: &str, text: &str, n: usize| -> Result<Vec<f64>, String> {
        let v: Vec<f64> = text
            .split_whitespace()
            .map(|t| t.parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<_>>()
            .ok_or_else(|| format!("{key} = {}: not finite numbers", shorten(text)))?;
        if v.len() != n {
            return Err(format!(
                "{key} = {}: expected {n} numbers, found {}",
                shorten(text),
                v.len()
            ));
        }
        Ok(v)
    };
    let origin = match first(&["Offset", "Position", "Origin"]) {
        Some((k, text)) => {
            let v = numbers(k, text, 3)?;
            DVec3::new(v[0], v[1], v[2])
        }
        None => DVec3::ZERO,
    };
    if let Some(text) = header.get("CenterOfRotation") {
        numbers("CenterOfRotation", text, 3)?;
    }
    let axes = match first(&["TransformMatrix", "Rotation", "Orientation"]) {
        Some((k, text)) => {
            let m = numbers(k, text, 9)?;
            let axes = [0, 1, 2].map(|a| DVec3::new(m[3 * a], m[3 * a + 1], m[3 * a + 2]));
            return Orientation::from_lps(axes, origin).map_err(|e| format!("{k}: {e}"));
        }
        None => match header.get("AnatomicalOrientation") {
            Some(code) if code != "?" && !code.starts_with("??") => from_itk_code(code)?,
            _ => [DVec3::X, DVec3::Y, DVec3::Z],
        },
    };
    Orientation::from_lps(axes, origin)
}

/// The LPS axis directions of an ITK orientation code: three letters, one
/// per index axis, each the side it runs from (R: towards L, +x in LPS).
fn from_itk_code(code: &str) -> Result<[DVec3; 3], String> {
    let bad = || {
        format!(
            "AnatomicalOrientation = {}: expected three letters from R/L, A/P, S/I, one of each pair",
            shorten(code)
        )
    };
    let letters: Vec<char> = code.chars().map(|c| c.to_ascii_uppercase()).collect();
    if letters.len() != 3 {
        return Err(bad());
    }
    let mut axes = [DVec3::ZERO; 3];
    for (a, c) in letters.iter().enumerate() {
        axes[a] = match c {
            'R' => DVec3::X,
            'L' => -DVec3::X,
            'A' => DVec3::Y,
            'P' => -DVec3::Y,
            'I' => DVec3::Z,
            'S' => -DVec3::Z,
            _ => return Err(bad()),
        };
    }
    if axes[0].cross(axes[1]).dot(axes[2]) == 0.0 {
        return Err(bad());
    }
    Ok(axes)
}

/// Reads zlib-compressed voxels (MetaIO's `CompressedData = True`) starting
/// at byte `start` of the data file; the stream must decode to exactly the
/// voxel bytes. Memory is bounded by the voxel bytes, whatever the stream
/// claims.
fn read_zlib(l: &Parsed, start: u64) -> Result<FileVolume, VolumeError> {
    let path = l.data_path.as_path();
    let mut file = File::open(path).map_err(io_err(path))?;
    let len = file.metadata().map_err(io_err(path))?.len();
    if start >= len {
        return Err(VolumeError::Format {
            path: path.to_path_buf(),
            msg: format!(
                "compressed data would start at byte {start}, but the file has {len} bytes"
            ),
        });
    }
    file.seek(SeekFrom::Start(start)).map_err(io_err(path))?;
    l.read_stream(ZlibDecoder::new(BufReader::new(file)), "zlib")
}

/// Reads header lines up to and including `ElementDataFile`.
fn read_header(path: &Path) -> Result<RawHeader, VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    let too_long = || {
        format!(
            "no ElementDataFile in the first {MAX_HEADER_BYTES} bytes \
             (header too long, or not a MetaImage file)"
        )
    };
    let mut lines = HeaderLines::open(path, MAX_HEADER_BYTES)?;
    let mut values: [Option<String>; KEYS.len()] = Default::default();
    loop {
        if !lines.advance(path)? {
            let msg = if lines.at_cap() {
                too_long()
            } else {
                "missing ElementDataFile (it must be the last header field)".to_string()
            };
            return Err(fmt(msg));
        }
        if lines.cut_short() {
            // The cap cut this line short: the header is too long.
            return Err(fmt(too_long()));
        }
        let (number, header_len) = (lines.number, lines.len);
        let text = lines.text(lines.line()).map_err(fmt)?;
        let text = text.trim_start_matches('\u{feff}').trim();
        if text.is_empty() {
            continue;
        }
        let Some((key, value)) = text.split_once('=') else {
            return Err(fmt(format!(
                "header line {number} is not 'Key = Value': {:?}",
                shorten(text)
            )));
        };
        let (key, value) = (key.trim(), value.trim());
        if value.len() > MAX_VALUE_BYTES {
            return Err(fmt(format!(
                "header line {number}: the value of {} is longer than {MAX_VALUE_BYTES} bytes",
                shorten(key)
            )));
        }
        if key == "ElementDataFile" {
            if value.is_empty() {
                return Err(fmt("ElementDataFile is empty".into()));
            }
            return Ok(RawHeader {
                values,
                data_file: value.to_string(),
                header_len,
            });
        }
        if let Some(i) = KEYS.iter().position(|k| *k == key) {
            if values[i].is_some() {
                return Err(fmt(format!("header line {number}: duplicate key {key}")));
            }
            values[i] = Some(value.to_string());
        }
    }
}

/// Parses exactly three whitespace-separated values of `key`.
fn parse_three<T: Copy + Default>(
    text: &str,
    key: &str,
    parse: impl Fn(&str) -> Result<T, String>,
) -> Result<[T; 3], String> {
    let mut out = [T::default(); 3];
    let mut count = 0;
    for token in text.split_whitespace() {
        if count < 3 {
            out[count] = parse(token).map_err(|e| format!("{key} = {text}: {e}"))?;
        }
        count += 1;
    }
    if count != 3 {
        return Err(format!(
            "{key} = {text}: expected 3 values (NDims = 3), found {count}"
        ));
    }
    Ok(out)
}

/// MetaImage booleans: `True` / `False` (any case) or `1` / `0`.
fn parse_bool(v: &str) -> Option<bool> {
    if v.eq_ignore_ascii_case("true") || v == "1" {
        Some(true)
    } else if v.eq_ignore_ascii_case("false") || v == "0" {
        Some(false)
    } else {
        None
    }
}

/// The supported MetaImage element types.
fn scalar_from_met(name: &str) -> Option<ScalarType> {
    match name {
        "MET_UCHAR" => Some(ScalarType::U8),
        "MET_CHAR" => Some(ScalarType::I8),
        "MET_USHORT" => Some(ScalarType::U16),
        "MET_SHORT" => Some(ScalarType::I16),
        "MET_FLOAT" => Some(ScalarType::F32),
        "MET_INT" => Some(ScalarType::I32),
        "MET_UINT" => Some(ScalarType::U32),
        "MET_DOUBLE" => Some(ScalarType::F64),
        _ => None,
    }
}

/// The ITK letters of an orientation (the side each axis runs from: the
/// opposite of [`Orientation::code`]'s letter).
fn itk_code(o: &Orientation) -> String {
    o.code().chars().map(crate::orientation::opposite).collect()
}

/// The MetaImage name of a scalar type.
fn met_name(scalar: ScalarType) -> &'static str {
    match scalar {
        ScalarType::U8 => "MET_UCHAR",
        ScalarType::I8 => "MET_CHAR",
        ScalarType::U16 => "MET_USHORT",
        ScalarType::I16 => "MET_SHORT",
        ScalarType::F32 => "MET_FLOAT",
        ScalarType::I32 => "MET_INT",
        ScalarType::U32 => "MET_UINT",
        ScalarType::F64 => "MET_DOUBLE",
    }
}

/// Writes `vol` as MetaImage, little endian, 8-bit (`MET_UCHAR`) if
/// `vol.bits == 8` else 16-bit (`MET_USHORT`), uncompressed.
///
/// For `NAME.mha` a single file with `ElementDataFile = LOCAL` is written;
/// otherwise (normally `NAME.mhd`) the header goes to `path` and the data to
/// `NAME.raw` beside it.
pub fn write(path: &Path, vol: &Volume) -> Result<(), VolumeError> {
    write_samples(path, &FileVolume::from_volume(path, vol), false)
}

/// Writes the stored values of `vol` (any type) as MetaImage, zlib
/// compressed if `compress`. MetaImage has no rescale key, so a
/// non-identity rescale is refused rather than lost.
pub fn write_samples(path: &Path, vol: &FileVolume, compress: bool) -> Result<(), VolumeError> {
    let fmt = |msg: String| VolumeError::Format {
        path: path.to_path_buf(),
        msg,
    };
    if vol.rescale != (1.0, 0.0) {
        return Err(fmt("MetaImage cannot record a value rescale".into()));
    }
    let scalar = vol.samples.scalar();
    let local = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mha"));
    let data_path: PathBuf = path.with_extension("raw");
    let data_name =
        if local {
            "LOCAL".to_string()
        } else {
            if data_path == path {
                return Err(fmt(
                    "the header path must not end in .raw (the data goes to NAME.raw)".into(),
                ));
            }
            match data_path.file_name().and_then(|n| n.to_str()) {
                Some(n) if n.trim() == n && !n.contains(['\n', '\r', '%']) => n.to_string(),
                _ => return Err(fmt(
                    "data file name must be UTF-8 without '%', line breaks or surrounding spaces"
                        .into(),
                )),
            }
        };
    let [nx, ny, nz] = vol.dims;
    let [sx, sy, sz] = vol.spacing;
    let (axes, origin) = vol.orientation.to_lps();
    // `+ 0.0` writes -0 as 0.
    let [m0, m1, m2, m3, m4, m5, m6, m7, m8] = axes.to_cols_array().map(|x| x + 0.0);
    let [ox, oy, oz] = origin.to_array().map(|x| x + 0.0);
    // `{}` on f64 prints the shortest text that parses back to the same
    // value, so spacing round-trips exactly.
    let header = format!(
        "ObjectType = Image\n\
         NDims = 3\n\
         TransformMatrix = {m0} {m1} {m2} {m3} {m4} {m5} {m6} {m7} {m8}\n\
         Offset = {ox} {oy} {oz}\n\
         AnatomicalOrientation = {}\n\
         DimSize = {nx} {ny} {nz}\n\
         ElementSpacing = {sx} {sy} {sz}\n\
         ElementType = {}\n\
         ElementByteOrderMSB = False\n\
         BinaryData = True\n\
         CompressedData = {}\n\
         ElementDataFile = {data_name}\n",
        itk_code(&vol.orientation),
        met_name(scalar),
        if compress { "True" } else { "False" }
    );
    let mut data = encode(&vol.samples, Endian::Little);
    if compress {
        let mut z = ZlibEncoder::new(Vec::new(), Compression::default());
        z.write_all(&data).map_err(io_err(path))?;
        data = z.finish().map_err(io_err(path))?;
    }
    if local {
        let mut bytes = header.into_bytes();
        bytes.extend_from_slice(&data);
        std::fs::write(path, bytes).map_err(io_err(path))
    } else {
        std::fs::write(&data_path, data).map_err(io_err(&data_path))?;
        std::fs::write(path, header).map_err(io_err(path))
    }
}
