//! The JPEG Extended decoder against streams of known samples, damaged
//! streams and mutated ones.

use super::*;

/// A minimal encoder of flat blocks, for streams with known samples:
/// each 8x8 block one value, coded as its DC coefficient alone (a flat
/// block's inverse DCT is F(0,0) / 8 everywhere, so the value comes
/// back exactly with a quantiser of 1), DC categories 0..15 with 5-bit
/// codes, AC with one 1-bit code, EOB; a restart marker every
/// `restart` blocks.
struct Flat {
    precision: u8,
    width: u16,
    height: u16,
    restart: u16,
}

impl Flat {
    fn encode(&self, blocks: &[u16]) -> Vec<u8> {
        let mut out = vec![0xFF, 0xD8];
        let mut seg = |m: u8, body: &[u8]| {
            out.extend([0xFF, m]);
            out.extend(((body.len() + 2) as u16).to_be_bytes());
            out.extend_from_slice(body);
        };
        let mut dqt = vec![0x00];
        dqt.extend([1u8; 64]);
        seg(0xDB, &dqt);
        let mut dht = vec![0x00];
        let mut counts = [0u8; 16];
        counts[4] = 16;
        dht.extend(counts);
        dht.extend(0u8..16);
        dht.push(0x10);
        let mut counts = [0u8; 16];
        counts[0] = 1;
        dht.extend(counts);
        dht.push(0x00);
        seg(0xC4, &dht);
        if self.restart > 0 {
            seg(0xDD, &self.restart.to_be_bytes());
        }
        let mut sof = vec![self.precision];
        sof.extend(self.height.to_be_bytes());
        sof.extend(self.width.to_be_bytes());
        sof.extend([1, 1, 0x11, 0]);
        seg(0xC1, &sof);
        seg(0xDA, &[1, 1, 0x00, 0, 63, 0]);
        let shift = 1i32 << (self.precision - 1);
        let mut w = Writer::default();
        let mut pred = 0i32;
        for (i, &v) in blocks.iter().enumerate() {
            if self.restart > 0 && i > 0 && i % usize::from(self.restart) == 0 {
                w.flush();
                w.bytes
                    .extend([0xFF, 0xD0 + ((i / usize::from(self.restart) - 1) % 8) as u8]);
                pred = 0;
            }
            let dc = 8 * (i32::from(v) - shift);
            let diff = dc - pred;
            pred = dc;
            let s = 32 - diff.unsigned_abs().leading_zeros();
            w.put(s, 5);
            let bits = if diff < 0 { diff - 1 } else { diff };
            w.put(bits as u32 & ((1u32 << s) - 1), s);
            w.put(0, 1); // EOB
        }
        w.flush();
        out.extend(w.bytes);
        out.extend([0xFF, 0xD9]);
        out
    }
}

#[derive(Default)]
struct Writer {
    bytes: Vec<u8>,
    acc: u32,
    n: u32,
}

impl Writer {
    fn put(&mut self, v: u32, len: u32) {
        for k in (0..len).rev() {
            self.acc = (self.acc << 1) | ((v >> k) & 1);
            self.n += 1;
            if self.n == 8 {
                self.byte();
            }
        }
    }
    fn byte(&mut self) {
        let b = self.acc as u8;
        self.bytes.push(b);
        if b == 0xFF {
            self.bytes.push(0x00);
        }
        self.acc = 0;
        self.n = 0;
    }
    /// Pads the last byte with ones (T.81 F.1.2.3).
    fn flush(&mut self) {
        while self.n != 0 {
            self.put(1, 1);
        }
    }
}

/// The samples of an image of flat blocks.
fn expected(f: &Flat, blocks: &[u16]) -> Vec<u16> {
    let bw = usize::from(f.width).div_ceil(8);
    let (w, h) = (usize::from(f.width), usize::from(f.height));
    (0..w * h)
        .map(|i| blocks[(i / w) / 8 * bw + (i % w) / 8])
        .collect()
}

const TWELVE: Flat = Flat {
    precision: 12,
    width: 20,
    height: 12,
    restart: 2,
};
/// Both ends of the 12-bit range and values whose bits give 0xFF bytes.
const BLOCKS: [u16; 6] = [0, 4095, 2048, 4095, 17, 1023];

