//! A DICOM file's pixel data as values: native, RLE (32-bit words here,
//! narrower through dicom-pixeldata), JPEG Extended (here, `jpeg`), and the
//! other compressed syntaxes through dicom-pixeldata; checked against the
//! size the header claims before anything is decoded.

use std::borrow::Cow;

use dicom_object::DefaultDicomObject;

use super::*;

/// JPEG Extended (Process 2 & 4): 8 or 12-bit DCT JPEG.
const JPEG_EXTENDED: &str = "1.2.840.10008.1.2.4.51";

/// What the pixel data must hold: `frames` of `rows` x `cols` samples of
/// `bits_allocated`, of which `stored` bits (Bits Stored), signed or not.
pub(super) struct Shape {
    pub rows: u32,
    pub cols: u32,
    pub frames: u32,
    pub bits_allocated: u32,
    pub stored: u32,
    pub signed: bool,
}

/// The values of `obj`'s pixel data element `pixel` as stored (before the
/// Modality LUT), frame after frame, row by row: decoded, 32-bit words and
/// 1-bit bits unpacked, signed values sign-extended from Bits Stored.
pub(super) fn values(
    obj: &DefaultDicomObject,
    pixel: &dicom_object::mem::InMemElement,
    shape: &Shape,
    err: &dyn Fn(String) -> VolumeError,
) -> Result<Vec<f64>, VolumeError> {
    let &Shape {
        rows,
        cols,
        frames,
        bits_allocated,
        stored,
        signed,
    } = shape;
    // The decoders allocate Rows x Columns samples (and precast 8 bytes per
    // sample) from the header's word alone: check that the pixel data can
    // hold that many before decoding, so a small file claiming a huge image
    // fails fast (a fuzz finding: inputs of a few KB cost up to 1.3 GB).
    let ts = obj
        .meta()
        .transfer_syntax()
        .trim_end_matches('\0')
        .to_string();
    let per = u64::from(rows) * u64::from(cols);
    // 1-bit pixels are packed 8 to a byte across frames (PS3.5 8.1.1).
    let want = (per * u64::from(frames) * u64::from(bits_allocated)).div_ceil(8);
    match pixel.value() {
        dicom_core::value::Value::PixelSequence(seq) => {
            // Encapsulated: a PackBits (RLE) run of 2 bytes decodes to at
            // most 128, so an RLE frame holds at most 64x its compressed
            // size; JPEG and JPEG 2000 reach further (a flat 8x8 block in a
            // few bits), so they get 4096x: still a bound on what a small
            // file can make the decoders allocate.
            let have: u64 = seq.fragments().iter().map(|f| f.len() as u64).sum();
            let rle = ts == "1.2.840.10008.1.2.5";
            let ratio = if rle { 64 } else { 4096 };
            if want > ratio * have + 64 {
                return Err(err(format!(
                    "PixelData is {have} compressed bytes, too few for {frames} frame(s) of \
                     {cols}x{rows} {bits_allocated}-bit pixels ({want} bytes)"
                )));
            }
        }
        _ => {
            let have = pixel.header().length().get().map(u64::from);
            // Odd lengths are padded to even (PS3.5 7.1.1); bytes beyond
            // the frames (trailing padding, as pydicom also allows) are
            // not read.
            if have.is_none_or(|h| h < want) {
                return Err(err(format!(
                    "PixelData holds {} bytes, {frames} frame(s) of Rows x Columns = {cols}x{rows} \
                     {bits_allocated}-bit pixels need {want}",
                    have.map_or("an undefined number of".to_string(), |h| h.to_string())
                )));
            }
        }
    }
    // dicom-rs 0.10 decodes RLE Lossless up to 16 bits: 32-bit RLE frames
    // are decoded here (`rle_words`), as is JPEG Extended, which its
    // decoder reads at 8 bits only (`jpeg`).
    let rle32 = bits_allocated == 32 && ts == "1.2.840.10008.1.2.5";
    let jpeg_extended = ts == JPEG_EXTENDED;
    let decoded = if rle32 || jpeg_extended {
        None
    } else {
        Some(obj.decode_pixel_data().map_err(|e| {
            err(format!(
                "cannot decode PixelData of transfer syntax {ts}: {e}"
            ))
        })?)
    };
    let decoded_bytes = || decoded.as_ref().map_or(&[][..], |d| d.data());
    let options = ConvertOptions::new().with_modality_lut(ModalityLutOption::None);
    let mut values: Vec<f64> = if jpeg_extended {
        let dicom_core::value::Value::PixelSequence(seq) = pixel.value() else {
            return Err(err("JPEG PixelData is not encapsulated".to_string()));
        };
        jpeg_values(seq.fragments(), seq.offset_table(), frames, rows, cols).map_err(&err)?
    } else if bits_allocated == 32 {
        // dicom-pixeldata 0.10 converts 1-, 8- and 16-bit samples only: the
        // 32-bit words are read here, masked to BitsStored and sign-extended
        // as PS3.5 8.1.1 says.
        let shift = 32 - stored;
        let big = ts == "1.2.840.10008.1.2.2";
        let words: Vec<u32> = if rle32 {
            let dicom_core::value::Value::PixelSequence(seq) = pixel.value() else {
                return Err(err("RLE PixelData is not encapsulated".to_string()));
            };
            rle_words(seq.fragments(), frames, per).map_err(&err)?
        } else {
            decoded_bytes()
                .chunks_exact(4)
                .map(|c| {
                    // dicom-object swaps an OW value's 16-bit words into
                    // native order, leaving a big-endian file's word pairs
                    // high word first.
                    if big {
                        (u32::from(u16::from_le_bytes([c[0], c[1]])) << 16)
                            | u32::from(u16::from_le_bytes([c[2], c[3]]))
                    } else {
                        u32::from_le_bytes([c[0], c[1], c[2], c[3]])
                    }
                })
                .collect()
        };
        words
            .into_iter()
            .map(|w| {
                let w = w << shift;
                if signed {
                    f64::from((w as i32) >> shift)
                } else {
                    f64::from(w >> shift)
                }
            })
            .collect()
    } else if bits_allocated == 1 {
        // Packed 8 to a byte, the first pixel in the lowest bit (PS3.5
        // 8.1.1, 8.2); dicom-pixeldata 0.10 does not convert 1-bit data.
        // Native (uncompressed) data only: the element's bytes.
        let bytes = pixel
            .to_bytes()
            .map_err(|e| err(format!("1-bit PixelData: {e}")))?;
        bytes
            .iter()
            .flat_map(|&byte| (0..8).map(move |bit| f64::from((byte >> bit) & 1)))
            .collect()
    } else {
        decoded
            .as_ref()
            .ok_or_else(|| err("PixelData was not decoded".to_string()))?
            .to_vec_with_options(&options)
            .map_err(|e| err(format!("cannot convert PixelData: {e}")))?
    };
    if signed && bits_allocated < 32 {
        // Values a signed BitsStored cannot hold are its two's complement
        // read unsigned: dicom-pixeldata 0.10 yields signed 8-bit samples as
        // their bytes (0..=255), and a JPEG 2000 codestream may say unsigned
        // where Pixel Representation says signed (pydicom, too, follows
        // the data set).
        let full = f64::from(1u32 << stored);
        for v in &mut values {
            if *v >= full / 2.0 {
                *v -= full;
            }
        }
    }
    let expected = per * u64::from(frames);
    if (values.len() as u64) < expected {
        return Err(err(format!(
            "PixelData holds {} pixels, {frames} frame(s) of Rows x Columns = {cols}x{rows} need \
             {expected}",
            values.len()
        )));
    }
    values.truncate(expected as usize);
    Ok(values)
}

