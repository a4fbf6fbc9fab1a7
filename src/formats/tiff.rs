//! TIFF stacks (microscopy, micro-CT): one multi-page file (`.tif`,
//! `.tiff`), each page a slice, or a folder of single-page files, slices in
//! file-name order (zero-padded names sort as numbered). Decoded by the
//! `tiff` crate (uncompressed, PackBits, LZW, Deflate and JPEG pages).
//!
//! Every page must be grayscale (one sample per pixel) of one size and one
//! element type: u8, i8, u16, i16, u32, i32, f32 or f64. A colour or
//! palette page, a page of another size or type than the first, or a
//! 64-bit integer page is refused naming the file and the page. The
//! `tiff` crate's default limits (256 MiB per decoded page) bound what a
//! small file can make it allocate, and the stack is checked against
//! [`crate::volume::Volume::MAX_VOXELS`] page by page.
//!
//! TIFF states no voxel depth (and its resolution tags rarely a usable
//! one): spacing is 1 x 1 x 1 and the axes are RAS, as for raw files.

use std::fs::File;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use tiff::decoder::{Decoder, DecodingResult};
use tiff::ColorType;

use super::{in_file, io_err, FileVolume, Samples};
use crate::volume::{checked_voxel_count, VolumeError};

/// True when `path`'s name ends in `.tif` or `.tiff` (any case).
pub fn is_tiff_name(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("tif") || e.eq_ignore_ascii_case("tiff"))
}

/// Reads a multi-page TIFF file: its pages are the slices.
pub fn load(path: &Path) -> Result<FileVolume, VolumeError> {
    let mut stack = Stack::new(path);
    stack.read_file(path, true)?;
    stack.finish()
}

/// Reads folder `dir`'s single-page TIFF `files` (in the order given) as
/// slices.
pub fn load_folder(dir: &Path, files: &[PathBuf]) -> Result<FileVolume, VolumeError> {
    let mut stack = Stack::new(dir);
    for f in files {
        stack.read_file(f, false)?;
    }
    stack.finish()
}

/// Pages read so far.
struct Stack {
    label: PathBuf,
    /// Width and height, the element type's name, and the file of the
    /// first page.
    first: Option<(u32, u32, &'static str, PathBuf)>,
    pages: u32,
    samples: Option<Samples>,
}

impl Stack {
    fn new(label: &Path) -> Stack {
        Stack {
            label: label.to_path_buf(),
            first: None,
            pages: 0,
            samples: None,
        }
    }

    /// Appends the pages of `path` (all of them, or only the first page
    /// when `all` is false, refusing a second).
    fn read_file(&mut self, path: &Path, all: bool) -> Result<(), VolumeError> {
        let fmt = |msg: String| VolumeError::Format {
            path: path.to_path_buf(),
            msg,
        };
        let file = File::open(path).map_err(io_err(path))?;
        let mut dec = Decoder::new(BufReader::new(file))
            .map_err(|e| fmt(format!("not a readable TIFF file: {e}")))?;
        let mut page = 0u32;
        loop {
            let at = |what: String| fmt(format!("page {page}: {what}"));
            let (w, h) = dec.dimensions().map_err(|e| at(e.to_string()))?;
            match dec.colortype().map_err(|e| at(e.to_string()))? {
                ColorType::Gray(_) => {}
                other => {
                    return Err(at(format!(
                        "{other:?} pixels: precast reads grayscale stacks (one sample per pixel)"
                    )))
                }
            }
            checked_voxel_count([w, h, self.pages + 1]).map_err(|e| in_file(path, e))?;
            let data = dec
                .read_image()
                .map_err(|e| at(format!("cannot decode: {e}")))?;
            let (kind, samples) = match data {
                DecodingResult::U8(v) => ("u8", Samples::U8(v)),
                DecodingResult::I8(v) => ("i8", Samples::I8(v)),
                DecodingResult::U16(v) => ("u16", Samples::U16(v)),
                DecodingResult::I16(v) => ("i16", Samples::I16(v)),
                DecodingResult::U32(v) => ("u32", Samples::U32(v)),
                DecodingResult::I32(v) => ("i32", Samples::I32(v)),
                DecodingResult::F32(v) => ("f32", Samples::F32(v)),
                DecodingResult::F64(v) => ("f64", Samples::F64(v)),
                DecodingResult::U64(_) | DecodingResult::I64(_) => {
                    return Err(at(
                        "64-bit integer pixels are not read (convert to f64)".into()
                    ))
                }
            };
            if samples.len() as u64 != u64::from(w) * u64::from(h) {
                return Err(at(format!(
                    "decoded {} values for {w}x{h} pixels",
                    samples.len()
                )));
            }
            match &self.first {
                None => self.first = Some((w, h, kind, path.to_path_buf())),
                Some((w0, h0, k0, p0)) if (*w0, *h0, *k0) != (w, h, kind) => {
                    return Err(at(format!(
                        "{w}x{h} {kind} pixels where {} page 0 is {w0}x{h0} {k0}: a stack's \
                         pages share one size and type",
                        p0.display()
                    )))
                }
                Some(_) => {}
            }
            self.push(samples);
            self.pages += 1;
            if !dec.more_images() {
                return Ok(());
            }
            if !all {
                return Err(fmt(
                    "holds several pages: in a folder stack each file is one slice (give a \
                     multi-page file as the path instead)"
                        .to_string(),
                ));
            }
            dec.next_image()
                .map_err(|e| fmt(format!("page {}: {e}", page + 1)))?;
            page += 1;
        }
    }

    fn push(&mut self, s: Samples) {
        match &mut self.samples {
            None => self.samples = Some(s),
            // The caller checked every page's type against the first.
            Some(all) => {
                all.append(s);
            }
        }
    }

    fn finish(self) -> Result<FileVolume, VolumeError> {
        match (self.first, self.samples) {
            (Some((w, h, _, _)), Some(samples)) => FileVolume::new(
                &self.label,
                [w, h, self.pages],
                [1.0; 3],
                samples,
                (1.0, 0.0),
            ),
            _ => Err(VolumeError::Format {
                path: self.label,
                msg: "no TIFF pages".to_string(),
            }),
        }
    }
}
