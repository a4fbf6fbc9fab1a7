//! Integration tests for the NIfTI-1 reader on bad inputs (nifti1.h is the
//! spec; NRRD's bad inputs, gzip bombs and the format round trips are in
//! `formats_nrrd_nifti_errors.rs`). Bad inputs are written to a fresh
//! folder under `std::env::temp_dir()`, and every error test checks the
//! variant and that the message names the file and the problem.

mod common;
use common::files::{assert_format, assert_io, temp_dir};
#[path = "common/nrrd_nifti.rs"]
#[allow(dead_code)]
mod nrrd_nifti;
use nrrd_nifti::*;

use precast::formats::{nifti, read_path};
use precast::volume::Volume;

#[test]
fn nifti_bad_inputs() {
    // Guards: every malformed NIfTI gives a clear error naming the file and
    // the problem, never a panic or a wrong image.
    let dir = temp_dir("nifti_bad");
    let read = |name: &str| nifti::read(&dir.join(name)).unwrap_err();
    let d24: Vec<u8> = (0..24).collect();
    let bad = |name: &str, h: &Nii, needles: &[&str]| {
        put(&dir, name, &h.bytes(&d24));
        assert_format(read(name), name, needles);
        // The same inside gzip.
        let gz = format!("{name}.gz");
        put(&dir, &gz, &gzip(&h.bytes(&d24)));
        assert_format(read(&gz), &gz, needles);
    };
    let with = |f: &dyn Fn(&mut Nii)| {
        let mut h = Nii::good();
        f(&mut h);
        h
    };

    // Baseline sanity: the good header reads.
    put(&dir, "good.nii", &Nii::good().bytes(&d24));
    assert_eq!(nifti::read(&dir.join("good.nii")).unwrap().spacing, SPACING);

    // Neither NIfTI-1 nor NIfTI-2; a NIfTI-1 body claiming 540 bytes fails as NIfTI-2.
    bad(
        "size.nii",
        &with(&|h| h.sizeof_hdr = 349),
        &["sizeof_hdr is 349", "not a NIfTI file"],
    );
    bad("nifti2.nii", &with(&|h| h.sizeof_hdr = 540), &["NIfTI-2"]);
    bad("magic.nii", &with(&|h| h.magic = *b"n+2\0"), &["bad magic"]);
    bad(
        "nomagic.nii",
        &with(&|h| h.magic = [0; 4]),
        &["bad magic", "ANALYZE"],
    );
    bad(
        "ni1.nii",
        &with(&|h| h.magic = *b"ni1\0"),
        &["ni1", "two-file"],
    );

    // Dimensions.
    bad("dim2.nii", &with(&|h| h.dim[0] = 2), &["dim[0] = 2", "3-D"]);
    bad(
        "dim4.nii",
        &with(&|h| (h.dim[0], h.dim[4]) = (4, 3)),
        &["dim[0] = 4 with dim[4] = 3 volumes", "frame = N"],
    );
    bad("dimzero.nii", &with(&|h| h.dim[2] = 0), &["dim[2] = 0"]);
    bad("dimneg.nii", &with(&|h| h.dim[1] = -5), &["dim[1] = -5"]);
    bad(
        "dimhuge.nii",
        &with(&|h| h.dim[1..4].fill(i16::MAX)),
        &["exceed"],
    );

    // Datatype and bitpix.
    bad(
        "int64.nii",
        &with(&|h| (h.datatype, h.bitpix) = (1024, 64)),
        &["unsupported NIfTI datatype 1024 (int64)"],
    );
    bad(
        "complex.nii",
        &with(&|h| (h.datatype, h.bitpix) = (32, 64)),
        &["unsupported NIfTI datatype 32 (complex64)"],
    );
    // float32 with only 24 bytes of data: the length check names the type size.
    bad(
        "float.nii",
        &with(&|h| (h.datatype, h.bitpix) = (16, 32)),
        &["truncated", "of 4 bytes"],
    );
    bad(
        "bitpix.nii",
        &with(&|h| h.datatype = 512),
        &["bitpix 8", "datatype 512"],
    );

    // Spacing.
    bad(
        "pixneg.nii",
        &with(&|h| h.pixdim[2] = -1.0),
        &["pixdim[2] = -1"],
    );
    bad(
        "pixnan.nii",
        &with(&|h| h.pixdim[3] = f32::NAN),
        &["pixdim[3] = NaN"],
    );
    bad(
        "pixzero.nii",
        &with(&|h| h.pixdim[1] = 0.0),
        &["pixdim[1] = 0"],
    );

    // vox_offset.
    bad(
        "off100.nii",
        &with(&|h| h.vox_offset = 100.0),
        &["vox_offset 100", ">= 352"],
    );
    bad(
        "offfrac.nii",
        &with(&|h| h.vox_offset = 352.5),
        &["vox_offset 352.5"],
    );
    bad(
        "offnan.nii",
        &with(&|h| h.vox_offset = f32::NAN),
        &["vox_offset NaN"],
    );
    let far = with(&|h| h.vox_offset = 1.0e6);
    let mut bytes = far.bytes(&[]);
    bytes.truncate(352);
    bytes.extend_from_slice(&d24);
    put(&dir, "far.nii", &bytes);
    assert_format(
        read("far.nii"),
        "far.nii",
        &["vox_offset 1000000 is beyond the end of the file (376 bytes)"],
    );
    put(&dir, "far.nii.gz", &gzip(&bytes));
    assert_format(
        read("far.nii.gz"),
        "far.nii.gz",
        &["vox_offset 1000000 is beyond the end of the decompressed data (376 bytes)"],
    );

    // Scaling.
    // Scaling is kept as the rescale, so reading without a window refuses
    // it (the values are no longer the stored bytes) and quotes the range.
    let scaling = "need an explicit value window";
    bad(
        "slope.nii",
        &with(&|h| h.slope = 2.0),
        &[scaling, "slope 2 and intercept 0", "0 ..= 46"],
    );
    bad(
        "inter.nii",
        &with(&|h| (h.slope, h.inter) = (1.0, -1024.0)),
        &[scaling, "-1024"],
    );

    // Data of the wrong length.
    let good = Nii::good();
    put(&dir, "short.nii", &good.bytes(&d24[..23]));
    assert_format(
        read("short.nii"),
        "short.nii",
        &["truncated", "expected 376 bytes"],
    );
    put(&dir, "long.nii", &good.bytes(&[1u8; 25]));
    assert_format(read("long.nii"), "long.nii", &["longer than expected"]);
    put(&dir, "short.nii.gz", &gzip(&good.bytes(&d24[..23])));
    assert_format(
        read("short.nii.gz"),
        "short.nii.gz",
        &["truncated", "decompresses to 23 bytes"],
    );
    put(&dir, "long.nii.gz", &gzip(&good.bytes(&[1u8; 25])));
    assert_format(
        read("long.nii.gz"),
        "long.nii.gz",
        &["longer than expected"],
    );

    // Too short for a header; corrupt gzip.
    put(&dir, "tiny.nii", &good.bytes(&[])[..100]);
    assert_format(read("tiny.nii"), "tiny.nii", &["100 bytes", "348-byte"]);
    put(&dir, "empty.nii", b"");
    assert_format(read("empty.nii"), "empty.nii", &["0 bytes", "348-byte"]);
    put(&dir, "tiny.nii.gz", &gzip(&good.bytes(&[])[..100]));
    assert_format(
        read("tiny.nii.gz"),
        "tiny.nii.gz",
        &["100 bytes", "348-byte"],
    );
    let whole = gzip(&good.bytes(&d24));
    put(&dir, "cut.nii.gz", &whole[..whole.len() - 12]);
    assert_format(read("cut.nii.gz"), "cut.nii.gz", &["gzip"]);
    let mut junk = vec![0x1f, 0x8b];
    junk.extend_from_slice(&[0x55; 400]);
    put(&dir, "junk.nii.gz", &junk);
    assert_format(read("junk.nii.gz"), "junk.nii.gz", &["gzip", "corrupt"]);

    // Missing file, through read_path too.
    assert_io(
        read("absent.nii"),
        "absent.nii",
        std::io::ErrorKind::NotFound,
    );
    assert_io(
        read_path(&dir.join("absent.Nii.Gz")).unwrap_err(),
        "absent.Nii.Gz",
        std::io::ErrorKind::NotFound,
    );
    // Writer limits.
    let wide = Volume::new([40_000, 1, 1], [1.0; 3], 8, vec![0; 40_000]).unwrap();
    assert_format(
        nifti::write(&dir.join("wide.nii"), &wide).unwrap_err(),
        "wide.nii",
        &["32767"],
    );
    let fine = Volume::new([1, 1, 1], [1e-50, 1.0, 1.0], 8, vec![0]).unwrap();
    assert_format(
        nifti::write(&dir.join("fine.nii"), &fine).unwrap_err(),
        "fine.nii",
        &["f32"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}