/// The samples of JPEG Extended `fragments` ([`jpeg::decode_frame`]), frame by
/// frame, each frame `cols` x `rows`.
fn jpeg_values(
    fragments: &[Vec<u8>],
    offsets: &[u32],
    frames: u32,
    rows: u32,
    cols: u32,
) -> Result<Vec<f64>, String> {
    let mut out =
        Vec::with_capacity((u64::from(rows) * u64::from(cols) * u64::from(frames)) as usize);
    for (f, data) in frame_streams(fragments, offsets, frames)?
        .iter()
        .enumerate()
    {
        let img =
            jpeg::decode_frame(data, cols, rows).map_err(|e| format!("frame {}: {e}", f + 1))?;
        out.extend(img.samples.iter().map(|&v| f64::from(v)));
    }
    Ok(out)
}

/// The bytes of each of `frames` frames of encapsulated pixel data (PS3.5
/// A.4): all fragments for one frame; else one fragment a frame where
/// there are as many; else the frames the Basic Offset Table starts
/// (offsets of item starts, each item 8 bytes of header and its
/// fragment); else a new frame at each fragment beginning with SOI.
fn frame_streams<'a>(
    fragments: &'a [Vec<u8>],
    offsets: &[u32],
    frames: u32,
) -> Result<Vec<Cow<'a, [u8]>>, String> {
    // A frame of one fragment is borrowed, one of several joined.
    let join = |part: &'a [Vec<u8>]| -> Cow<'a, [u8]> {
        match part {
            [one] => Cow::Borrowed(one.as_slice()),
            many => Cow::Owned(many.concat()),
        }
    };
    let n = frames as usize;
    if n == 1 {
        return Ok(vec![join(fragments)]);
    }
    if fragments.len() == n {
        return Ok(fragments
            .iter()
            .map(|f| Cow::Borrowed(f.as_slice()))
            .collect());
    }
    let mut starts: Vec<usize> = Vec::with_capacity(n);
    if offsets.len() == n {
        let mut at = 0u64;
        let item_starts: Vec<u64> = fragments
            .iter()
            .map(|f| {
                let s = at;
                at += 8 + f.len() as u64;
                s
            })
            .collect();
        for &o in offsets {
            let i = item_starts
                .iter()
                .position(|&s| s == u64::from(o))
                .ok_or_else(|| format!("the Basic Offset Table's offset {o} starts no fragment"))?;
            starts.push(i);
        }
    } else {
        starts = (0..fragments.len())
            .filter(|&i| fragments[i].starts_with(&[0xFF, 0xD8]))
            .collect();
    }
    if starts.len() != n || starts.first() != Some(&0) || starts.windows(2).any(|w| w[0] >= w[1]) {
        return Err(format!(
            "PixelData's {} fragments cannot be split into {frames} frames",
            fragments.len()
        ));
    }
    Ok((0..n)
        .map(|f| {
            let end = starts.get(f + 1).copied().unwrap_or(fragments.len());
            join(&fragments[starts[f]..end])
        })
        .collect())
}