#[test]
fn flat_blocks_decode_exactly_with_restarts() {
    for (f, blocks) in [
        (TWELVE, &BLOCKS[..]),
        (
            Flat {
                restart: 0,
                ..TWELVE
            },
            &BLOCKS[..],
        ),
        (
            Flat {
                restart: 1,
                width: 17,
                height: 9,
                ..TWELVE
            },
            &BLOCKS[..],
        ),
        (
            Flat {
                precision: 8,
                width: 24,
                height: 8,
                restart: 0,
            },
            &[0, 255, 128][..],
        ),
    ] {
        let data = f.encode(blocks);
        let img = decode(&data).unwrap();
        assert_eq!(
            (img.width, img.height),
            (u32::from(f.width), u32::from(f.height))
        );
        assert_eq!(img.precision, f.precision);
        assert_eq!(img.samples, expected(&f, blocks), "restart {}", f.restart);
    }
    // Fill bytes (0xFF) before each restart marker are skipped.
    let data = TWELVE.encode(&BLOCKS);
    let mut filled = Vec::new();
    for (i, &b) in data.iter().enumerate() {
        if b == 0xFF && data.get(i + 1).is_some_and(|m| (0xD0..=0xD7).contains(m)) {
            filled.extend([0xFF, 0xFF]);
        }
        filled.push(b);
    }
    assert!(filled.len() > data.len());
    assert_eq!(decode(&filled).unwrap().samples, expected(&TWELVE, &BLOCKS));
    // The stream exercised byte stuffing.
    let data = TWELVE.encode(&BLOCKS);
    assert!(data.windows(2).any(|w| w == [0xFF, 0x00]));
}

#[test]
fn damaged_streams_are_errors() {
    let data = TWELVE.encode(&BLOCKS);
    // A restart marker renumbered, removed, or the data cut short.
    let rst = data.windows(2).position(|w| w == [0xFF, 0xD0]).unwrap();
    let mut wrong = data.clone();
    wrong[rst + 1] = 0xD3;
    assert!(decode(&wrong).unwrap_err().contains("restart marker FFD0"));
    let mut gone = data.clone();
    gone.drain(rst..rst + 2);
    assert!(decode(&gone).unwrap_err().contains("restart marker"));
    let sos = data.windows(2).position(|w| w == [0xFF, 0xDA]).unwrap();
    let cut = [&data[..sos + 12], &[0xFF, 0xD9][..]].concat();
    assert!(
        decode(&cut).unwrap_err().contains("data ends after"),
        "{:?}",
        decode(&cut)
    );
    // Frames this decoder does not read.
    let sof = data.windows(2).position(|w| w == [0xFF, 0xC1]).unwrap();
    for (at, byte, needle) in [
        (sof + 1, 0xC2, "progressive"),
        (sof + 1, 0xC3, "lossless"),
        (sof + 4, 16, "precision 16"),
        (sof + 9, 3, "3 components"),
    ] {
        let mut bad = data.clone();
        bad[at] = byte;
        let e = decode(&bad).unwrap_err();
        assert!(e.contains(needle), "{needle}: {e}");
    }
    assert!(decode(&data[..1]).unwrap_err().contains("SOI"));
    assert!(decode(&data[..sos]).is_err());
}

/// Any byte of a stream changed, or the stream cut anywhere, gives an
/// image or an error, never a panic (a fixed pseudo-random sequence).
#[test]
fn mutated_streams_never_panic() {
    let data = TWELVE.encode(&BLOCKS);
    let mut x = 0x2545_f491_u32;
    for _ in 0..4000 {
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        let mut bad = data.clone();
        let at = x as usize % bad.len();
        bad[at] = (x >> 8) as u8;
        let _ = decode(&bad);
        let _ = decode(&data[..at]);
    }
}

/// A frame header claiming more samples than the data can code is refused
/// before the samples are allocated; a frame of another size than the one
/// asked for, before anything is decoded.
#[test]
fn sizes_are_checked_before_allocating() {
    let data = TWELVE.encode(&BLOCKS);
    let sof = data.windows(2).position(|w| w == [0xFF, 0xC1]).unwrap();
    let mut huge = data.clone();
    huge[sof + 5..sof + 9].copy_from_slice(&[0xFF, 0xF0, 0xFF, 0xF0]);
    let e = decode(&huge).unwrap_err();
    assert!(e.contains("65520x65520") && e.contains("cut short"), "{e}");
    let e = decode_frame(&data, 20, 13).unwrap_err();
    assert!(e.contains("is 20x12, Columns x Rows say 20x13"), "{e}");
    assert_eq!(decode_frame(&data, 20, 12).unwrap().samples.len(), 240);
}
