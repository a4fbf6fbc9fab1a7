//! `precast bench --quick --json` end to end, with the validation layer on:
//! the benchmark is a shipped command, so it must run and report every row
//! the tables of docs/results/README.md are made of. Nothing here is a
//! timing: times are only checked to be measured (finite and positive);
//! what is asserted are the properties the benchmark is there to show and
//! that do not depend on the machine's speed.

use serde_json::Value;

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

#[test]
fn quick_benchmark_reports_every_row() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_precast"))
        .args(["bench", "--quick", "--json"])
        .env("PRECAST_VALIDATE", "1")
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("cannot run the precast binary");
    assert!(
        out.status.success(),
        "bench failed (a validation error fails it too):\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep: Value =
        serde_json::from_slice(&out.stdout).expect("bench --json prints one JSON object");
    // CI installs the layer; a run without it would prove nothing here.
    assert_eq!(
        rep["validation_layer"], true,
        "the validation layer was not on"
    );
    assert_eq!(rep["validation_errors"], 0);

    // Constant-step passes: both scenes, every method, measured.
    let passes = rep["passes"].as_array().expect("passes");
    for scene in ["marschner", "jaw"] {
        for method in ["rsc", "scr", "scr-plain"] {
            let rows: Vec<_> = passes
                .iter()
                .filter(|p| p["scene"] == scene && p["method"] == method)
                .collect();
            assert!(!rows.is_empty(), "no {method} rows for {scene}");
            for p in rows {
                let ms = num(p, "gpu_ms");
                assert!(ms.is_finite() && ms > 0.0, "{scene} {method}: gpu_ms {ms}");
            }
        }
    }

    // The adaptive method against R(SC) at equal RMS, E_b 0 / 1 / 10.
    let adaptive = rep["adaptive"].as_array().expect("adaptive rows");
    for scene in ["marschner", "jaw"] {
        for eb in [0.0, 1.0, 10.0] {
            let a = adaptive
                .iter()
                .find(|a| a["scene"] == scene && num(a, "eb") == eb)
                .unwrap_or_else(|| panic!("no adaptive row for {scene} E_b {eb}"));
            for key in ["attribute_ms", "frame_ms", "rsc_matching_ms", "speedup"] {
                let v = num(a, key);
                assert!(v.is_finite() && v > 0.0, "{scene} E_b {eb}: {key} = {v}");
            }
            // The bisection must end on an R(SC) render no worse than the
            // adaptive image (it keeps the finer end of its bracket), else
            // "equal RMS" would flatter R(SC).
            let (rms, rsc_rms) = (num(a, "rms"), num(a, "rsc_matching_rms"));
            assert!(
                rsc_rms <= rms,
                "{scene} E_b {eb}: R(SC) match has RMS {rsc_rms} > adaptive {rms}"
            );
            // The paper's claim (Sec. 5.3), independent of speed: at equal
            // RMS the adaptive method resamples less than R(SC). Measured
            // here 2.4x-2.9x (Marschner) and 5.4x-6.2x (jaw); 1 is the claim.
            let ratio = num(a, "sample_ratio");
            assert!(
                ratio > 1.0,
                "{scene} E_b {eb}: adaptive takes more samples than R(SC) at equal RMS ({ratio})"
            );
        }
    }

    // Memory per voxel (texel formats, the paper's Table 1) on the jaw:
    // R(SC) 1 byte, plain (SC)R 2, adaptive at most 4 for 8-bit data.
    let mem = rep["bytes_per_voxel"].as_array().expect("bytes_per_voxel");
    let texel = |scene: &str, method: &str| {
        mem.iter()
            .find(|m| m[0] == scene && m[1] == method)
            .and_then(|m| m[3].as_f64())
            .unwrap_or_else(|| panic!("no {scene} {method} memory row"))
    };
    assert_eq!(texel("jaw", "rsc"), 1.0);
    assert_eq!(texel("jaw", "scr-plain"), 2.0);
    let adaptive = texel("jaw", "adaptive");
    assert!(adaptive <= 4.0, "adaptive {adaptive} B/voxel");
    // A colour table's: the volume, tau red, green, blue and sigma, and one
    // attribute byte, at most 6 B for 8-bit data.
    assert_eq!(texel("marschner_colour", "rsc"), 1.0);
    assert_eq!(texel("marschner_colour", "scr-plain"), 4.0);
    let colour = texel("marschner_colour", "adaptive");
    assert!(colour <= 6.0, "colour adaptive {colour} B/voxel");

    // Time to first image of the README's render, as processes: measured
    // cold and warm, split into passes, pipelines and the rest, with the
    // pipelines it built named.
    let startup = rep["startup"].as_array().expect("startup rows");
    let jaw = startup
        .iter()
        .find(|r| r["scene"] == "jaw")
        .expect("a jaw startup row");
    for key in [
        "cold_process_ms",
        "warm_process_ms",
        "warm_passes_ms",
        "warm_pipeline_ms",
    ] {
        let v = num(jaw, key);
        assert!(v.is_finite() && v > 0.0, "startup {key} = {v}");
    }
    let warm = num(jaw, "warm_process_ms");
    let parts =
        num(jaw, "warm_passes_ms") + num(jaw, "warm_pipeline_ms") + num(jaw, "warm_other_ms");
    assert!(
        (parts - warm).abs() < 1e-6 * warm.max(1.0),
        "the split adds up to the process time"
    );
    let built = jaw["warm_pipelines"].as_array().expect("pipelines built");
    // The adaptive render builds its attribute pass's three pipelines and
    // one ray caster, nothing more.
    assert_eq!(built.len(), 4, "{built:?}");

    // The viewer's frames after a shape change: a preview, then the frame.
    let shapes = rep["shape_changes"].as_array().expect("shape change rows");
    assert_eq!(shapes.len(), 2);
    for r in shapes {
        for key in ["preview_ms", "frame_ms"] {
            let v = num(r, key);
            assert!(v.is_finite() && v > 0.0, "{}: {key} = {v}", r["change"]);
        }
    }

    // The per-pixel mode against R(SC) at the same pixel criterion: both
    // meet it (the bisection keeps R(SC)'s step on the side that does),
    // and both were timed.
    let pixel = rep["pixel"].as_array().expect("pixel rows");
    let row = pixel
        .iter()
        .find(|r| r["scene"] == "jaw" && num(r, "pixel_error") == 1.0)
        .expect("a jaw pixel row at E = 1");
    for key in ["within", "rsc_within"] {
        assert!(num(row, key) >= 0.999, "{key} = {}", num(row, key));
    }
    for key in [
        "frame_ms",
        "rsc_ms",
        "sample_ratio",
        "speedup",
        "attribute_ms",
    ] {
        let v = num(row, key);
        assert!(v.is_finite() && v > 0.0, "pixel row {key} = {v}");
    }
    // One pass: every bound within E, every estimate within its bound.
    assert!(num(row, "error_bound_max") <= 1.0 + 1e-5);
    assert!(num(row, "error_estimate_max") <= num(row, "error_bound_max"));
    for key in ["map_covers", "bound_covers", "refined_share"] {
        let v = num(row, key);
        assert!((0.0..=1.0).contains(&v), "{key} = {v}");
    }
    // Refined: every estimate within E, the criterion met, fewer samples.
    assert!(num(row, "refined_estimate_max") <= 1.0 + 1e-5);
    assert!(num(row, "refined_within") >= 0.999);
    assert!(num(row, "refined_samples_per_ray") < num(row, "samples_per_ray"));
    let v = num(row, "refined_ms");
    assert!(v.is_finite() && v > 0.0, "refined_ms = {v}");
    // Its calibration: a factor k >= 1 whose render meets the criterion
    // (the bisection keeps the passing side), with no more samples than at
    // E (a larger quadrature budget never buys more).
    assert!(num(row, "calibrated_factor") >= 1.0);
    assert!(num(row, "calibrated_within") >= 0.999);
    assert!(num(row, "calibrated_samples_per_ray") <= num(row, "samples_per_ray"));
    let v = num(row, "calibrated_ms");
    assert!(v.is_finite() && v > 0.0, "calibrated_ms = {v}");
}

