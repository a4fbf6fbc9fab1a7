//! JPEG extended sequential DCT (ITU-T T.81 processes 2 and 4: Huffman
//! coding, 8 or 12-bit samples), one component: DICOM's "JPEG Extended
//! (Process 2 & 4)", 1.2.840.10008.1.2.4.51, as grayscale images use it.
//! dicom-pixeldata's JPEG decoder (jpeg-decoder) reads 8-bit data only,
//! and no other Rust decoder reads 12-bit DCT JPEG, so precast decodes it
//! here, following T.81 Annex F (the Huffman decoding procedures of F.2.2)
//! and A.3.3 (the inverse DCT, evaluated in f64 and rounded: within the
//! accuracy T.81's conformance tests ask of an IDCT, so another decoder may
//! differ by one in a sample).
//!
//! Refused with what it is: progressive, lossless, hierarchical and
//! arithmetic-coded frames, more than one component, a frame whose height
//! comes later (DNL), tables or markers that are missing, malformed or
//! inconsistent, and entropy-coded data that runs out or decodes to a
//! code no table holds. Nothing here indexes with an unchecked value, so
//! no input panics.

/// A decoded image: `samples` row by row, each `< 2^precision`.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub precision: u8,
    pub samples: Vec<u16>,
}

/// Position k in zig-zag order -> index (row * 8 + column) in the block.
const ZIGZAG: [usize; 64] = [
    0, 1, 8, 16, 9, 2, 3, 10, 17, 24, 32, 25, 18, 11, 4, 5, 12, 19, 26, 33, 40, 48, 41, 34, 27, 20,
    13, 6, 7, 14, 21, 28, 35, 42, 49, 56, 57, 50, 43, 36, 29, 22, 15, 23, 30, 37, 44, 51, 58, 59,
    52, 45, 38, 31, 39, 46, 53, 60, 61, 54, 47, 55, 62, 63,
];

/// A Huffman table as T.81 F.2.2.3 decodes with it: for each code length
/// l, the largest code (`max_code[l]`, -1 for none), the smallest, and
/// where its values start in `values`.
#[derive(Clone, Debug)]
struct Huffman {
    max_code: [i32; 17],
    min_code: [i32; 17],
    first: [usize; 17],
    values: Vec<u8>,
}

impl Huffman {
    /// From the DHT counts of codes of each length 1..=16 and their values
    /// (Annex C: codes assigned in order of length, then of value order).
    fn new(counts: &[u8; 16], values: Vec<u8>) -> Result<Huffman, String> {
        let mut h = Huffman {
            max_code: [-1; 17],
            min_code: [0; 17],
            first: [0; 17],
            values,
        };
        let (mut code, mut k) = (0i32, 0usize);
        for l in 1..=16 {
            let n = usize::from(counts[l - 1]);
            if n > 0 {
                h.first[l] = k;
                h.min_code[l] = code;
                code += n as i32;
                k += n;
                h.max_code[l] = code - 1;
            }
            // A length holding more codes than it has bit patterns.
            if code > (1 << l) {
                return Err(format!(
                    "a Huffman table has more codes of length {l} than fit"
                ));
            }
            code <<= 1;
        }
        Ok(h)
    }
}

/// The entropy-coded data of a scan: bits, most significant first, with
/// stuffed zero bytes removed; a marker ends the data (past it, zeros).
struct Bits<'a> {
    data: &'a [u8],
    pos: usize,
    acc: u32,
    have: u32,
    /// The marker that ended the data (a restart marker, or the next
    /// segment's), once reached.
    marker: Option<u8>,
    /// Zero bytes fed past that marker or the end of the data.
    fed_zeros: u32,
}

