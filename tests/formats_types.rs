//! Signed, wide, float and rescaled voxels (i8, i16, i32, u32, f32, f64,
//! slope/intercept), NumPy arrays, the
//! explicit value window that converts them, compressed MetaImage, and DICOM
//! series: round trips through every writer, the conversion formula checked
//! against hand-computed values, and the series-assembly errors (missing,
//! duplicated and foreign slices).

mod common;

use std::path::Path;

use common::files::{assert_format, temp_dir};
use precast::formats::{
    self, dicom, load_path, mhd, nifti, nrrd, raw, Endian, FileVolume, Samples, ScalarType,
};

const DIMS: [u32; 3] = [5, 4, 3];
const SPACING: [f64; 3] = [0.5, 0.75, 2.5];

/// A pattern of `t` covering negative, zero, positive and extreme values
/// of the type, different at every voxel.
fn pattern(t: ScalarType) -> Samples {
    let n = (DIMS[0] * DIMS[1] * DIMS[2]) as usize;
    let i = 0..n as i64;
    match t {
        ScalarType::U8 => Samples::U8(i.map(|k| (k * 37 % 256) as u8).collect()),
        ScalarType::I8 => Samples::I8(i.map(|k| ((k * 37 % 256) - 128) as i8).collect()),
        ScalarType::U16 => Samples::U16(i.map(|k| (k * 4099 % 65536) as u16).collect()),
        ScalarType::I16 => Samples::I16(i.map(|k| ((k * 4099 % 65536) - 32768) as i16).collect()),
        ScalarType::F32 => Samples::F32(
            i.map(|k| match k {
                0 => f32::MIN_POSITIVE,
                1 => f32::MAX,
                _ => (k as f32 - 30.0) * 1.25e3 + 0.125,
            })
            .collect(),
        ),
        ScalarType::I32 => Samples::I32(
            i.map(|k| match k {
                0 => i32::MIN,
                1 => i32::MAX,
                _ => (k * 987_654_321 % 4_294_967_296 - 2_147_483_648) as i32,
            })
            .collect(),
        ),
        ScalarType::U32 => Samples::U32(
            i.map(|k| match k {
                0 => 0,
                1 => u32::MAX,
                _ => (k * 2_654_435_761 % 4_294_967_296) as u32,
            })
            .collect(),
        ),
        // 0.1 steps: values an f32 would round, so a reader that narrowed
        // them fails.
        ScalarType::F64 => Samples::F64(
            i.map(|k| match k {
                0 => f64::MIN_POSITIVE,
                1 => f64::MAX,
                _ => (k as f64 - 30.0) * 1.25e3 + 0.1,
            })
            .collect(),
        ),
    }
}

fn file_volume(dir: &Path, t: ScalarType, rescale: (f64, f64)) -> FileVolume {
    FileVolume::new(dir, DIMS, SPACING, pattern(t), rescale).unwrap()
}