/// `bench --scale` on a small sweep: two sizes, every time measured, the 4
/// composited parts equal to the whole render to f32 rounding (the sweep's
/// own check; 1e-3 gray level is 10x the f32 rounding of a pixel's ~1e-5
/// relative error at full scale, and far below one level), and the bricked
/// render within its budget and equal to the whole.
#[test]
fn scale_sweep_reports_rows_and_exact_parts() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_precast"))
        .args(["bench", "--scale", "--scale-max", "32", "--json"])
        .env("PRECAST_VALIDATE", "1")
        .env_remove("RUST_BACKTRACE")
        .output()
        .expect("cannot run the precast binary");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    let rows = rep["rows"].as_array().expect("rows");
    let ns: Vec<f64> = rows.iter().map(|r| num(r, "n")).collect();
    assert_eq!(ns, [16.0, 32.0]);
    for r in rows {
        for key in [
            "attribute_ms",
            "raycast_ms",
            "parts_raycast_ms",
            "samples_per_ray",
        ] {
            let v = num(r, key);
            assert!(v.is_finite() && v > 0.0, "{key} = {v}");
        }
        assert_eq!(num(r, "parts"), 4.0);
        assert!(num(r, "parts_max_diff") < 1e-3, "{r}");
        // The bricked render: cut (a 16^3 volume with 3 ghost layers
        // each side cannot go far), within its budget, and the whole
        // render's image (1/256 gray level, the bricking test's bound).
        assert!(num(r, "bricks") >= 2.0, "{r}");
        assert!(
            num(r, "bricked_device_bytes_peak") <= num(r, "budget_bytes"),
            "{r}"
        );
        assert!(num(r, "bricked_max_diff") <= 1.0 / 256.0, "{r}");
        // Streamed from its file within the host budget.
        let host = num(r, "bricked_host_bytes_peak");
        assert!(host > 0.0 && host <= num(r, "host_budget_bytes"), "{r}");
        for key in ["bricked_attribute_ms", "bricked_raycast_ms"] {
            let v = num(r, key);
            assert!(v.is_finite() && v > 0.0, "{key} = {v}");
        }
    }
    assert_eq!(rep["exponents"].as_array().map(Vec::len), Some(5));
    assert!(num(&rep, "host_peak_bytes") > 0.0);
}