impl<'a> Bits<'a> {
    fn new(data: &'a [u8], pos: usize) -> Bits<'a> {
        Bits {
            data,
            pos,
            acc: 0,
            have: 0,
            marker: None,
            fed_zeros: 0,
        }
    }

    fn fill(&mut self) {
        while self.have <= 24 {
            let mut byte = 0u8;
            if self.marker.is_none() {
                match self.data.get(self.pos) {
                    None => self.marker = Some(0xD9),
                    Some(&0xFF) => match self.data.get(self.pos + 1) {
                        Some(&0x00) => {
                            byte = 0xFF;
                            self.pos += 2;
                        }
                        // A fill byte before a marker (T.81 B.1.1.2).
                        Some(&0xFF) => {
                            self.pos += 1;
                            continue;
                        }
                        Some(&m) => self.marker = Some(m),
                        None => self.marker = Some(0xD9),
                    },
                    Some(&b) => {
                        byte = b;
                        self.pos += 1;
                    }
                }
            }
            if self.marker.is_some() {
                self.fed_zeros += 1;
            }
            self.acc |= u32::from(byte) << (24 - self.have);
            self.have += 8;
        }
    }

    /// The next `n` bits (n <= 16).
    fn take(&mut self, n: u32) -> u32 {
        if n == 0 {
            return 0;
        }
        self.fill();
        let v = self.acc >> (32 - n);
        self.acc <<= n;
        self.have -= n;
        v
    }

    /// T.81 F.2.2.3 DECODE.
    fn decode(&mut self, h: &Huffman) -> Result<u8, String> {
        let mut code = self.take(1) as i32;
        for l in 1..=16 {
            if code <= h.max_code[l] {
                let i = h.first[l] + (code - h.min_code[l]) as usize;
                return h
                    .values
                    .get(i)
                    .copied()
                    .ok_or_else(|| "a Huffman code points past its table".to_string());
            }
            code = (code << 1) | self.take(1) as i32;
        }
        Err("the entropy-coded data holds a code no Huffman table has".into())
    }

    /// T.81 F.2.2.1 RECEIVE and EXTEND: a coefficient of `s` bits.
    fn receive_extend(&mut self, s: u8) -> i32 {
        let s = u32::from(s);
        let v = self.take(s) as i32;
        if s > 0 && v < (1 << (s - 1)) {
            v - (1 << s) + 1
        } else {
            v
        }
    }

    /// Whether decoding has used bits past the data's end (or its restart
    /// marker): the data was cut short. (A final byte's padding is ones
    /// within the data, so a whole stream never needs a fed bit.)
    fn overrun(&self) -> bool {
        i64::from(self.fed_zeros) * 8 - i64::from(self.have) > 7
    }

    /// Past a restart marker: bits from the byte after it on, and the
    /// marker found where the interval's data ends (None for none).
    fn restart(&mut self) -> Option<u8> {
        while self.marker.is_none()
            && self.data.get(self.pos) == Some(&0xFF)
            && self.data.get(self.pos + 1) == Some(&0xFF)
        {
            self.pos += 1;
        }
        let m = self.marker.take().or_else(|| {
            (self.data.get(self.pos) == Some(&0xFF))
                .then(|| self.data.get(self.pos + 1).copied())
                .flatten()
        });
        if m.is_some_and(|m| (0xD0..=0xD7).contains(&m)) {
            self.pos += 2;
        }
        self.acc = 0;
        self.have = 0;
        self.fed_zeros = 0;
        m
    }
}

/// What the decoder has read of the tables and the frame so far.
struct Tables {
    quant: [Option<[u16; 64]>; 4],
    dc: [Option<Huffman>; 4],
    ac: [Option<Huffman>; 4],
    restart: u16,
}

/// Decodes one JPEG image (SOI ... EOI) of any size.
#[cfg(test)]
pub fn decode(data: &[u8]) -> Result<Image, String> {
    decode_sized(data, None)
}

/// [`decode`] of an image that must be `width` x `height` (a DICOM
/// frame's Columns x Rows, which the reader has checked against the data's
/// size): a frame header saying otherwise is refused before anything is
/// allocated.
pub fn decode_frame(data: &[u8], width: u32, height: u32) -> Result<Image, String> {
    decode_sized(data, Some((width, height)))
}

fn decode_sized(data: &[u8], size: Option<(u32, u32)>) -> Result<Image, String> {
    if data.get(..2) != Some(&[0xFF, 0xD8][..]) {
        return Err("JPEG data does not start with SOI (FF D8)".into());
    }
    let mut t = Tables {
        quant: [None; 4],
        dc: Default::default(),
        ac: Default::default(),
        restart: 0,
    };
    let mut frame: Option<(u32, u32, u8, u8, u8)> = None; // w, h, precision, id, tq
    let mut pos = 2;
    loop {
        // A marker: 0xFF (fill bytes allowed), then its code.
        if data.get(pos) != Some(&0xFF) {
            return Err(format!("JPEG data has no marker at byte {pos}"));
        }
        while data.get(pos) == Some(&0xFF) {
            pos += 1;
        }
        let m = *data
            .get(pos)
            .ok_or("JPEG data ends before its end-of-image marker")?;
        pos += 1;
        if m == 0xD9 {
            return Err("JPEG data ends (EOI) before a scan".into());
        }
        if m == 0xD8 || (0xD0..=0xD7).contains(&m) || m == 0x01 {
            continue;
        }
        let len = data
            .get(pos..pos + 2)
            .map(|b| usize::from(u16::from_be_bytes([b[0], b[1]])))
            .ok_or("JPEG data ends inside a segment's length")?;
        let body = data
            .get(pos + 2..pos + len)
            .filter(|_| len >= 2)
            .ok_or_else(|| format!("JPEG segment FF{m:02X} is longer than the data"))?;
        let next = pos + len;
        match m {
            0xDB => read_quant(body, &mut t.quant)?,
            0xC4 => read_huffman(body, &mut t)?,
            0xDD => {
                let b = body.get(..2).ok_or("JPEG DRI segment is too short")?;
                t.restart = u16::from_be_bytes([b[0], b[1]]);
            }
            0xC0 | 0xC1 => frame = Some(read_frame(body)?),
            0xC2 | 0xC6 | 0xCA | 0xCE => return Err("progressive JPEG is not supported".into()),
            0xC3 | 0xC7 | 0xCB | 0xCF => {
                return Err("lossless JPEG (process 14) is not decoded here".into())
            }
            0xC5 | 0xC9 | 0xCD => {
                return Err("hierarchical or arithmetic-coded JPEG is not supported".into())
            }
            0xDA => {
                let (w, h, precision, id, tq) =
                    frame.ok_or("JPEG scan (SOS) comes before its frame header (SOF)")?;
                if let Some((ew, eh)) = size.filter(|&s| s != (w, h)) {
                    return Err(format!(
                        "the JPEG image is {w}x{h}, Columns x Rows say {ew}x{eh}"
                    ));
                }
                let q = t.quant[usize::from(tq)]
                    .ok_or_else(|| format!("JPEG quantisation table {tq} is missing"))?;
                let (td, ta) = read_scan(body, id)?;
                let dc = t.dc[td]
                    .as_ref()
                    .ok_or_else(|| format!("JPEG DC Huffman table {td} is missing"))?;
                let ac = t.ac[ta]
                    .as_ref()
                    .ok_or_else(|| format!("JPEG AC Huffman table {ta} is missing"))?;
                let samples = decode_scan(data, next, (w, h, precision), &q, dc, ac, t.restart)?;
                return Ok(Image {
                    width: w,
                    height: h,
                    precision,
                    samples,
                });
            }
            // APPn, COM and anything else with a length: skipped.
            _ => {}
        }
        pos = next;
    }
}

/// DQT: tables of 8 or 16-bit values, in zig-zag order.
fn read_quant(mut b: &[u8], quant: &mut [Option<[u16; 64]>; 4]) -> Result<(), String> {
    while let Some((&pq_tq, rest)) = b.split_first() {
        let (pq, tq) = (pq_tq >> 4, usize::from(pq_tq & 15));
        if pq > 1 || tq > 3 {
            return Err(format!(
                "JPEG DQT has precision {pq} / table {tq} (0..1 / 0..3)"
            ));
        }
        let size = if pq == 0 { 64 } else { 128 };
        let vals = rest.get(..size).ok_or("JPEG DQT segment is too short")?;
        let mut table = [0u16; 64];
        for (k, &z) in ZIGZAG.iter().enumerate() {
            table[z] = if pq == 0 {
                u16::from(vals[k])
            } else {
                u16::from_be_bytes([vals[2 * k], vals[2 * k + 1]])
            };
        }
        quant[tq] = Some(table);
        b = &rest[size..];
    }
    Ok(())
}

/// DHT: any number of tables.
fn read_huffman(mut b: &[u8], t: &mut Tables) -> Result<(), String> {
    while let Some((&tc_th, rest)) = b.split_first() {
        let (tc, th) = (tc_th >> 4, usize::from(tc_th & 15));
        if tc > 1 || th > 3 {
            return Err(format!(
                "JPEG DHT has class {tc} / table {th} (0..1 / 0..3)"
            ));
        }
        let counts: [u8; 16] = rest
            .get(..16)
            .and_then(|c| c.try_into().ok())
            .ok_or("JPEG DHT segment is too short")?;
        let n: usize = counts.iter().map(|&c| usize::from(c)).sum();
        let values = rest
            .get(16..16 + n)
            .ok_or("JPEG DHT segment is shorter than its counts say")?
            .to_vec();
        let h = Huffman::new(&counts, values)?;
        if tc == 0 {
            t.dc[th] = Some(h);
        } else {
            t.ac[th] = Some(h);
        }
        b = &rest[16 + n..];
    }
    Ok(())
}

/// SOF0 / SOF1: (width, height, precision, component id, its table).
fn read_frame(b: &[u8]) -> Result<(u32, u32, u8, u8, u8), String> {
    let head = b.get(..6).ok_or("JPEG frame header is too short")?;
    let precision = head[0];
    let height = u32::from(u16::from_be_bytes([head[1], head[2]]));
    let width = u32::from(u16::from_be_bytes([head[3], head[4]]));
    let comps = head[5];
    if precision != 8 && precision != 12 {
        return Err(format!(
            "JPEG sample precision {precision} (DCT JPEG has 8 or 12)"
        ));
    }
    if comps != 1 {
        return Err(format!(
            "JPEG frame has {comps} components: precast reads grayscale (one component)"
        ));
    }
    if height == 0 {
        return Err("JPEG frame height 0 (given later by a DNL segment) is not supported".into());
    }
    if width == 0 {
        return Err("JPEG frame width is 0".into());
    }
    let c = b.get(6..9).ok_or("JPEG frame header is too short")?;
    if c[2] > 3 {
        return Err(format!(
            "JPEG frame names quantisation table {} (0..3)",
            c[2]
        ));
    }
    Ok((width, height, precision, c[0], c[2]))
}

/// SOS of a sequential scan of the frame's component: its (DC, AC) tables.
fn read_scan(b: &[u8], id: u8) -> Result<(usize, usize), String> {
    let ns = *b.first().ok_or("JPEG scan header is too short")?;
    if ns != 1 {
        return Err(format!("JPEG scan has {ns} components (the frame has one)"));
    }
    let s = b.get(1..6).ok_or("JPEG scan header is too short")?;
    if s[0] != id {
        return Err(format!(
            "JPEG scan's component {} is not the frame's ({id})",
            s[0]
        ));
    }
    let (td, ta) = (usize::from(s[1] >> 4), usize::from(s[1] & 15));
    if td > 3 || ta > 3 {
        return Err(format!("JPEG scan names Huffman tables {td} / {ta} (0..3)"));
    }
    if (s[2], s[3], s[4]) != (0, 63, 0) {
        return Err(format!(
            "JPEG scan has spectral selection {}..{} / approximation {}: not a sequential scan",
            s[2], s[3], s[4]
        ));
    }
    Ok((td, ta))
}

/// The frame's samples from its scan's entropy-coded data at `start`.
fn decode_scan(
    data: &[u8],
    start: usize,
    (width, height, precision): (u32, u32, u8),
    q: &[u16; 64],
    dc: &Huffman,
    ac: &Huffman,
    restart: u16,
) -> Result<Vec<u16>, String> {
    let (bw, bh) = (width.div_ceil(8) as usize, height.div_ceil(8) as usize);
    let (w, h) = (width as usize, height as usize);
    // Every block takes at least two bits (a DC code and an end of block),
    // so a frame of more blocks than its data has bits is cut short: said
    // before its samples are allocated (a small stream claiming 65535 x
    // 65535 samples would otherwise allocate 8.6 GB; a fuzz finding).
    let bits_left = 8 * data.len().saturating_sub(start);
    if bw * bh > bits_left {
        return Err(format!(
            "JPEG frame of {width}x{height} samples ({} blocks) in {} bytes of data: cut short",
            bw * bh,
            data.len().saturating_sub(start)
        ));
    }
    let mut out = vec![0u16; w * h];
    let idct = Idct::new();
    let shift = f64::from(1u32 << (precision - 1));
    let top = f64::from((1u32 << precision) - 1);
    let mut bits = Bits::new(data, start);
    let mut pred = 0i32;
    let mut coef = [0i32; 64];
    for block in 0..bw * bh {
        if restart > 0 && block > 0 && block % usize::from(restart) == 0 {
            let expect = 0xD0 + ((block / usize::from(restart) - 1) % 8) as u8;
            match bits.restart() {
                Some(m) if m == expect => {}
                other => {
                    return Err(format!(
                    "JPEG restart marker FF{expect:02X} missing before block {block} (found {})",
                    other.map_or("data".to_string(), |m| format!("FF{m:02X}"))
                ))
                }
            }
            pred = 0;
        }
        coef.fill(0);
        let s = bits.decode(dc)?;
        if s > 16 {
            return Err(format!("JPEG DC difference of {s} bits"));
        }
        pred = pred.wrapping_add(bits.receive_extend(s.min(16)));
        coef[0] = pred.wrapping_mul(i32::from(q[0]));
        let mut k = 1;
        while k < 64 {
            let rs = bits.decode(ac)?;
            let (r, s) = (usize::from(rs >> 4), rs & 15);
            if s == 0 {
                if r != 15 {
                    break;
                }
                k += 16;
                continue;
            }
            k += r;
            let z = *ZIGZAG
                .get(k)
                .ok_or("JPEG block has more than 64 coefficients")?;
            coef[z] = bits.receive_extend(s).wrapping_mul(i32::from(q[z]));
            k += 1;
        }
        if bits.overrun() {
            return Err(format!(
                "JPEG data ends after {block} of {} blocks (truncated or corrupt)",
                bw * bh
            ));
        }
        let px = idct.apply(&coef);
        let (bx, by) = (block % bw * 8, block / bw * 8);
        for y in 0..8 {
            let row = by + y;
            if row >= h {
                break;
            }
            for x in 0..8 {
                let col = bx + x;
                if col < w {
                    out[row * w + col] = (px[y * 8 + x] + shift).round().clamp(0.0, top) as u16;
                }
            }
        }
    }
    Ok(out)
}

/// The inverse DCT of T.81 A.3.3 as a matrix: `c[x][u] = C(u) cos((2x + 1)
/// u pi / 16) / 2`, applied to rows and columns in f64.
struct Idct {
    c: [[f64; 8]; 8],
}

impl Idct {
    fn new() -> Idct {
        let mut c = [[0.0; 8]; 8];
        for (x, row) in c.iter_mut().enumerate() {
            for (u, v) in row.iter_mut().enumerate() {
                let cu = if u == 0 {
                    std::f64::consts::FRAC_1_SQRT_2
                } else {
                    1.0
                };
                *v = cu * ((2 * x + 1) as f64 * u as f64 * std::f64::consts::PI / 16.0).cos() / 2.0;
            }
        }
        Idct { c }
    }

    /// s(y, x) = sum_v sum_u c[y][v] c[x][u] S(v, u), `coef` row-major (v, u).
    fn apply(&self, coef: &[i32; 64]) -> [f64; 64] {
        let mut tmp = [0.0f64; 64];
        // Along u (columns of the coefficient block), for each v.
        for v in 0..8 {
            for x in 0..8 {
                tmp[v * 8 + x] = (0..8)
                    .map(|u| self.c[x][u] * f64::from(coef[v * 8 + u]))
                    .sum();
            }
        }
        let mut out = [0.0f64; 64];
        for y in 0..8 {
            for x in 0..8 {
                out[y * 8 + x] = (0..8).map(|v| self.c[y][v] * tmp[v * 8 + x]).sum();
            }
        }
        out
    }
}

#[cfg(test)]
mod tests;
