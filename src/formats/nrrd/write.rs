//! NRRD writing: an attached header and raw or gzip data.

use super::*;

/// Writes `vol` as NRRD (`NRRD0004`), little endian, `uint8` if
/// `vol.bits == 8` else `uint16`, with the orientation and spacing as
/// `space: right-anterior-superior`, `space directions` and `space origin`
/// (axis-aligned spacing reads back exactly), and the voxels `raw` or, if
/// `gzip`, gzip-compressed.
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
    // `{}` on f64 prints the shortest text that parses back to the same
    // value; `+ 0.0` writes -0 as 0.
    let v3 = |v: glam::DVec3| format!("({},{},{})", v.x + 0.0, v.y + 0.0, v.z + 0.0);
    let o = &vol.orientation;
    let directions = [0, 1, 2].map(|a| v3(o.axes.col(a) * vol.spacing[a]));
    let mut header = format!(
        "NRRD0004\n\
         # Complete NRRD file format specification at:\n\
         # http://teem.sourceforge.net/nrrd/format.html\n\
         type: {}\n\
         dimension: 3\n\
         sizes: {nx} {ny} {nz}\n\
         space: right-anterior-superior\n\
         space directions: {} {} {}\n\
         space origin: {}\n",
        nrrd_name(scalar),
        directions[0],
        directions[1],
        directions[2],
        v3(o.origin),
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
pub(super) fn write_file(
    path: &Path,
    prefix: &[u8],
    data: &[u8],
    gzip: bool,
) -> Result<(), VolumeError> {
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
