//! Integration tests for the NRRD and NIfTI-1 readers and writers: round
//! trips and hand-written files (bad inputs: `formats_nrrd_nifti_errors.rs`).
//!
//! Round trips use a pattern whose bytes all differ (so byte-order and
//! offset mistakes show) and anisotropic spacing; hand-written files check
//! the readers against the specs rather than against our own writers
//! (NRRD: teem.sourceforge.net/nrrd/format.html; NIfTI-1: nifti1.h). Bad
//! inputs are written to a fresh folder under `std::env::temp_dir()`, and
//! every error test checks the variant and that the message names the file
//! and the problem.

mod common;
use common::files::{data_dir, pattern, temp_dir};
#[path = "common/nrrd_nifti.rs"]
#[allow(dead_code)]
mod nrrd_nifti;
use nrrd_nifti::*;

use precast::formats::{mhd, nifti, nrrd, read_path};

// ------------------------------------------------------------- round trips

#[test]
fn nrrd_round_trips() {
    // Guards: writer and reader agree for every NRRD layout we write.
    let dir = temp_dir("nrrd_round_trips");
    for bits in [8u8, 16] {
        let vol = pattern([5, 4, 3], bits, SPACING);
        for gz in [false, true] {
            for ext in ["nrrd", "nhdr", "NHDR"] {
                let path = dir.join(format!("v{bits}{gz}.{ext}"));
                nrrd::write(&path, &vol, gz).unwrap();
                let back = nrrd::read(&path).unwrap();
                assert_eq!(back, vol, "{}", path.display());
                assert_eq!(back.spacing, SPACING);
                assert_eq!(read_path(&path).unwrap(), vol);
                let detached = ext.eq_ignore_ascii_case("nhdr");
                let data = dir.join(format!("v{bits}{gz}.{}", if gz { "raw.gz" } else { "raw" }));
                assert_eq!(data.exists(), detached, "{}", data.display());
                let text = std::fs::read(&path).unwrap();
                let has = |s: &str| text.windows(s.len()).any(|w| w == s.as_bytes());
                assert!(has(if gz {
                    "encoding: gzip\n"
                } else {
                    "encoding: raw\n"
                }));
                assert_eq!(has("data file: "), detached);
                if detached {
                    let _ = std::fs::remove_file(&data);
                }
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nrrd_hand_written_variants() {
    // Guards: headers as other tools write them (both byte orders, type
    // aliases, comments, key/values, CRLF, space directions, skips).
    let dir = temp_dir("nrrd_variants");
    let vals: Vec<u16> = (0..24).map(|i| 0x0102 * i + 3).collect();
    let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let common = "dimension: 3\nsizes: 4 3 2\n";
    let cases: Vec<(&str, String, Vec<u8>)> = vec![
        (
            "be_raw.nrrd",
            format!("NRRD0004\ntype: unsigned short\n{common}endian: big\nencoding: raw\n"),
            be.clone(),
        ),
        (
            "le_raw.nrrd",
            format!("NRRD0001\ntype: uint16_t\n{common}endian: little\nencoding: raw\n"),
            le.clone(),
        ),
        (
            "be_gz.nrrd",
            format!("NRRD0005\ntype: ushort\n{common}endian: big\nencoding: gzip\n"),
            gzip(&be),
        ),
        (
            "le_gz.nrrd",
            format!("NRRD0003\ntype: uint16\n{common}endian: LITTLE\nencoding: gz\n"),
            gzip(&le),
        ),
    ];
    for (name, header, data) in &cases {
        let v = nrrd::read(&nrrd_file(&dir, name, header, data)).unwrap();
        assert_eq!(v.dims, [4, 3, 2], "{name}");
        assert_eq!(v.bits, 16, "{name}");
        assert_eq!(v.spacing, [1.0; 3], "{name}");
        assert_eq!(v.data, vals, "{name}");
    }

    // Comments, key/value pairs, CRLF, case-insensitive fields, space
    // directions (spacing = vector length) and a byte skip.
    let mut bytes = b"NRRD0004\r\n# made by hand\r\ncontent: my:=thing\r\nType: uchar\r\n\
        dimension: 3\r\nspace dimension: 3\r\nsizes: 4 3 2\r\nmodality:=CT\r\n\
        space directions: (0,-1,0) (0.375,0,0.5) (-2,0,1.5)\r\nspace origin: (1,2,3)\r\n\
        kinds: domain domain domain\r\nbyte skip: 3\r\nencoding: raw\r\n\r\n"
        .to_vec();
    bytes.extend_from_slice(&[9, 9, 9]);
    bytes.extend((0..24u8).map(|i| i * 10));
    let v = nrrd::read(&put(&dir, "crlf.nrrd", &bytes)).unwrap();
    assert_eq!(v.bits, 8);
    assert_eq!(v.spacing, [1.0, 0.625, 2.5]);
    assert_eq!(v.data, (0..24u16).map(|i| i * 10).collect::<Vec<_>>());
    // Directions that are not orthogonal are a shear no rigid placement
    // renders: refused with the field and the numbers.
    let at = bytes.windows(10).position(|w| w == b"(-2,0,1.5)").unwrap();
    let mut sheared = bytes.clone();
    sheared.splice(at..at + 10, b"(0,0,2.5)".iter().copied());
    let e = nrrd::read(&put(&dir, "sheared.nrrd", &sheared)).unwrap_err();
    let text = e.to_string();
    assert!(
        text.contains("space directions")
            && text.contains("0.800000")
            && text.contains("sheared.nrrd"),
        "{text}"
    );

    // Detached header in another folder, line skip then byte skip, no
    // blank line at the end.
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let mut data = b"first line\nsecond\n##".to_vec();
    data.extend_from_slice(&be);
    put(&dir, "sub/d.dat", &data);
    let header = "NRRD0004\ntype: uint16\ndimension: 3\nsizes: 4 3 2\nspacings: 1 0.5 2.5\n\
                  endian: big\nencoding: raw\ndatafile: sub/d.dat\nline skip: 2\nbyte skip: 2";
    let v = nrrd::read(&put(&dir, "det.nhdr", header.as_bytes())).unwrap();
    assert_eq!((v.data.clone(), v.spacing), (vals.clone(), SPACING));
    // byte skip -1: the data is the last bytes of the data file.
    let header = header.replace("line skip: 2\nbyte skip: 2", "byte skip: -1");
    let v = nrrd::read(&put(&dir, "tail.nhdr", header.as_bytes())).unwrap();
    assert_eq!(v.data, vals);
    // gzip with a byte skip: skipped in the decompressed stream.
    let mut skipped = vec![0xAA; 5];
    skipped.extend_from_slice(&le);
    let header =
        format!("NRRD0004\ntype: uint16\n{common}endian: little\nencoding: gzip\nbyte skip: 5\n");
    let v = nrrd::read(&nrrd_file(&dir, "gzskip.nrrd", &header, &gzip(&skipped))).unwrap();
    assert_eq!(v.data, vals);
    // Concatenated gzip members are one stream.
    let mut two = gzip(&le[..10]);
    two.extend_from_slice(&gzip(&le[10..]));
    let header = format!("NRRD0004\ntype: uint16\n{common}endian: little\nencoding: gzip\n");
    let v = nrrd::read(&nrrd_file(&dir, "members.nrrd", &header, &two)).unwrap();
    assert_eq!(v.data, vals);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nifti_round_trips() {
    // Guards: writer and reader agree for .nii and .nii.gz, 8 and 16 bits.
    let dir = temp_dir("nifti_round_trips");
    for bits in [8u8, 16] {
        let vol = pattern([5, 4, 3], bits, SPACING);
        for name in ["v.nii", "v.nii.gz", "V.NII.GZ"] {
            let path = dir.join(format!("{bits}{name}"));
            nifti::write(&path, &vol).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            let gz = name.to_ascii_lowercase().ends_with(".gz");
            assert_eq!(bytes[..2] == [0x1f, 0x8b], gz, "{name}");
            if !gz {
                assert_eq!(bytes.len() as u64, 352 + 60 * u64::from(bits / 8));
            }
            let back = nifti::read(&path).unwrap();
            assert_eq!(back, vol, "{}", path.display());
            assert_eq!(back.spacing, SPACING);
            assert_eq!(read_path(&path).unwrap(), vol);
        }
    }
    // A spacing that is not an exact f32 reads back as the same decimal.
    let vol = pattern([2, 2, 2], 8, [3.2, 0.1, 1.0 / 3.0]);
    nifti::write(&dir.join("dec.nii"), &vol).unwrap();
    let back = nifti::read(&dir.join("dec.nii")).unwrap();
    assert_eq!(back.spacing[..2], [3.2, 0.1]);
    assert_eq!(back.spacing[2] as f32, (1.0f64 / 3.0) as f32);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn nifti_hand_written_variants() {
    // Guards: files from other writers: big endian, 4-D with one volume,
    // extensions before vox_offset, identity or NaN (= none) scaling.
    let dir = temp_dir("nifti_variants");
    let vals: Vec<u16> = (0..24).map(|i| 0x0102 * i + 3).collect();
    let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let mut h16 = Nii::good();
    (h16.datatype, h16.bitpix) = (512, 16);

    let mut big = h16.clone();
    big.big_endian = true;
    let v = nifti::read(&put(&dir, "be.nii", &big.bytes(&be))).unwrap();
    assert_eq!((v.dims, v.bits, v.spacing), ([4, 3, 2], 16, SPACING));
    assert_eq!(v.data, vals);
    let v = nifti::read(&put(&dir, "be.nii.gz", &gzip(&big.bytes(&be)))).unwrap();
    assert_eq!(v.data, vals);
    let v = nifti::read(&put(&dir, "le.nii", &h16.bytes(&le))).unwrap();
    assert_eq!(v.data, vals);

    let mut odd = h16.clone();
    odd.dim[0] = 4;
    odd.dim[4] = 1;
    odd.dim[5] = 7; // beyond dim[0]: ignored
    odd.vox_offset = 368.0;
    odd.slope = 1.0;
    let v = nifti::read(&put(&dir, "odd.nii", &odd.bytes(&le))).unwrap();
    assert_eq!(v.data, vals);
    let v = nifti::read(&put(&dir, "odd.nii.gz", &gzip(&odd.bytes(&le)))).unwrap();
    assert_eq!(v.data, vals);
    let mut nan = Nii::good();
    (nan.slope, nan.inter) = (f32::NAN, f32::NAN);
    let u8s: Vec<u8> = (0..24).collect();
    let v = nifti::read(&put(&dir, "nan.nii", &nan.bytes(&u8s))).unwrap();
    assert_eq!(v.data, (0..24).collect::<Vec<u16>>());
    // Content decides gzip, not the name.
    let v = nifti::read(&put(&dir, "named.nii", &gzip(&nan.bytes(&u8s)))).unwrap();
    assert_eq!(v.bits, 8);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shipped_ct_round_trips() {
    // Guards: a real 16-bit CT survives NRRD (raw, gzip, detached) and
    // NIfTI (.nii, .nii.gz) unchanged, spacing 3.2 3.2 1.5 included.
    let dir = temp_dir("shipped_ct");
    let ct = mhd::read(&data_dir().join("headsq_64x64x93_u16le.mhd")).unwrap();
    assert_eq!((ct.dims, ct.spacing), ([64, 64, 93], [3.2, 3.2, 1.5]));
    for (name, gz) in [
        ("ct.nrrd", false),
        ("ctz.nrrd", true),
        ("ct.nhdr", false),
        ("ctz.nhdr", true),
    ] {
        let path = dir.join(name);
        nrrd::write(&path, &ct, gz).unwrap();
        assert_eq!(read_path(&path).unwrap(), ct, "{name}");
    }
    for name in ["ct.nii", "ct.nii.gz"] {
        let path = dir.join(name);
        nifti::write(&path, &ct).unwrap();
        assert_eq!(read_path(&path).unwrap(), ct, "{name}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
