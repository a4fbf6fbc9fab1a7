//! A byte-level check of a DICOM file's element structure, run before
//! dicom-rs parses it, so that lengths and VRs that would make the parser
//! or decoder allocate far more than the file holds are refused first.

use super::*;

/// Checks the element structure of a DICOM Part 10 file before dicom-rs
/// parses it: the preamble and `DICM`, and that no element, item or
/// fragment claims more bytes than remain in its container, and nesting
/// stays under [`MAX_NESTING`]. dicom-parser 0.10 allocates (and zeroes) a
/// value's claimed length before reading it, so a 1 KB file claiming a 4 GB
/// element made it allocate 4 GB (found by `fuzz/` dicom); and it recurses
/// into nested sequences without a bound. This check turns both into
/// errors that name the element.
pub fn check_structure(bytes: &[u8]) -> Result<(), String> {
    if bytes.len() < 132 || &bytes[128..132] != b"DICM" {
        return Err("not a DICOM Part 10 file (no \"DICM\" after the 128-byte preamble)".into());
    }
    // The meta group (0002,xxxx) is explicit VR little endian; its
    // transfer syntax says how the rest is encoded. Read as dicom-object
    // reads it: (0002,0000) first, holding the group's length, then elements
    // of any tag until that many bytes are read; the data set starts where
    // the last of them ends. (Stopping at the first tag outside group 2
    // instead let a file's data set be checked in another transfer syntax
    // than dicom-parser used: a fuzz finding.)
    let (next, value) = element(bytes, 132, bytes.len(), true, false)?;
    let group_length = match (tag_at(bytes, 132, false), value) {
        ((0x0002, 0x0000), Some((a, z))) if z - a == 4 => {
            u32::from_le_bytes([bytes[a], bytes[a + 1], bytes[a + 2], bytes[a + 3]])
        }
        _ => {
            return Err(
                "the file meta group does not start with its 4-byte group length (0002,0000)"
                    .into(),
            )
        }
    };
    let mut pos = next;
    let mut read = 0u64;
    let mut ts = String::new();
    while read < u64::from(group_length) {
        let (next, value) = element(bytes, pos, bytes.len(), true, false)?;
        let Some((a, b)) = value else {
            return Err(format!(
                "file meta element at byte {pos} has an undefined length"
            ));
        };
        if tag_at(bytes, pos, false) == (0x0002, 0x0010) {
            ts = String::from_utf8_lossy(&bytes[a..b])
                .trim_end_matches(['\0', ' '])
                .to_string();
        }
        read += (next - pos) as u64;
        pos = next;
    }
    // (explicit VR, big endian) of the data set (PS3.5 A.1-A.3).
    let (explicit, big) = match ts.as_str() {
        "1.2.840.10008.1.2" => (false, false),
        "1.2.840.10008.1.2.2" => (true, true),
        "1.2.840.10008.1.2.1.99" => {
            // Deflated explicit VR little endian (PS3.5 A.5): the data set
            // is a raw deflate stream. Inflated through a cap (deflate
            // cannot expand more than about 1032:1) and checked as the
            // plain syntax.
            use std::io::Read;
            let cap = ((bytes.len() - pos) as u64)
                .saturating_mul(1032)
                .min(1 << 31);
            let mut inflated = Vec::new();
            flate2::read::DeflateDecoder::new(&bytes[pos..])
                .take(cap + 1)
                .read_to_end(&mut inflated)
                .map_err(|e| format!("the deflated data set is corrupt: {e}"))?;
            if inflated.len() as u64 > cap {
                return Err("the deflated data set inflates beyond 1032x its size".into());
            }
            return scan(
                &inflated,
                0,
                inflated.len(),
                true,
                false,
                Contents::Elements,
                0,
            )
            .map(|_| ());
        }
        _ => (true, false),
    };
    scan(
        bytes,
        pos,
        bytes.len(),
        explicit,
        big,
        Contents::Elements,
        0,
    )
    .map(|_| ())
}

/// The tag at `pos` (the caller checked 4 bytes are there).
pub(super) fn tag_at(b: &[u8], pos: usize, big: bool) -> (u16, u16) {
    let w = |p: usize| {
        let a = [b[p], b[p + 1]];
        if big {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        }
    };
    (w(pos), w(pos + 2))
}

/// Reads the element header at `pos`; returns where the value ends (or
/// starts, for undefined length) and the value's byte range (`None` for
/// undefined length), checking that a defined length fits before `end`.
#[allow(clippy::type_complexity)]
pub(super) fn element(
    b: &[u8],
    pos: usize,
    end: usize,
    explicit: bool,
    big: bool,
) -> Result<(usize, Option<(usize, usize)>), String> {
    let u32at = |p: usize| {
        let a = [b[p], b[p + 1], b[p + 2], b[p + 3]];
        if big {
            u32::from_be_bytes(a)
        } else {
            u32::from_le_bytes(a)
        }
    };
    if pos + 8 > end {
        return Err(format!("truncated element header at byte {pos}"));
    }
    let (group, elem) = tag_at(b, pos, big);
    let (header, len) = if group == 0xFFFE || !explicit {
        (8, u32at(pos + 4))
    } else if is_long_vr([b[pos + 4], b[pos + 5]]) {
        if pos + 12 > end {
            return Err(format!("truncated element header at byte {pos}"));
        }
        (12, u32at(pos + 8))
    } else {
        let a = [b[pos + 6], b[pos + 7]];
        let short = if big {
            u16::from_be_bytes(a)
        } else {
            u16::from_le_bytes(a)
        };
        (8, u32::from(short))
    };
    let start = pos + header;
    if len == u32::MAX {
        return Ok((start, None));
    }
    let stop = start
        .checked_add(len as usize)
        .filter(|&s| s <= end)
        .ok_or_else(|| {
            format!(
                "element ({group:04X},{elem:04X}) at byte {pos} claims {len} bytes, \
                 but only {} remain",
                end.saturating_sub(start)
            )
        })?;
    Ok((stop, Some((start, stop))))
}

