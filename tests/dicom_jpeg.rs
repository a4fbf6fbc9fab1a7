//! DICOM JPEG Extended (Process 2 & 4, 1.2.840.10008.1.2.4.51), 8 and
//! 12-bit, read by precast's own decoder (`formats::dicom::jpeg`) against
//! an independent one: tests/data/jpeg_extended holds files DCMTK's
//! dcmcjpeg encoded, each beside the pixels DCMTK's dcmdjpeg (the IJG
//! library) decodes from it (scripts/make_jpeg_extended.py). The cases: a
//! 12-bit image whose sides are not multiples of 8, a 12-bit multi-frame
//! file at quality 50 whose frames span several fragments, and an 8-bit
//! extended-process image.

use std::path::{Path, PathBuf};

use precast::formats;

fn data(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/jpeg_extended")
        .join(name)
}

/// Each file decodes to DCMTK's pixels within one level in any sample, and
/// one level off in no more samples than pydicom's decoder is
/// (libjpeg_off.tsv, written with the files). The JPEG standard leaves the
/// inverse DCT's rounding to the decoder (T.81 A.3.3, with the accuracy of
/// IEEE 1180, whose peak error is one level): precast evaluates it in f64,
/// the IJG library in scaled integers, pydicom's libjpeg otherwise again,
/// so established decoders disagree by one in a few per cent of samples. A
/// decoding error (a wrong table, block order or coefficient) shows as
/// tens of levels over whole blocks.
#[test]
fn jpeg_extended_matches_dcmtk() {
    let limits = std::fs::read_to_string(data("libjpeg_off.tsv")).unwrap();
    let limit = |name: &str| -> usize {
        limits
            .lines()
            .filter(|l| !l.starts_with('#'))
            .find_map(|l| l.strip_prefix(&format!("{name}\t")))
            .and_then(|n| n.trim().parse().ok())
            .unwrap_or_else(|| panic!("libjpeg_off.tsv has no {name}"))
    };
    for (name, dims, bits) in [
        ("gray12_37x21", [37, 21, 1], 12),
        ("gray12_q50_frames", [20, 24, 3], 12),
        ("gray8_extended", [29, 16, 1], 8),
    ] {
        let v = formats::load_path(&data(&format!("{name}.dcm"))).unwrap();
        let r = formats::npy::load(&data(&format!("{name}.dcmtk.npy"))).unwrap();
        assert_eq!(v.dims, dims, "{name}");
        // The reference is (frames, rows, cols) in C order: x fastest.
        assert_eq!(r.dims, dims, "{name}");
        let n = v.samples.len();
        let mut off = 0;
        let mut worst = 0.0f64;
        let mut top = 0.0f64;
        for i in 0..n {
            let d = (v.value(i) - r.value(i)).abs();
            worst = worst.max(d);
            top = top.max(v.value(i));
            if d > 0.0 {
                off += 1;
            }
        }
        assert!(worst <= 1.0, "{name}: a sample differs by {worst}");
        let most = limit(name);
        assert!(
            off <= most,
            "{name}: {off} of {n} samples differ by one (pydicom's: {most})"
        );
        // The image spans its precision's range (so an 8-bit decode of the
        // 12-bit data would not pass).
        assert!(
            top > f64::from(1u32 << (bits - 1)),
            "{name}: largest sample {top}"
        );
        eprintln!("{name}: {off} of {n} samples one level off DCMTK's (pydicom's: {most})");
    }
}

/// A JPEG Extended file cut short, or with a byte of its entropy-coded
/// data changed, is an error naming the file (or decodes to some image),
/// never a panic.
#[test]
fn damaged_jpeg_extended_is_an_error() {
    let good = std::fs::read(data("gray12_37x21.dcm")).unwrap();
    let dir = std::env::temp_dir().join(format!("precast-jpegx-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cut.dcm");
    std::fs::write(&path, &good[..good.len() - 600]).unwrap();
    let e = formats::load_path(&path).unwrap_err().to_string();
    assert!(e.contains("cut.dcm"), "{e}");
    // Every 7th byte of the last 1500 flipped in turn.
    for at in (good.len() - 1500..good.len()).step_by(7) {
        let mut bad = good.clone();
        bad[at] ^= 0x5A;
        std::fs::write(&path, &bad).unwrap();
        if let Err(e) = formats::load_path(&path) {
            assert!(e.to_string().contains("cut.dcm"), "{e}");
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}
