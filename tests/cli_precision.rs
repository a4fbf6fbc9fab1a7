//! The precision options through the binary: the per-pixel budget, early
//! termination, the error map and 16-bit output, and `rms` on 16-bit PNGs;
//! bad values are clear errors (exit 1, one message naming the option).

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

use std::ffi::OsStr;

/// Guards the per-pixel budget's range: not a finite number > 0 is refused
/// with the value quoted, before anything renders.
#[test]
fn pixel_budget_must_be_a_positive_number() {
    for bad in ["0", "-1", "nan", "inf"] {
        let out = render_with_flags(
            &format!("pixel-{bad}"),
            &["--method", "adaptive", "--pixel-error", bad],
        );
        assert_fails(&out, &["invalid option", "pixel error budget", "> 0"]);
    }
    let out = render_with_flags(
        "pixel-abc",
        &["--method", "adaptive", "--pixel-error", "abc"],
    );
    assert_eq!(out.status.code(), Some(2), "clap refuses a non-number");
}

/// Guards the budget with a method that cannot keep it: constant-step
/// methods have no error control, so the combination is refused by name.
#[test]
fn pixel_budget_needs_the_adaptive_method() {
    for m in ["rsc", "scr"] {
        let out = render_with_flags(
            &format!("pixel-{m}"),
            &["--method", m, "--pixel-error", "1"],
        );
        assert_fails(&out, &["pixel error budget needs the adaptive method", m]);
    }
}

/// Guards the error map without a budget, and --steady on the CPU.
#[test]
fn error_map_and_steady_are_refused_where_meaningless() {
    let dir = temp_dir("error-map");
    let scene = write(&dir, "scene.toml", good_scene());
    let map = dir.join("map.png");
    let out = render_cpu(
        &dir,
        &scene,
        &["--method", "adaptive", "--error-map", map.to_str().unwrap()],
    );
    assert_fails(&out, &["--error-map needs the per-pixel mode"]);
    let out = render_cpu(&dir, &scene, &["--steady", "2"]);
    assert_fails(&out, &["--steady", "--backend gpu"]);
}

/// The per-pixel mode end to end on the CPU reference: a 16-bit image, its
/// error map, and `rms --within` reading both back; the JSON line reports
/// the budget and the bound's summary, and every bound is within budget.
#[test]
fn per_pixel_mode_writes_its_image_and_error_map() {
    let dir = temp_dir("pixel-mode");
    let scene = write(&dir, "scene.toml", good_scene());
    let (img, map) = (dir.join("img.png"), dir.join("map.png"));
    let out = precast(
        [
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            img.as_os_str(),
            "--backend".as_ref(),
            "cpu".as_ref(),
            "--size".as_ref(),
            "8x8".as_ref(),
            "--method".as_ref(),
            "adaptive".as_ref(),
            "--pixel-error".as_ref(),
            "0.5".as_ref(),
            "--png16".as_ref(),
            "--error-map".as_ref(),
            map.as_os_str(),
            "--json".as_ref(),
        ],
        false,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["pixel_error"], 0.5);
    assert_eq!(
        v["eb"],
        serde_json::Value::Null,
        "the paper's E_b does not apply"
    );
    assert_eq!(v["error_bound_over"], 0.0);
    assert!(v["error_bound_max"].as_f64().unwrap() <= 0.5);
    for p in [&img, &map] {
        let i = image::open(p).unwrap();
        assert_eq!(
            i.color(),
            image::ColorType::L16,
            "{} is not 16-bit gray",
            p.display()
        );
    }
    let out = precast(
        [
            OsStr::new("rms"),
            img.as_os_str(),
            img.as_os_str(),
            "--within".as_ref(),
            "0".as_ref(),
        ],
        false,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && text.contains("rms 0.000000") && text.contains("100.0000%"),
        "{text}"
    );
}

/// Refinement through the binary: `--refine 4` with `--error-map` (the
/// estimate by default) reports its rounds and both maps in `--json`,
/// every estimate within E; `--error-map-kind bound` writes the bound
/// instead (a different map); a factor out of 1..=64 is refused by name.
#[test]
fn refinement_and_map_kinds_through_the_binary() {
    let dir = temp_dir("refine");
    let scene = write(&dir, "scene.toml", good_scene());
    let (img, est, bound) = (
        dir.join("img.png"),
        dir.join("est.png"),
        dir.join("bound.png"),
    );
    let run = |extra: &[&OsStr]| {
        let mut args: Vec<&OsStr> = vec![
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            img.as_os_str(),
            "--backend".as_ref(),
            "cpu".as_ref(),
            "--size".as_ref(),
            "8x8".as_ref(),
            "--method".as_ref(),
            "adaptive".as_ref(),
            "--pixel-error".as_ref(),
            "0.5".as_ref(),
            "--json".as_ref(),
        ];
        args.extend_from_slice(extra);
        precast(args, false)
    };
    let out = run(&[
        "--refine".as_ref(),
        "4".as_ref(),
        "--error-map".as_ref(),
        est.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["refine_factor"], 4.0);
    let rounds = v["rounds"].as_u64().unwrap();
    assert!((1..=2).contains(&rounds), "rounds {rounds}");
    assert!(v["error_estimate_max"].as_f64().unwrap() <= 0.5 * (1.0 + 1e-5));
    assert!(v["error_bound_max"].as_f64().unwrap() <= 2.0 * (1.0 + 1e-5));
    let out = run(&[
        "--error-map".as_ref(),
        bound.as_os_str(),
        "--error-map-kind".as_ref(),
        "bound".as_ref(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(
        v["error_estimate_max"],
        serde_json::Value::Null,
        "one pass, no estimate asked"
    );
    assert!(bound.exists());
    for bad in ["0", "0.5", "65", "nan"] {
        let out = run(&["--refine".as_ref(), bad.as_ref()]);
        assert_fails(&out, &["invalid option", "refinement factor", "1..=64"]);
    }
}

/// `rms` compares an 8-bit and a 16-bit PNG on one scale: an 8-bit image
/// of value v and a 16-bit image of 256 v + 64 differ by a quarter level.
#[test]
fn rms_reads_16_bit_pngs_in_gray_levels() {
    let dir = temp_dir("rms16");
    let (a, b) = (dir.join("a.png"), dir.join("b.png"));
    image::GrayImage::from_pixel(4, 4, image::Luma([100u8]))
        .save(&a)
        .unwrap();
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_pixel(
        4,
        4,
        image::Luma([100 * 256 + 64]),
    )
    .save(&b)
    .unwrap();
    let out = precast(
        [
            OsStr::new("rms"),
            a.as_os_str(),
            b.as_os_str(),
            "--within".as_ref(),
            "0.2".as_ref(),
        ],
        false,
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("rms 0.250000"), "{text}");
    assert!(text.contains("within 0.2: 0.0000%"), "{text}");
    let out = precast(
        [
            OsStr::new("rms"),
            a.as_os_str(),
            b.as_os_str(),
            "--within".as_ref(),
            "-1".as_ref(),
        ],
        false,
    );
    assert_fails(&out, &["--within must be a finite number"]);
}

/// `--no-ert` and the residual: the JSON reports what a render used.
#[test]
fn early_termination_is_reported() {
    let dir = temp_dir("ert");
    let scene = write(&dir, "scene.toml", good_scene());
    for (flags, want) in [(vec![], 0.1), (vec!["--no-ert"], 0.0)] {
        let mut f = flags.clone();
        f.push("--json");
        let out = render_cpu(&dir, &scene, &f);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["ert_residual"], want, "{flags:?}");
    }
}