#[test]
fn every_type_round_trips_through_every_writer() {
    let dir = temp_dir("types_round_trip");
    for t in ScalarType::ALL {
        let v = file_volume(&dir, t, (1.0, 0.0));
        let check = |path: &Path, got: FileVolume| {
            assert_eq!(got.samples, v.samples, "{} {t:?}", path.display());
            assert_eq!(got.dims, DIMS, "{}", path.display());
            assert_eq!(got.spacing, SPACING, "{}", path.display());
            assert_eq!(got.rescale, (1.0, 0.0), "{}", path.display());
        };
        let name = t.name();
        for endian in [Endian::Little, Endian::Big] {
            let p = dir.join(format!("{name}-{endian:?}.raw"));
            raw::write_samples(&p, &v, endian).unwrap();
            let spec = raw::RawSpec {
                dims: DIMS,
                scalar: t,
                endian,
                spacing: SPACING,
                header_bytes: 0,
            };
            check(&p, raw::load(&p, &spec).unwrap());
        }
        for (file, compress) in [("a.mhd", false), ("b.mhd", true), ("c.mha", true)] {
            let p = dir.join(format!("{name}-{file}"));
            mhd::write_samples(&p, &v, compress).unwrap();
            check(&p, load_path(&p).unwrap());
        }
        for (file, gzip) in [("a.nrrd", false), ("b.nrrd", true), ("c.nhdr", true)] {
            let p = dir.join(format!("{name}-{file}"));
            nrrd::write_samples(&p, &v, gzip).unwrap();
            check(&p, load_path(&p).unwrap());
        }
        for file in ["a.nii", "b.nii.gz"] {
            let p = dir.join(format!("{name}-{file}"));
            nifti::write_samples(&p, &v).unwrap();
            check(&p, load_path(&p).unwrap());
        }
        // NumPy arrays hold no spacing: the values and the grid come back.
        let p = dir.join(format!("{name}.npy"));
        formats::write_path(&p, &v, false).unwrap();
        let got = load_path(&p).unwrap();
        assert_eq!((&got.samples, got.dims), (&v.samples, DIMS), "{t:?} npy");
        // DICOM: the 8- and 16-bit integers; the rest refused by name.
        let p = dir.join(format!("{name}-dicom"));
        if t.bits() == 8 || matches!(t, ScalarType::U16 | ScalarType::I16) {
            dicom::write_series(&p, &v).unwrap();
            check(&p, load_path(&p).unwrap());
        } else {
            let e = dicom::write_series(&p, &v).unwrap_err();
            assert_format(e, &format!("{name}-dicom"), &[name, "cannot be written"]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rescale_round_trips_where_the_format_has_one() {
    let dir = temp_dir("rescale_round_trip");
    let v = file_volume(&dir, ScalarType::I16, (0.5, -1024.0));
    let p = dir.join("r.nii.gz");
    nifti::write_samples(&p, &v).unwrap();
    let got = load_path(&p).unwrap();
    assert_eq!(
        (got.samples.clone(), got.rescale),
        (v.samples.clone(), v.rescale)
    );
    let d = dir.join("series");
    dicom::write_series(&d, &v).unwrap();
    let got = load_path(&d).unwrap();
    assert_eq!((got.samples, got.rescale), (v.samples.clone(), v.rescale));
    // Formats without a rescale field refuse rather than drop it.
    let e = mhd::write_samples(&dir.join("r.mhd"), &v, false).unwrap_err();
    assert_format(e, "r.mhd", &["cannot record a value rescale"]);
    let e = nrrd::write_samples(&dir.join("r.nrrd"), &v, false).unwrap_err();
    assert_format(e, "r.nrrd", &["cannot record a value rescale"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn window_conversion_follows_the_documented_formula() {
    // Hand-computed: window [-1000, 1000] onto 8 bits, q = round(clamp((v -
    // lo) / (hi - lo), 0, 1) * 255). Physical values are slope * stored +
    // intercept, here stored = -2000, -1000, 0, 1, 500, 3000 with (2, 0).
    let dir = Path::new("hand");
    let stored = vec![-1000i16, -500, 0, 1, 250, 1500];
    let v = FileVolume::new(dir, [6, 1, 1], [1.0; 3], Samples::I16(stored), (2.0, 0.0)).unwrap();
    let vol = v.to_volume(Some([-1000.0, 1000.0]), Some(8)).unwrap();
    // -2000 -> 0 (clamped), -1000 -> 0, 0 -> 127.5 -> 128, 2 -> 128.01 -> 128,
    // 500 -> 191.25 -> 191, 3000 -> 255 (clamped).
    assert_eq!(vol.data, vec![0, 0, 128, 128, 191, 255]);
    assert_eq!(vol.bits, 8);
    // bits defaults to 16 for i16 and 8 for i8.
    assert_eq!(v.to_volume(Some([-1000.0, 1000.0]), None).unwrap().bits, 16);
    let i8v = FileVolume::new(
        dir,
        [2, 1, 1],
        [1.0; 3],
        Samples::I8(vec![-128, 127]),
        (1.0, 0.0),
    )
    .unwrap();
    let q = i8v.to_volume(Some([-128.0, 127.0]), None).unwrap();
    assert_eq!((q.bits, q.data), (8, vec![0, 255]));
    // f32: exact ends of the window, infinities clamp.
    let f = FileVolume::new(
        dir,
        [4, 1, 1],
        [1.0; 3],
        Samples::F32(vec![0.0, 1.0, f32::INFINITY, f32::NEG_INFINITY]),
        (1.0, 0.0),
    )
    .unwrap();
    assert_eq!(
        f.to_volume(Some([0.0, 1.0]), Some(16)).unwrap().data,
        vec![0, 65535, 65535, 0]
    );
    // u8 with no rescale and no window is taken as it is.
    let u = FileVolume::new(
        dir,
        [2, 1, 1],
        [1.0; 3],
        Samples::U8(vec![3, 250]),
        (1.0, 0.0),
    )
    .unwrap();
    assert_eq!(u.to_volume(None, None).unwrap().data, vec![3, 250]);
}

#[test]
fn signed_float_and_rescaled_data_need_a_window() {
    let dir = Path::new("vol.nii");
    let i = FileVolume::new(
        dir,
        [3, 1, 1],
        [1.0; 3],
        Samples::I16(vec![-1024, 0, 3071]),
        (1.0, 0.0),
    )
    .unwrap();
    assert_format(
        i.to_volume(None, None).unwrap_err(),
        "vol.nii",
        &[
            "i16 voxels need an explicit value window",
            "window = [lo, hi]",
            "-1024 ..= 3071",
        ],
    );
    let r = FileVolume::new(
        dir,
        [2, 1, 1],
        [1.0; 3],
        Samples::U16(vec![0, 4095]),
        (1.0, -1024.0),
    )
    .unwrap();
    assert_format(
        r.to_volume(None, Some(16)).unwrap_err(),
        "vol.nii",
        &[
            "u16 voxels rescaled by slope 1 and intercept -1024",
            "-1024 ..= 3071",
        ],
    );
    let nan = FileVolume::new(
        dir,
        [3, 1, 1],
        [1.0; 3],
        Samples::F32(vec![0.0, f32::NAN, 1.0]),
        (1.0, 0.0),
    )
    .unwrap();
    assert_format(
        nan.to_volume(Some([0.0, 1.0]), None).unwrap_err(),
        "vol.nii",
        &["voxel 1 is NaN"],
    );
    for w in [
        [1.0, 1.0],
        [2.0, 1.0],
        [f64::NAN, 1.0],
        [0.0, f64::INFINITY],
    ] {
        assert_format(
            i.to_volume(Some(w), None).unwrap_err(),
            "vol.nii",
            &["must be finite with hi > lo"],
        );
    }
    assert_format(
        i.to_volume(Some([0.0, 1.0]), Some(12)).unwrap_err(),
        "vol.nii",
        &["bits must be 8 or 16, got 12"],
    );
    // The renderer-volume reader refuses a signed file without a window.
    let d = temp_dir("need_window");
    let p = d.join("s.nrrd");
    nrrd::write_samples(
        &p,
        &FileVolume {
            path: p.clone(),
            ..i.clone()
        },
        false,
    )
    .unwrap();
    assert_format(
        formats::read_path(&p).unwrap_err(),
        "s.nrrd",
        &["i16 voxels need an explicit value window"],
    );
    let _ = std::fs::remove_dir_all(&d);
}

/// Writes a series and returns its folder and slice paths (slice0000...).
fn series(dir: &Path, name: &str, nz: u32) -> (std::path::PathBuf, Vec<std::path::PathBuf>) {
    let d = dir.join(name);
    let n = (DIMS[0] * DIMS[1] * nz) as usize;
    let v = FileVolume::new(
        &d,
        [DIMS[0], DIMS[1], nz],
        SPACING,
        Samples::I16((0..n as i16).map(|k| k * 7 - 100).collect()),
        (1.0, -1024.0),
    )
    .unwrap();
    dicom::write_series(&d, &v).unwrap();
    let files = (0..nz)
        .map(|k| d.join(format!("slice{k:04}.dcm")))
        .collect();
    (d, files)
}

#[test]
fn dicom_series_order_comes_from_positions_not_names() {
    let dir = temp_dir("dicom_order");
    let (d, files) = series(&dir, "s", 4);
    let want = load_path(&d).unwrap();
    // Rename the slices so that name order is reversed: the volume is the same.
    for (k, f) in files.iter().enumerate() {
        std::fs::rename(f, d.join(format!("x{}.dcm", 9 - k))).unwrap();
    }
    let got = load_path(&d).unwrap();
    assert_eq!(got.samples, want.samples);
    assert_eq!(got.spacing, SPACING);
    assert_eq!(got.rescale, (1.0, -1024.0));
    // A hidden file and a DICOMDIR are not slices.
    std::fs::write(d.join(".DS_Store"), b"junk").unwrap();
    std::fs::write(d.join("DICOMDIR"), b"junk").unwrap();
    assert_eq!(load_path(&d).unwrap().samples, want.samples);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dicom_series_errors_name_the_file_and_the_problem() {
    let dir = temp_dir("dicom_bad");
    // A missing slice: the gap after slice 1 is twice the spacing.
    let (d, files) = series(&dir, "missing", 5);
    std::fs::remove_file(&files[2]).unwrap();
    assert_format(
        load_path(&d).unwrap_err(),
        "slice0003.dcm",
        &[
            "missing slice(s)",
            "gap of 5.0000 mm",
            "slice0001.dcm",
            "spacing is 2.5000 mm",
        ],
    );
    // A duplicated slice: a copy under another name at the same position.
    let (d, files) = series(&dir, "dup", 3);
    std::fs::copy(&files[1], d.join("slice0001-copy.dcm")).unwrap();
    let e = load_path(&d).unwrap_err();
    assert!(e.to_string().contains("duplicate slice"), "{e}");
    assert!(e.to_string().contains("slice0001"), "{e}");
    // A slice of another series.
    let (d, _) = series(&dir, "mixed", 3);
    let other = dir.join("other");
    let v = FileVolume::new(
        &other,
        [DIMS[0], DIMS[1], 1],
        SPACING,
        Samples::U8(vec![1; 20]),
        (1.0, 0.0),
    )
    .unwrap();
    dicom::write_series(&other, &v).unwrap();
    std::fs::copy(other.join("slice0000.dcm"), d.join("zz.dcm")).unwrap();
    let e = load_path(&d).unwrap_err().to_string();
    assert!(
        e.contains("zz.dcm") && e.contains("2 series") && e.contains("1 file(s)"),
        "{e}"
    );
    // A file that is not DICOM.
    let (d, _) = series(&dir, "foreign", 2);
    std::fs::write(d.join("notes.txt"), b"scanned on tuesday").unwrap();
    assert_format(
        load_path(&d).unwrap_err(),
        "notes.txt",
        &["not a DICOM Part 10 file"],
    );
    // A truncated slice.
    let (d, files) = series(&dir, "truncated", 2);
    let bytes = std::fs::read(&files[1]).unwrap();
    std::fs::write(&files[1], &bytes[..bytes.len() - 7]).unwrap();
    let e = load_path(&d).unwrap_err().to_string();
    assert!(e.contains("slice0001.dcm"), "{e}");
    // An empty folder.
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_format(load_path(&empty).unwrap_err(), "empty", &["no DICOM files"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn dicom_per_slice_rescale_becomes_float() {
    let dir = temp_dir("dicom_rescale");
    let a = dir.join("a");
    let b = dir.join("b");
    let slice = |d: &Path, rescale| {
        FileVolume::new(
            d,
            [2, 2, 1],
            [1.0, 1.0, 2.0],
            Samples::I16(vec![0, 1, 2, 3]),
            rescale,
        )
        .unwrap()
    };
    dicom::write_series(&a, &slice(&a, (1.0, 0.0))).unwrap();
    dicom::write_series(&b, &slice(&b, (2.0, -10.0))).unwrap();
    let mut c = std::fs::read(b.join("slice0000.dcm")).unwrap();
    // Move slice b to z = 2 by rewriting its position text "0\0\0" -> "0\0\2"
    // (same length, so the DICOM element lengths stay valid).
    let at = c.windows(5).position(|w| w == b"0\\0\\0").unwrap();
    c[at + 4] = b'2';
    std::fs::write(a.join("slice0001.dcm"), &c).unwrap();
    let got = load_path(&a).unwrap();
    assert_eq!(got.rescale, (1.0, 0.0));
    assert_eq!(
        got.samples,
        Samples::F32(vec![0.0, 1.0, 2.0, 3.0, -10.0, -8.0, -6.0, -4.0])
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The head CT renders identically from its MetaImage file and from a DICOM
/// series of signed HU-like values (stored = raw - 1024, intercept +1024)
/// read through the window [0, 65535], which maps physical values onto
/// themselves at 16 bits.
#[test]
fn head_ct_renders_the_same_from_dicom() {
    let dir = temp_dir("head_dicom");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let vol = mhd::read(&root.join("scenes/data/headsq_64x64x93_u16le.mhd")).unwrap();
    let d = dir.join("head");
    let stored: Vec<i16> = vol
        .data
        .iter()
        .map(|&v| (i32::from(v) - 1024) as i16)
        .collect();
    let fv = FileVolume::new(
        &d,
        vol.dims,
        vol.spacing,
        Samples::I16(stored),
        (1.0, 1024.0),
    )
    .unwrap();
    dicom::write_series(&d, &fv).unwrap();
    let scene_text = std::fs::read_to_string(root.join("scenes/head_ct.toml")).unwrap();
    let render = |volume: &str| {
        let text = scene_text.replace("path = \"data/headsq_64x64x93_u16le.mhd\"", volume);
        let scene =
            precast::scene::Scene::parse(&text, Path::new("head"), root.join("scenes").as_path())
                .unwrap();
        assert_eq!(scene.volume.spacing(), vol.spacing);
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
    let want = render("path = \"data/headsq_64x64x93_u16le.mhd\"");
    assert!(want.iter().any(|&v| v > 10.0), "the head must be visible");
    let from_dicom = render(&format!(
        "path = {:?}\nwindow = [0.0, 65535.0]\nbits = 16",
        d.to_str().unwrap()
    ));
    assert_eq!(from_dicom, want);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `[[iso]]` values are the volume's physical values, as a `[transfer]`
/// table's are: through a window a scene renders exactly as the same scene
/// of the windowed volume written out (no window) with the iso value
/// mapped by hand; an iso value outside what the window holds is an
/// error naming it (its surface could not appear); and a saved view writes
/// the values back in physical units that load to the same raw values.
#[test]
fn iso_values_are_in_the_windows_units() {
    let d = temp_dir("iso_units");
    let p = d.join("ct.mhd");
    // HU-like values -1000..1950 in steps of 50, one per voxel.
    let stored: Vec<i16> = (0..60).map(|k| (k * 50 - 1000) as i16).collect();
    let fv = FileVolume::new(&p, DIMS, SPACING, Samples::I16(stored), (1.0, 0.0)).unwrap();
    mhd::write_samples(&p, &fv, false).unwrap();
    let window = [-1000.0, 1000.0];
    mhd::write(
        &d.join("u8.mhd"),
        &fv.to_volume(Some(window), Some(8)).unwrap(),
    )
    .unwrap();
    let text = |volume: &str, iso: f64| {
        format!(
            "[volume]\nkind = \"file\"\n{volume}\n[camera]\nprojection = \"orthographic\"\n\
             eye = [0.0, -20.0, 0.0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]\n\
             height = 6.0\n[[iso]]\nvalue = {iso:?}\nopacity = 0.9\nthickness = 2.0\n"
        )
    };
    let parse = |t: &str| precast::scene::Scene::parse(t, Path::new("ct.toml"), &d);
    let windowed = "path = \"ct.mhd\"\nwindow = [-1000.0, 1000.0]\nbits = 8";
    // 300 HU through [-1000, 1000] onto 0..255: (300 + 1000) / 2000 * 255.
    let s = parse(&text(windowed, 300.0)).unwrap();
    let raw = s.transfer.surfaces[0].value;
    assert!((raw - 165.75).abs() < 1e-12, "raw iso value {raw}");
    let by_hand = parse(&text("path = \"u8.mhd\"", raw)).unwrap();
    assert_eq!(by_hand.transfer.surfaces, s.transfer.surfaces);
    let render = |sc: &precast::scene::Scene| {
        let mut r =
            precast::render::Renderer::new(sc, precast::render::Backend::Cpu, None).unwrap();
        let o = precast::params::RenderOptions {
            width: 16,
            height: 16,
            method: precast::params::Method::Rsc,
            step: 0.25,
            ..sc.render.clone()
        };
        r.render(&sc.camera, &o).unwrap().image.data
    };
    let img = render(&s);
    assert!(
        img.iter().any(|&v| v > 10.0),
        "the 300 HU surface must be visible"
    );
    assert_eq!(img, render(&by_hand));

    // `info` shows the scene's values, with the raw ones beside them.
    std::fs::write(d.join("ct.toml"), text(windowed, 300.0)).unwrap();
    // The viewer's reload of an edited scene file maps them the same way.
    let mut loaded = precast::scene::Scene::load(&d.join("ct.toml")).unwrap();
    std::fs::write(d.join("ct.toml"), text(windowed, -200.0)).unwrap();
    loaded.reload_transfer().unwrap();
    assert_eq!(
        loaded.transfer.surfaces[0].value, 102.0,
        "(-200 + 1000) / 2000 * 255"
    );
    std::fs::write(d.join("ct.toml"), text(windowed, 300.0)).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_precast"))
        .arg("info")
        .arg(d.join("ct.toml"))
        .output()
        .unwrap();
    let info = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{info}");
    for part in ["values -1000..1000 (raw 0..255)", "value 300 (raw 165.75)"] {
        assert!(info.contains(part), "{info:?} lacks {part:?}");
    }

    // Outside the window: refused, naming the value and the window's range.
    for bad in [1000.5, -1000.5, 3000.0] {
        let e = parse(&text(windowed, bad)).err().unwrap().to_string();
        let value = format!("iso[0].value {bad}");
        assert_format_parts(&e, &["ct.toml", &value, "-1000..=1000", "window"]);
    }
    // The ends of the window are values it holds, exactly 0 and the
    // largest raw value, also for windows where `(v - lo) * (max / width)`
    // would round past it.
    for (window, bits, lo, hi) in [
        (windowed, 255.0, -1000.0, 1000.0),
        (
            "path = \"ct.mhd\"\nwindow = [0.0, 11.0]\nbits = 8",
            255.0,
            0.0,
            11.0,
        ),
        (
            "path = \"ct.mhd\"\nwindow = [-1000.0, 500.0]\nbits = 8",
            255.0,
            -1000.0,
            500.0,
        ),
        (
            "path = \"ct.mhd\"\nwindow = [554.0, 2031.0]\nbits = 16",
            65535.0,
            554.0,
            2031.0,
        ),
    ] {
        for (v, want) in [(lo, 0.0), (hi, bits)] {
            let got = parse(&text(window, v)).unwrap().transfer.surfaces[0].value;
            assert_eq!(got, want, "{window}: {v}");
        }
    }
    // A file requantized without a window (16 stored bits onto 8): stored
    // values, scaled as the voxels are.
    let u16 = FileVolume::new(
        &p,
        DIMS,
        SPACING,
        Samples::U16((0..60).map(|k| k * 1000).collect()),
        (1.0, 0.0),
    )
    .unwrap();
    mhd::write_samples(&d.join("u16.mhd"), &u16, false).unwrap();
    let requantized = "path = \"u16.mhd\"\nbits = 8";
    let raw = parse(&text(requantized, 30000.0))
        .unwrap()
        .transfer
        .surfaces[0]
        .value;
    assert!((raw - 30000.0 / 65535.0 * 255.0).abs() < 1e-12, "raw {raw}");
    match parse(&text(requantized, 65535.5)) {
        Err(e) => assert_format_parts(&e.to_string(), &["iso[0].value 65535.5", "0..=65535"]),
        Ok(_) => panic!("iso value 65535.5 accepted on 16-bit stored values"),
    }
    // Without a window, the stored values: 255.5 is beyond 8 bits.
    match parse(&text("path = \"u8.mhd\"", 255.5)) {
        Err(e) => assert_format_parts(&e.to_string(), &["iso[0].value 255.5", "0..=255"]),
        Ok(_) => panic!("iso value 255.5 accepted on 8-bit stored values"),
    }

    // A saved view writes physical values. Iso values a scene gave load
    // back bit for bit, also those whose affine inverse alone would not
    // round-trip (found by search, through a window where some do not);
    // values edited in raw units (the viewer's arrow keys) to within 1e-12
    // gray level (`v - lo` rounds at the scale of `lo`).
    let fine = "path = \"ct.mhd\"\nwindow = [-120.0, 250.0]\nbits = 16";
    let scale = 65535.0 / 370.0;
    let lossy: Vec<f64> = (0..20_000)
        .map(|k| -119.9 + k as f64 * 0.0185)
        .filter(|&v| {
            let r = (v + 120.0) * scale;
            (r / scale - 120.0 + 120.0) * scale != r
        })
        .take(20)
        .collect();
    assert!(!lossy.is_empty(), "no value whose plain inverse misses");
    let save = |t: &str, s: &precast::scene::Scene| {
        let saved = precast::scene::with_view(t, s, &s.camera, &s.transfer, &s.render).unwrap();
        parse(&saved).unwrap().transfer.surfaces[0]
    };
    for &given in lossy.iter().chain(&[-7.25, 0.1, 249.99, -63.808]) {
        let t = text(fine, given);
        let s = parse(&t).unwrap();
        let back = save(&t, &s);
        assert_eq!(back, s.transfer.surfaces[0], "given {given}");
        // The value written, where it is the shortest that maps back.
        let saved = precast::scene::with_view(&t, &s, &s.camera, &s.transfer, &s.render).unwrap();
        if [-7.25, 0.1, 249.99, -63.808].contains(&given) {
            assert!(
                saved.contains(&format!("value = {given:?}")),
                "{given}: {saved}"
            );
        }
    }
    let mut s = s;
    for k in 0..100 {
        let raw = 0.37 + k as f64 * 2.5;
        s.transfer.surfaces[0].value = raw;
        let back = save(&text(windowed, 300.0), &s);
        assert!(
            (back.value - raw).abs() <= 1e-12,
            "raw {raw}: {}",
            back.value
        );
        assert_eq!((back.opacity, back.thickness), (0.9, 2.0));
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// `e` holds every one of `parts`.
fn assert_format_parts(e: &str, parts: &[&str]) {
    for part in parts {
        assert!(e.contains(part), "{e:?} lacks {part:?}");
    }
}

/// A `.npy` file as NumPy writes one: magic, version, header length
/// (u16 for 1.0, u32 for 2.0), the dict padded to 64 bytes, then `data`.
fn npy_bytes(version: u8, dict: &str, data: &[u8]) -> Vec<u8> {
    let pre = if version == 1 { 10 } else { 12 };
    let mut d = dict.to_string();
    while (pre + d.len() + 1) % 64 != 0 {
        d.push(' ');
    }
    d.push('\n');
    let mut b = b"\x93NUMPY".to_vec();
    b.extend([version, 0]);
    if version == 1 {
        b.extend((d.len() as u16).to_le_bytes());
    } else {
        b.extend((d.len() as u32).to_le_bytes());
    }
    b.extend(d.as_bytes());
    b.extend(data);
    b
}

/// NumPy's layouts read in memory order: a C-order `(z, y, x)` array and
/// the Fortran-order `(x, y, z)` array of the same memory are the same
/// volume; big-endian data, version 2.0 headers and a 2-D array (one
/// slice) read; the crop of a `.npy` equals the crop of the whole.
#[test]
fn npy_layouts_read_in_memory_order() {
    let dir = temp_dir("npy_layouts");
    let vals: Vec<u16> = (0..60).map(|k| k * 1031 + 7).collect();
    let le: Vec<u8> = vals.iter().flat_map(|v| v.to_le_bytes()).collect();
    let be: Vec<u8> = vals.iter().flat_map(|v| v.to_be_bytes()).collect();
    let cases = [
        (
            "c.npy",
            1,
            "{'descr': '<u2', 'fortran_order': False, 'shape': (3, 4, 5), }",
            &le,
            [5, 4, 3],
        ),
        (
            "f.npy",
            1,
            "{'descr': '<u2', 'fortran_order': True, 'shape': (5, 4, 3), }",
            &le,
            [5, 4, 3],
        ),
        (
            "be.npy",
            2,
            "{'descr': '>u2', 'fortran_order': False, 'shape': (3, 4, 5), }",
            &be,
            [5, 4, 3],
        ),
        (
            "flat.npy",
            1,
            "{'descr': '<u2', 'fortran_order': False, 'shape': (12, 5), }",
            &le,
            [5, 12, 1],
        ),
    ];
    for (name, version, dict, data, dims) in cases {
        let p = dir.join(name);
        std::fs::write(&p, npy_bytes(version, dict, data)).unwrap();
        let v = load_path(&p).unwrap();
        assert_eq!(v.dims, dims, "{name}");
        assert_eq!(v.samples, Samples::U16(vals.clone()), "{name}");
        assert_eq!(v.spacing, [1.0; 3], "{name}");
    }
    let region = formats::Region {
        start: [1, 2, 1],
        size: [3, 2, 2],
    };
    let p = dir.join("c.npy");
    let whole = load_path(&p).unwrap().crop(&region).unwrap();
    let part = formats::load_path_region(&p, &region).unwrap();
    assert_eq!(part.samples, whole.samples);
    assert!(
        formats::probe_path(&p).unwrap().unwrap().streams(),
        "a .npy streams by box"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// What a .npy may hold that is no volume is refused with the file and
/// the field: object, boolean and complex arrays, 1-D and 4-D shapes, a
/// zero axis, structured dtypes, data shorter or longer than the shape.
#[test]
fn npy_refusals_name_the_field() {
    let dir = temp_dir("npy_refusals");
    let d24 = [7u8; 24];
    let cases: [(&str, &str, &[u8], &[&str]); 9] = [
        (
            "object.npy",
            "{'descr': '|O', 'fortran_order': False, 'shape': (2, 3, 4), }",
            &d24,
            &["object array"],
        ),
        (
            "bool.npy",
            "{'descr': '|b1', 'fortran_order': False, 'shape': (2, 3, 4), }",
            &d24,
            &["boolean"],
        ),
        (
            "complex.npy",
            "{'descr': '<c8', 'fortran_order': False, 'shape': (1, 1, 3), }",
            &d24,
            &["complex"],
        ),
        (
            "int64.npy",
            "{'descr': '<i8', 'fortran_order': False, 'shape': (1, 1, 3), }",
            &d24,
            &["'<i8'"],
        ),
        (
            "one_d.npy",
            "{'descr': '|u1', 'fortran_order': False, 'shape': (24,), }",
            &d24,
            &["1 axes"],
        ),
        (
            "four_d.npy",
            "{'descr': '|u1', 'fortran_order': False, 'shape': (1, 2, 3, 4), }",
            &d24,
            &["4 axes"],
        ),
        (
            "zero.npy",
            "{'descr': '|u1', 'fortran_order': False, 'shape': (0, 3, 4), }",
            &d24,
            &["shape"],
        ),
        (
            "short.npy",
            "{'descr': '|u1', 'fortran_order': False, 'shape': (2, 3, 5), }",
            &d24,
            &["truncated"],
        ),
        (
            "struct.npy",
            "{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (2, 3, 4), }",
            &d24,
            &["descr"],
        ),
    ];
    for (name, dict, data, needles) in cases {
        let p = dir.join(name);
        std::fs::write(&p, npy_bytes(1, dict, data)).unwrap();
        assert_format(load_path(&p).unwrap_err(), name, needles);
    }
    let p = dir.join("magic.npy");
    std::fs::write(&p, b"PK\x03\x04 a zip archive, as np.savez writes").unwrap();
    assert_format(load_path(&p).unwrap_err(), "magic.npy", &["magic"]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A 4-D NIfTI (dim[0] = 4, three volumes), plain and gzipped: each frame
/// reads its own volume; without a frame, with one beyond dim[4], or with a
/// frame on a format that holds one volume, the error says what to give.
#[test]
fn a_4d_nifti_reads_the_frame_asked_for() {
    let dir = temp_dir("nifti_frames");
    let frames: Vec<Vec<i16>> = (0..3)
        .map(|f| (0..24).map(|k| (100 * f + k) as i16).collect())
        .collect();
    let first = FileVolume::new(
        &dir,
        [4, 3, 2],
        [1.0, 1.5, 2.0],
        Samples::I16(frames[0].clone()),
        (1.0, 0.0),
    )
    .unwrap();
    let p3 = dir.join("3d.nii");
    nifti::write_samples(&p3, &first).unwrap();
    let mut b = std::fs::read(&p3).unwrap();
    // nifti1.h: dim[0] at byte 40, dim[4] at 48 (i16 each).
    b[40..42].copy_from_slice(&4i16.to_le_bytes());
    b[48..50].copy_from_slice(&3i16.to_le_bytes());
    for f in &frames[1..] {
        b.extend(f.iter().flat_map(|v| v.to_le_bytes()));
    }
    let plain = dir.join("4d.nii");
    std::fs::write(&plain, &b).unwrap();
    let gz = dir.join("4d.nii.gz");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut enc, &b).unwrap();
    std::fs::write(&gz, enc.finish().unwrap()).unwrap();
    for p in [&plain, &gz] {
        for (f, want) in frames.iter().enumerate() {
            let v = formats::load_path_frame(p, f as u32).unwrap();
            assert_eq!(
                v.samples,
                Samples::I16(want.clone()),
                "{} frame {f}",
                p.display()
            );
            assert_eq!((v.dims, v.spacing), ([4, 3, 2], [1.0, 1.5, 2.0]));
            assert_eq!(
                v.orientation, first.orientation,
                "every frame lies in the same place"
            );
        }
        let name = p.file_name().unwrap().to_str().unwrap();
        assert_format(
            load_path(p).unwrap_err(),
            name,
            &["dim[4] = 3", "frame = N", "0..=2"],
        );
        assert_format(
            formats::load_path_frame(p, 3).unwrap_err(),
            name,
            &["frame = 3", "3 volume"],
        );
    }
    let mhd = dir.join("one.mhd");
    mhd::write_samples(&mhd, &first, false).unwrap();
    assert_format(
        formats::load_path_frame(&mhd, 0).unwrap_err(),
        "one.mhd",
        &["4-D NIfTI"],
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A NIfTI-2 file (nifti2.h's 540-byte header, f64 and i64 fields) of
/// `v`'s values with an sform `srow`, in `endian` order, as nibabel writes
/// one.
fn nifti2_bytes(v: &FileVolume, srow: [[f64; 4]; 3], endian: Endian) -> Vec<u8> {
    let mut h = vec![0u8; 544];
    let mut put = |o: usize, b: &[u8]| {
        let mut b = b.to_vec();
        if endian == Endian::Big {
            b.reverse();
        }
        h[o..o + b.len()].copy_from_slice(&b);
    };
    put(0, &540i32.to_le_bytes());
    put(12, &4i16.to_le_bytes()); // int16
    put(14, &16i16.to_le_bytes());
    let dims = [
        3i64,
        v.dims[0].into(),
        v.dims[1].into(),
        v.dims[2].into(),
        1,
        1,
        1,
        1,
    ];
    for (i, d) in dims.iter().enumerate() {
        put(16 + 8 * i, &d.to_le_bytes());
    }
    let pixdim = [
        1.0,
        v.spacing[0],
        v.spacing[1],
        v.spacing[2],
        1.0,
        1.0,
        1.0,
        1.0,
    ];
    for (i, p) in pixdim.iter().enumerate() {
        put(104 + 8 * i, &p.to_le_bytes());
    }
    put(168, &544i64.to_le_bytes());
    put(176, &2.0f64.to_le_bytes()); // scl_slope
    put(184, &(-3.0f64).to_le_bytes()); // scl_inter
    put(348, &1i32.to_le_bytes()); // sform_code
    for (r, row) in srow.iter().enumerate() {
        for (c, x) in row.iter().enumerate() {
            put(400 + 32 * r + 8 * c, &x.to_le_bytes());
        }
    }
    h[4..12].copy_from_slice(b"n+2\0\r\n\x1a\n");
    h.extend(formats::encode(&v.samples, endian));
    h
}

/// NIfTI-2, both byte orders, plain and gzipped: the values, spacing,
/// rescale and sform-given orientation come back as written.
#[test]
fn nifti2_reads_like_nifti1() {
    let dir = temp_dir("nifti2");
    let v = file_volume(&dir, ScalarType::I16, (1.0, 0.0));
    // An oblique sform: axes turned 30 degrees about z, scaled by the
    // spacing, voxel 0 at (5, -6, 7).
    let (s, c) = 30f64.to_radians().sin_cos();
    let sp = v.spacing;
    let srow = [
        [c * sp[0], -s * sp[1], 0.0, 5.0],
        [s * sp[0], c * sp[1], 0.0, -6.0],
        [0.0, 0.0, sp[2], 7.0],
    ];
    for endian in [Endian::Little, Endian::Big] {
        let bytes = nifti2_bytes(&v, srow, endian);
        let plain = dir.join(format!("{endian:?}.nii"));
        std::fs::write(&plain, &bytes).unwrap();
        let gz = dir.join(format!("{endian:?}.nii.gz"));
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut enc, &bytes).unwrap();
        std::fs::write(&gz, enc.finish().unwrap()).unwrap();
        for p in [&plain, &gz] {
            let got = load_path(p).unwrap();
            assert_eq!(
                (&got.samples, got.dims, got.spacing),
                (&v.samples, DIMS, SPACING),
                "{}",
                p.display()
            );
            assert_eq!(got.rescale, (2.0, -3.0));
            let x = got.orientation.axes.x_axis;
            assert!((x - glam::DVec3::new(c, s, 0.0)).length() < 1e-12, "{x}");
            assert_eq!(got.orientation.origin, glam::DVec3::new(5.0, -6.0, 7.0));
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
