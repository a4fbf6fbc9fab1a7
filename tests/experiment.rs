//! `precast experiment` end to end on a small Marschner-Lobb run (64x64,
//! short lists), so CI stays fast.

mod common;

use precast::experiment::{run, ExperimentConfig};
use precast::render::Backend;

fn config(out: std::path::PathBuf) -> ExperimentConfig {
    ExperimentConfig {
        out,
        width: 64,
        height: 64,
        steps: vec![1.0, 0.25, 0.1],
        ebs: vec![0.0, 10.0],
        bits: vec![3],
        reps: 1,
        reference_backend: Backend::Gpu,
        reference_step: 0.01,
    }
}

/// The whole experiment: one CSV row per render with finite positive times
/// and RMS, the reference reused on a second run, the paper's observations
/// on R(SC) and (SC)R, Table 1 from the allocations, figure sizes.
#[test]
fn experiment_runs_end_to_end() {
    let ctx = common::ctx();
    // GPU times come from timestamp queries (lavapipe has them).
    assert!(
        ctx.supports_timestamps(),
        "the device must support timestamps for this test"
    );
    let out = std::env::temp_dir().join(format!("precast-experiment-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let scene = common::shipped("marschner.toml");
    let cfg = config(out.clone());
    let report = run(&scene, &cfg, ctx.clone(), None).unwrap();
    assert!(!report.reference_reused);

    // One row per render: 2 methods x 3 steps + 2 error bounds x 1 bit count.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    // A provenance line, the header, one row per render.
    assert!(
        lines[0].starts_with("# precast ") && lines[0].contains(&report.device),
        "{csv}"
    );
    assert!(lines[1].starts_with("method,"), "{csv}");
    assert_eq!(lines.len(), 2 + 8, "{csv}");
    for l in &lines[2..] {
        let f: Vec<&str> = l.split(',').collect();
        let (gpu, wall, rms): (f64, f64, f64) = (
            f[4].parse().unwrap(),
            f[5].parse().unwrap(),
            f[9].parse().unwrap(),
        );
        assert!(
            gpu.is_finite() && gpu > 0.0 && wall.is_finite() && wall > 0.0,
            "times in {l}"
        );
        assert!(rms.is_finite() && rms > 0.0, "RMS in {l}");
    }
    assert!(out.join("results.json").is_file());

    // R(SC): RMS falls as the step falls (Eq. 1).
    let rsc: Vec<f64> = report
        .rows
        .iter()
        .filter(|r| r.method == "rsc")
        .map(|r| r.rms)
        .collect();
    assert!(rsc.windows(2).all(|w| w[1] < w[0]), "R(SC) RMS {rsc:?}");
    // (SC)R at 0.1 is worse than R(SC) at 0.1: pre-aliasing (Sec. 5.2).
    let at = |m: &str| {
        report
            .rows
            .iter()
            .find(|r| r.method == m && r.step == Some(0.1))
            .unwrap()
            .rms
    };
    assert!(
        at("scr") > at("rsc"),
        "(SC)R {} vs R(SC) {}",
        at("scr"),
        at("rsc")
    );

    // Table 1 is the sum of the allocated buffers/images each method reads.
    let t = |m: &str| report.table1.iter().find(|r| r.method == m).unwrap().memory;
    let (rsc_m, scr_m, ad_m) = (t("rsc"), t("scr"), t("adaptive"));
    assert_eq!(rsc_m.total(), rsc_m.volume_bytes);
    assert_eq!(scr_m.total(), scr_m.tau_sigma_bytes);
    assert_eq!(
        ad_m.total(),
        rsc_m.volume_bytes + scr_m.tau_sigma_bytes + ad_m.attribute_bytes
    );
    assert!(
        ad_m.attribute_bytes >= 32 * 32 * 32,
        "the R8 attribute texture holds a byte per voxel"
    );
    assert_eq!(ad_m.texel_bytes_per_voxel, 4.0);
    assert!(report.table2.evaluation_ms.unwrap_or(0.0) > 0.0);

    // Figures: 640x480 plot; 3x2 grid of 64x64 images with labels.
    let plot = image::open(out.join("rms_vs_time.png")).unwrap();
    assert_eq!((plot.width(), plot.height()), (640, 480));
    let grid = image::open(out.join("grid.png")).unwrap();
    assert_eq!(
        (grid.width(), grid.height()),
        (3 * (64 + 8) + 8, 2 * (64 + 24 + 8) + 8)
    );

    // A second run reuses the cached reference.
    let again = run(&scene, &cfg, ctx.clone(), None).unwrap();
    assert!(again.reference_reused, "reference was rendered again");
    common::assert_validation_clean(&ctx);
    let _ = std::fs::remove_dir_all(&out);
}