/// The 32-bit pixels of RLE Lossless `fragments` (PS3.5 Annex G): one
/// fragment per frame, each a 64-byte header (the segment count, 4, and
/// their offsets) then four PackBits segments, the most significant byte
/// first.
fn rle_words(fragments: &[Vec<u8>], frames: u32, per: u64) -> Result<Vec<u32>, String> {
    if fragments.len() != frames as usize {
        return Err(format!(
            "RLE PixelData has {} fragments for {frames} frame(s): precast reads one per frame",
            fragments.len()
        ));
    }
    let per = per as usize;
    let mut out = Vec::with_capacity(per * frames as usize);
    for (f, frag) in fragments.iter().enumerate() {
        let word = |i: usize| {
            frag.get(4 * i..4 * i + 4)
                .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
        };
        if word(0) != Some(4) {
            return Err(format!(
                "RLE frame {f}: {:?} segments, 32-bit pixels need 4",
                word(0)
            ));
        }
        let mut planes = Vec::with_capacity(4);
        for seg in 0..4 {
            let start = word(1 + seg).unwrap_or(usize::MAX);
            let end = if seg == 3 {
                frag.len()
            } else {
                word(2 + seg).unwrap_or(usize::MAX)
            };
            let data = frag
                .get(start..end)
                .ok_or_else(|| format!("RLE frame {f}: segment {seg} lies outside the fragment"))?;
            let plane = packbits(data, per);
            if plane.len() < per {
                return Err(format!(
                    "RLE frame {f}: segment {seg} decodes to {} of {per} bytes",
                    plane.len()
                ));
            }
            planes.push(plane);
        }
        out.extend(
            (0..per).map(|i| {
                u32::from_be_bytes([planes[0][i], planes[1][i], planes[2][i], planes[3][i]])
            }),
        );
    }
    Ok(out)
}

/// A PackBits stream decoded to at most `limit` bytes.
fn packbits(data: &[u8], limit: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(limit);
    let mut i = 0;
    while i < data.len() && out.len() < limit {
        let n = data[i] as i8;
        i += 1;
        if n >= 0 {
            let k = (n as usize + 1).min(data.len() - i);
            out.extend_from_slice(&data[i..i + k]);
            i += k;
        } else if n != -128 {
            if let Some(&b) = data.get(i) {
                out.extend(std::iter::repeat_n(b, (1 - isize::from(n)) as usize));
            }
            i += 1;
        }
    }
    out.truncate(limit);
    out
}
