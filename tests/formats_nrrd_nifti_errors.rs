//! Integration tests for the NRRD and NIfTI-1 readers on bad inputs (the
//! NIfTI-specific malformed headers are in `formats_nifti_errors.rs`).
//!
//! Round trips use a pattern whose bytes all differ (so byte-order and
//! offset mistakes show) and anisotropic spacing; hand-written files check
//! the readers against the specs rather than against our own writers
//! (NRRD: teem.sourceforge.net/nrrd/format.html; NIfTI-1: nifti1.h). Bad
//! inputs are written to a fresh folder under `std::env::temp_dir()`, and
//! every error test checks the variant and that the message names the file
//! and the problem.

mod common;
use common::files::{assert_format, assert_io, temp_dir};
#[path = "common/nrrd_nifti.rs"]
#[allow(dead_code)]
mod nrrd_nifti;
use nrrd_nifti::*;

use std::path::Path;

use precast::formats::{nifti, nrrd, read_path};

// ------------------------------------------------------------ bad inputs

#[test]
fn nrrd_bad_inputs() {
    // Guards: every malformed NRRD gives a clear error naming the file and
    // the problem, never a panic or a wrong image.
    let dir = temp_dir("nrrd_bad");
    let read = |name: &str| nrrd::read(&dir.join(name)).unwrap_err();
    let d24 = [7u8; 24];
    let bad = |name: &str, header: &str, needles: &[&str]| {
        nrrd_file(&dir, name, header, &d24);
        assert_format(read(name), name, needles);
    };

    // Baseline sanity: the good header reads.
    let p = nrrd_file(&dir, "good.nrrd", GOOD, &d24);
    assert_eq!(nrrd::read(&p).unwrap().data, vec![7; 24]);

    // Magic.
    bad(
        "magic.nrrd",
        &GOOD.replace("NRRD0004", "NRRX0004"),
        &["bad magic", "NRRX0004"],
    );
    bad(
        "version.nrrd",
        &GOOD.replace("NRRD0004", "NRRD0009"),
        &["unsupported NRRD version"],
    );
    put(&dir, "empty.nrrd", b"");
    assert_format(read("empty.nrrd"), "empty.nrrd", &["bad magic"]);
    put(&dir, "png.nrrd", b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR");
    assert_format(read("png.nrrd"), "png.nrrd", &["bad magic"]);

    // Dimension and sizes.
    bad(
        "dim2.nrrd",
        &good_with("dimension", "dimension: 2"),
        &["dimension: 2", "3-D"],
    );
    bad(
        "nodim.nrrd",
        &good_with("dimension", ""),
        &["missing 'dimension'"],
    );
    bad(
        "size0.nrrd",
        &good_with("sizes", "sizes: 4 0 2"),
        &["sizes", "'0'"],
    );
    bad(
        "sizeneg.nrrd",
        &good_with("sizes", "sizes: 4 -3 2"),
        &["sizes", "'-3'"],
    );
    bad(
        "size2.nrrd",
        &good_with("sizes", "sizes: 4 3"),
        &["expected 3 values", "found 2"],
    );
    bad(
        "nosizes.nrrd",
        &good_with("sizes", ""),
        &["missing 'sizes'"],
    );
    let t = std::time::Instant::now();
    bad(
        "sizemax.nrrd",
        &good_with("sizes", "sizes: 4294967295 4294967295 4294967295"),
        &["exceed"],
    );
    bad(
        "sizebig.nrrd",
        &good_with("sizes", "sizes: 100000 100000 100000"),
        &["exceed"],
    );
    bad(
        "size33.nrrd",
        &good_with("sizes", "sizes: 4294967296 1 1"),
        &["'4294967296'"],
    );
    assert!(t.elapsed().as_secs() < 2);

    // Type.
    bad(
        "int64.nrrd",
        &good_with("type", "type: int64"),
        &[
            "unsupported NRRD type int64",
            "uint8, int8, uint16, int16, int32, uint32, float and double",
        ],
    );
    bad(
        "block.nrrd",
        &good_with("type", "type: block"),
        &["unsupported NRRD type block"],
    );
    bad(
        "float.nrrd",
        &good_with("type", "type: float"),
        &["missing 'endian' field (required for 4-byte data)"],
    );
    bad("notype.nrrd", &good_with("type", ""), &["missing 'type'"]);

    // Encoding and endianness.
    bad(
        "zstd.nrrd",
        &good_with("encoding", "encoding: zstd"),
        &["unknown encoding zstd"],
    );
    for e in ["ascii", "hex", "bzip2"] {
        let name = format!("{e}.nrrd");
        let msg = format!("unsupported encoding {e}");
        bad(
            &name,
            &good_with("encoding", &format!("encoding: {e}")),
            &[&msg],
        );
    }
    bad(
        "noenc.nrrd",
        &good_with("encoding", ""),
        &["missing 'encoding'"],
    );
    bad(
        "noendian.nrrd",
        &good_with("type", "type: uint16"),
        &["missing 'endian'", "2-byte data"],
    );
    bad(
        "endian.nrrd",
        &good_with("type", "type: uint16\nendian: middle"),
        &["endian: middle"],
    );

    // Spacing.
    bad(
        "spneg.nrrd",
        &good_with("spacings", "spacings: 1 -1 1"),
        &["spacings", "'-1'"],
    );
    bad(
        "spnan.nrrd",
        &good_with("spacings", "spacings: 1 nan 1"),
        &["spacings", "'nan'"],
    );
    bad(
        "spzero.nrrd",
        &good_with("spacings", "spacings: 0 1 1"),
        &["spacings", "'0'"],
    );
    bad(
        "spnone.nrrd",
        &good_with("spacings", "space directions: (1,0,0) none (0,0,1)"),
        &["space directions", "'none'"],
    );
    bad(
        "spvec0.nrrd",
        &good_with("spacings", "space directions: (1,0,0) (0,0,0) (0,0,1)"),
        &["space directions", "length 0"],
    );
    bad(
        "spboth.nrrd",
        &good_with(
            "spacings",
            "spacings: 1 1 1\nspace directions: (1,0,0) (0,1,0) (0,0,1)",
        ),
        &["both", "space directions"],
    );

    // Malformed lines.
    bad(
        "dup.nrrd",
        &good_with("sizes", "sizes: 4 3 2\nSizes: 4 3 2"),
        &["duplicate field 'sizes'"],
    );
    bad(
        "nocolon.nrrd",
        &good_with("sizes", "sizes = 4 3 2"),
        &["line 4", "field: value"],
    );
    let mut bytes = b"NRRD0004\ntype: uint8\ncontent: caf".to_vec();
    bytes.extend_from_slice(&[0xE9, 0xFF, b'\n']);
    bytes.extend_from_slice(GOOD.split_once("uint8\n").unwrap().1.as_bytes());
    bytes.push(b'\n');
    bytes.extend_from_slice(&d24);
    put(&dir, "latin1.nrrd", &bytes);
    assert_format(
        read("latin1.nrrd"),
        "latin1.nrrd",
        &["line 3", "not valid UTF-8"],
    );
    let mut junk = b"NRRD0004\n".to_vec();
    junk.extend(std::iter::repeat_n(b'A', 3 << 20));
    put(&dir, "junk.nrrd", &junk);
    assert_format(read("junk.nrrd"), "junk.nrrd", &["first 1048576 bytes"]);
    put(&dir, "noblank.nrrd", GOOD.as_bytes());
    assert_format(
        read("noblank.nrrd"),
        "noblank.nrrd",
        &["no 'data file'", "blank line"],
    );

    // Raw data of the wrong length (expected: header, blank line, 24 bytes).
    let header_len = GOOD.len() + 1;
    nrrd_file(&dir, "short.nrrd", GOOD, &d24[..23]);
    let expected = format!("expected {} bytes", header_len + 24);
    assert_format(read("short.nrrd"), "short.nrrd", &["truncated", &expected]);
    nrrd_file(&dir, "long.nrrd", GOOD, &[7u8; 25]);
    assert_format(
        read("long.nrrd"),
        "long.nrrd",
        &["longer than expected", &expected],
    );

    // Skips.
    bad(
        "bs.nrrd",
        &good_with("encoding", "encoding: raw\nbyte skip: -2"),
        &["byte skip: -2"],
    );
    bad(
        "ls.nrrd",
        &good_with("encoding", "encoding: raw\nline skip: x"),
        &["line skip: x"],
    );
    bad(
        "lsend.nrrd",
        &good_with("encoding", "encoding: raw\nline skip: 5"),
        &["line skip: 5", "past the end"],
    );

    // Gzip: corrupt, truncated, too short, byte skip -1.
    let gz_header = good_with("encoding", "encoding: gzip");
    nrrd_file(
        &dir,
        "corrupt.nrrd",
        &gz_header,
        b"this is not gzip data at all",
    );
    assert_format(read("corrupt.nrrd"), "corrupt.nrrd", &["gzip", "corrupt"]);
    let mut flipped = gzip(&(0..24).collect::<Vec<u8>>());
    flipped[12] ^= 0xFF;
    nrrd_file(&dir, "flipped.nrrd", &gz_header, &flipped);
    assert_format(read("flipped.nrrd"), "flipped.nrrd", &["gzip"]);
    let whole = gzip(&d24);
    nrrd_file(&dir, "cut.nrrd", &gz_header, &whole[..whole.len() / 2]);
    assert_format(read("cut.nrrd"), "cut.nrrd", &["gzip", "truncated"]);
    nrrd_file(&dir, "gzshort.nrrd", &gz_header, &gzip(&d24[..20]));
    assert_format(
        read("gzshort.nrrd"),
        "gzshort.nrrd",
        &[
            "gzip data is truncated",
            "24 bytes",
            "decompresses to 20 bytes",
        ],
    );
    nrrd_file(&dir, "gzlong.nrrd", &gz_header, &gzip(&[7u8; 30]));
    assert_format(
        read("gzlong.nrrd"),
        "gzlong.nrrd",
        &["gzip data is longer than expected"],
    );
    let mut trailing = gzip(&d24);
    trailing.extend_from_slice(b"junk");
    nrrd_file(&dir, "trailing.nrrd", &gz_header, &trailing);
    assert_format(read("trailing.nrrd"), "trailing.nrrd", &["gzip"]);
    bad(
        "gzend.nrrd",
        &good_with("encoding", "encoding: gzip\nbyte skip: -1"),
        &["byte skip: -1", "gzip"],
    );

    // Detached data: missing, multi-file, wrong length (names the data file).
    put(
        &dir,
        "gone.nhdr",
        good_with("encoding", "encoding: raw\ndata file: gone.raw").as_bytes(),
    );
    assert_io(read("gone.nhdr"), "gone.raw", std::io::ErrorKind::NotFound);
    put(
        &dir,
        "list.nhdr",
        good_with("encoding", "encoding: raw\ndata file: LIST").as_bytes(),
    );
    assert_format(read("list.nhdr"), "list.nhdr", &["LIST", "not supported"]);
    put(&dir, "d23.raw", &d24[..23]);
    put(
        &dir,
        "d23.nhdr",
        good_with("encoding", "encoding: raw\ndata file: d23.raw").as_bytes(),
    );
    assert_format(
        read("d23.nhdr"),
        "d23.raw",
        &["truncated", "expected 24 bytes", "has 23 bytes"],
    );
    put(
        &dir,
        "gz23.nhdr",
        good_with("encoding", "encoding: gzip\ndata file: d23.raw").as_bytes(),
    );
    assert_format(read("gz23.nhdr"), "d23.raw", &["gzip"]);

    // Missing header; read_path dispatches .nrrd and .nhdr here.
    assert_io(
        read("absent.nrrd"),
        "absent.nrrd",
        std::io::ErrorKind::NotFound,
    );
    assert_format(
        read_path(&dir.join("dim2.nrrd")).unwrap_err(),
        "dim2.nrrd",
        &["dimension"],
    );
    assert_io(
        read_path(&dir.join("absent.NHDR")).unwrap_err(),
        "absent.NHDR",
        std::io::ErrorKind::NotFound,
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn gzip_bombs_are_capped() {
    // Guards: a small file that inflates far beyond the declared size is
    // refused quickly, without inflating (or allocating) all of it.
    let dir = temp_dir("gzip_bomb");
    let zeros = vec![0u8; 64 << 20];
    let bomb = gzip(&zeros);
    assert!(bomb.len() < 1 << 20);
    let header = good_with("encoding", "encoding: gzip");
    nrrd_file(&dir, "bomb.nrrd", &header, &bomb);
    let mut nii = Nii::good().bytes(&[]);
    nii.extend_from_slice(&zeros);
    put(&dir, "bomb.nii.gz", &gzip(&nii));
    let t = std::time::Instant::now();
    assert_format(
        nrrd::read(&dir.join("bomb.nrrd")).unwrap_err(),
        "bomb.nrrd",
        &["longer than expected"],
    );
    assert_format(
        nifti::read(&dir.join("bomb.nii.gz")).unwrap_err(),
        "bomb.nii.gz",
        &["longer than expected"],
    );
    // Inflating the full 64 MiB twice would take far longer than this.
    assert!(t.elapsed().as_millis() < 500, "{:?}", t.elapsed());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn read_path_names_the_new_formats() {
    // Guards: an unknown extension says which ones are supported.
    let err = read_path(Path::new("volume.vtk")).unwrap_err();
    assert_format(
        err,
        "volume.vtk",
        &[".nrrd", ".nhdr", ".nii.gz", "raw parameters"],
    );
}

/// The head CT renders identically from its MetaImage file and from NRRD and
/// NIfTI copies (same voxels, same spacing, so the same image on the GPU).
#[test]
fn head_ct_renders_the_same_from_every_format() {
    let dir = std::env::temp_dir().join(format!("precast-formats-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol =
        precast::formats::mhd::read(&root.join("scenes/data/headsq_64x64x93_u16le.mhd")).unwrap();
    precast::formats::nrrd::write(&dir.join("head.nrrd"), &vol, true).unwrap();
    precast::formats::nifti::write(&dir.join("head.nii.gz"), &vol).unwrap();
    let scene_text = std::fs::read_to_string(root.join("scenes/head_ct.toml")).unwrap();
    let render = |path: &str| {
        let text = scene_text.replace("data/headsq_64x64x93_u16le.mhd", path);
        let scene = precast::scene::Scene::parse(
            &text,
            std::path::Path::new("head"),
            root.join("scenes").as_path(),
        )
        .unwrap();
        let mut r =
            precast::render::Renderer::new(&scene, precast::render::Backend::Cpu, None).unwrap();
        let o = precast::params::RenderOptions {
            width: 24,
            height: 24,
            step: 1.0,
            ..scene.render.clone()
        };
        r.render(&scene.camera, &o).unwrap().image.data
    };
    let mhd = render("data/headsq_64x64x93_u16le.mhd");
    assert!(mhd.iter().any(|&v| v > 10.0), "the head must be visible");
    for copy in ["head.nrrd", "head.nii.gz"] {
        let p = dir.join(copy);
        assert_eq!(
            render(p.to_str().unwrap()),
            mhd,
            "{copy} renders differently"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}