/// `bench --pixel --scene` on scene files of the user's own (here the
/// Marschner-Lobb scene under other names, in other folders), at the
/// `--size` asked for: each row is named by its file's stem, or by its
/// path where two files share a stem, and holds the same properties as the
/// shipped scenes' (both methods meet the criterion; the calibration keeps
/// the passing side); no shipped scene is benchmarked instead. A scene file
/// that does not exist, and a size below 8, are errors naming them.
#[test]
fn pixel_benchmark_takes_scenes_of_ones_own() {
    let dir = std::env::temp_dir().join(format!("precast-bench-own-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("other")).unwrap();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/marschner.toml");
    let scenes = [
        dir.join("own_volume.toml"),
        dir.join("twin.toml"),
        dir.join("other").join("twin.toml"),
    ];
    for s in &scenes {
        std::fs::copy(shipped, s).unwrap();
    }
    let run = |scenes: &[std::path::PathBuf], size: &str| {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_precast"));
        cmd.args(["bench", "--pixel", "--quick", "--json", "--size", size]);
        for s in scenes {
            cmd.arg("--scene").arg(s);
        }
        cmd.env("PRECAST_VALIDATE", "1")
            .env_remove("RUST_BACKTRACE")
            .output()
            .expect("cannot run the precast binary")
    };
    // 32^2 keeps three scenes' bisections cheap; the criterion (99.9 % of
    // 1024 pixels) then allows one pixel beyond E.
    let out = run(&scenes, "32");
    assert!(
        out.status.success(),
        "bench --pixel --scene failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let rep: Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(rep["validation_layer"], true);
    assert_eq!(rep["validation_errors"], 0);
    let rows = rep["pixel"].as_array().expect("pixel rows");
    assert_eq!(rows.len(), 3, "one budget (E = 1) of each scene: {rows:?}");
    let names: Vec<&str> = rows.iter().map(|r| r["scene"].as_str().unwrap()).collect();
    let path = |s: &std::path::PathBuf| s.display().to_string();
    assert_eq!(
        names,
        [
            "own_volume",
            path(&scenes[1]).as_str(),
            path(&scenes[2]).as_str()
        ]
    );
    for row in rows {
        assert_eq!(num(row, "size"), 32.0);
        assert_eq!(num(row, "pixel_error"), 1.0);
        for key in ["within", "rsc_within", "calibrated_within"] {
            assert!(num(row, key) >= 0.999, "{key} = {}", num(row, key));
        }
        assert!(num(row, "calibrated_factor") >= 1.0);
    }

    let missing = dir.join("no_such_scene.toml");
    let out = run(&[missing], "32");
    assert!(!out.status.success(), "a missing scene file must fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no_such_scene.toml") && !err.contains("panicked"),
        "the error names the file: {err}"
    );
    let out = run(&scenes[..1], "4");
    assert!(!out.status.success(), "a size below 8 must fail");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--size") && err.contains('4') && !err.contains("panicked"),
        "the error names the flag: {err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