/// Explicit VRs with a 4-byte length: all but the 2-byte-length VRs of
/// PS3.5 7.1.2 (Table 7.1-2). An unknown VR is read as UN, whose length has 4
/// bytes, as dicom-parser does; checking it as a 2-byte length let a claimed
/// 4 GB value through to dicom-parser's allocation (a fuzz finding, kept in
/// tests/fuzz_regressions/dicom/unknown-vr-long-length).
pub(super) fn is_long_vr(vr: [u8; 2]) -> bool {
    !matches!(
        &vr,
        b"AE"
            | b"AS"
            | b"AT"
            | b"CS"
            | b"DA"
            | b"DS"
            | b"DT"
            | b"FL"
            | b"FD"
            | b"IS"
            | b"LO"
            | b"LT"
            | b"PN"
            | b"SH"
            | b"SL"
            | b"SS"
            | b"ST"
            | b"TM"
            | b"UI"
            | b"UL"
            | b"US"
    )
}

/// Bytes per value of the binary VRs (PS3.5 6.2).
pub(super) fn binary_value_size(vr: [u8; 2]) -> Option<usize> {
    match &vr {
        b"SS" | b"US" | b"OW" => Some(2),
        b"AT" | b"FL" | b"SL" | b"UL" | b"OF" | b"OL" => Some(4),
        b"FD" | b"SV" | b"UV" | b"OD" | b"OV" => Some(8),
        _ => None,
    }
}

/// The standard dictionary's VR of `(group, elem)`, when it names one (for
/// implicit VR, where the file does not say).
pub(super) fn dictionary_vr(group: u16, elem: u16) -> Option<[u8; 2]> {
    use dicom_core::dictionary::{DataDictionary, DataDictionaryEntry, VirtualVr};
    match dicom_dictionary_std::StandardDataDictionary
        .by_tag(dicom_core::Tag(group, elem))?
        .vr()
    {
        VirtualVr::Exact(v) => v.to_string().as_bytes().try_into().ok(),
        _ => None,
    }
}

/// What a container holds.
#[derive(Clone, Copy, PartialEq)]
pub(super) enum Contents {
    /// Data elements (a data set, a sequence item).
    Elements,
    /// Items of a sequence.
    Items,
    /// Fragments of encapsulated pixel data (opaque bytes in items).
    Fragments,
}

/// Scans `b[pos..end]` (or up to the delimiter closing an undefined-length
/// container); returns the position after it.
pub(super) fn scan(
    b: &[u8],
    mut pos: usize,
    end: usize,
    explicit: bool,
    big: bool,
    contents: Contents,
    depth: usize,
) -> Result<usize, String> {
    if depth > MAX_NESTING {
        return Err(format!(
            "sequences nested deeper than {MAX_NESTING} at byte {pos}"
        ));
    }
    while pos < end {
        let (next, value) = element(b, pos, end, explicit, big)?;
        let (group, elem) = tag_at(b, pos, big);
        if group == 0xFFFE {
            if elem == 0xE00D || elem == 0xE0DD {
                // Item or sequence delimiter: ends the current container.
                return Ok(next);
            }
            // An item: elements inside, unless it is a pixel fragment.
            let inner = if contents == Contents::Fragments {
                None
            } else {
                Some(Contents::Elements)
            };
            pos = match (value, inner) {
                (None, Some(c)) => scan(b, next, end, explicit, big, c, depth + 1)?,
                (None, None) => return Err(format!("pixel fragment at byte {pos} has no length")),
                (Some((a, z)), Some(c)) => {
                    scan(b, a, z, explicit, big, c, depth + 1)?;
                    z
                }
                (Some((_, z)), None) => z,
            };
            continue;
        }
        // The file's VR, or under implicit VR the dictionary's.
        let vr = if explicit {
            Some([b[pos + 4], b[pos + 5]])
        } else {
            dictionary_vr(group, elem)
        };
        let sequence = vr == Some(*b"SQ");
        // Binary values come in whole numbers: dicom-parser reads
        // floor(len / size) of them and goes on mid-value, so the next
        // "header" it reads is data (a fuzz finding: it then took text for a
        // 775 MB length).
        if let Some((a, z)) = value {
            if let Some(size) = vr.and_then(binary_value_size) {
                if (z - a) % size != 0 {
                    let name = String::from_utf8_lossy(&vr.unwrap_or_default()).into_owned();
                    return Err(format!(
                        "element ({group:04X},{elem:04X}) at byte {pos} has VR {name} but a \
                         length of {} bytes, not a multiple of {size}",
                        z - a
                    ));
                }
            }
        }
        pos = match value {
            Some((a, z)) if sequence => {
                scan(b, a, z, explicit, big, Contents::Items, depth + 1)?;
                z
            }
            Some((_, z)) => z,
            // Undefined length: a sequence (explicit SQ, implicit by the
            // dictionary, or UN holding an implicit-VR sequence) or
            // encapsulated pixel data.
            None if sequence => scan(b, next, end, explicit, big, Contents::Items, depth + 1)?,
            None if explicit && vr == Some(*b"UN") => {
                scan(b, next, end, false, big, Contents::Items, depth + 1)?
            }
            None => scan(b, next, end, explicit, big, Contents::Fragments, depth + 1)?,
        };
    }
    Ok(pos)
}
