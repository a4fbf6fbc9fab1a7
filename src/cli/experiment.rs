//! `precast experiment`: the paper's evaluation for one scene
//! (`precast::experiment`), with a progress bar and a text report.

use std::path::PathBuf;

use anyhow::Result;

use precast::render::Backend;

use super::progress::Bar;
use super::{check_validation, context, fmt_ms, load_scene, parse_size};

/// Reproduce the paper's evaluation for one scene (Figs. 3-6, Tables 1-2).
#[derive(clap::Args)]
pub struct Args {
    /// The scene file (.toml).
    scene: PathBuf,
    /// Output folder (results.csv/json, images/, rms_vs_time.png, grid.png).
    #[arg(short, long, value_name = "DIR", default_value = "experiment")]
    out: PathBuf,
    /// Image size WxH, or N for NxN (the paper: 256).
    #[arg(long, value_name = "WxH", default_value = "256")]
    size: String,
    /// Steps of R(SC) and (SC)R.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 0.5, 0.25, 0.1])]
    steps: Vec<f64>,
    /// Error bounds of the adaptive method.
    #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 0.5, 1.0, 2.0, 5.0, 10.0])]
    ebs: Vec<f64>,
    /// RRL bit counts of the adaptive method.
    #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2, 3])]
    bits: Vec<u32>,
    /// Timed repeats after a warm-up (median reported).
    #[arg(long, default_value_t = 3)]
    reps: usize,
    /// Backend of the step-0.01 reference.
    #[arg(long, value_enum, default_value = "gpu")]
    reference_backend: Backend,
    /// Vulkan device by index or name substring (see `precast info`).
    #[arg(long)]
    device: Option<String>,
    /// Turn on the Vulkan validation layer (also PRECAST_VALIDATE=1).
    #[arg(long)]
    validate: bool,
}

pub fn run(a: Args) -> Result<()> {
    let (width, height) = parse_size(&a.size)?;
    let cfg = precast::experiment::ExperimentConfig {
        out: a.out,
        width,
        height,
        steps: a.steps,
        ebs: a.ebs,
        bits: a.bits,
        reps: a.reps,
        reference_backend: a.reference_backend,
        reference_step: 0.01,
    };
    let sc = load_scene(&a.scene)?;
    let ctx = context(a.device, a.validate)?;
    let total = 1 + 2 * cfg.steps.len() + cfg.ebs.len() * cfg.bits.len();
    let bar = Bar::new(total as u64, "renders");
    let report = precast::experiment::run(&sc, &cfg, ctx.clone(), Some(bar.inner()))?;
    drop(bar);
    check_validation(&ctx)?;
    let reference = if report.reference_reused {
        "reused from cache".to_string()
    } else {
        format!("rendered ({})", fmt_ms(report.reference_ms))
    };
    println!(
        "{} on {} at {}x{}; reference {reference}",
        report.scene, report.device, cfg.width, cfg.height
    );
    println!(
        "{:<9} {:>6} {:>5} {:>4} {:>10} {:>10} {:>9} {:>8}",
        "method", "step", "E_b", "bits", "GPU ms", "wall ms", "smp/ray", "RMS"
    );
    let o = |v: Option<String>| v.unwrap_or_default();
    for r in &report.rows {
        println!(
            "{:<9} {:>6} {:>5} {:>4} {:>10.1} {:>10.1} {:>9.1} {:>8.3}",
            r.method,
            o(r.step.map(|v| v.to_string())),
            o(r.eb.map(|v| v.to_string())),
            o(r.bits.map(|v| v.to_string())),
            r.gpu_ms,
            r.wall_ms,
            r.samples_per_ray,
            r.rms
        );
    }
    println!("Table 1, bytes per voxel (allocated images/buffers; texel formats; the paper):");
    for t in &report.table1 {
        println!(
            "  {:<20} {:>6.3}  {:>6.3}  (paper {:.1})",
            t.method, t.bytes_per_voxel, t.memory.texel_bytes_per_voxel, t.paper_bytes_per_voxel
        );
    }
    let t2 = &report.table2;
    let part = |v: Option<f64>| match v {
        // The wavelet part is a difference of two medians, clamped at 0:
        // 0 means it is below what the timer resolves against their noise.
        Some(x) if x <= 0.0 => "below timer resolution".to_string(),
        other => fmt_ms(other),
    };
    println!(
        "Table 2, attribute pass: tau/sigma evaluation {}, wavelets + attributes {}, RMF support check {}",
        fmt_ms(t2.evaluation_ms),
        part(t2.wavelet_ms),
        fmt_ms(t2.support_ms)
    );
    println!("wrote {}", cfg.out.display());
    Ok(())
}
