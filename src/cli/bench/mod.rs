//! `precast bench`: shader-level benchmarks on the GPU path, printing numbers
//! (never asserting them). Every ratio compares runs made in this one
//! process on the same device.
//!
//! - R(SC) and (SC)R on Marschner 256^2 at steps 1, 0.5, 0.25, 0.1: GPU time,
//!   samples/s, and the (SC)R / R(SC) cost per sample, (SC)R read from the
//!   cell-gathered R8 tau/sigma (the default) and from the plain textures;
//! - the adaptive method on Marschner and the jaw: attribute-pass time,
//!   frame time at E_b = 0, 1, 10, RMS to the step-0.01 R(SC) reference, and
//!   R(SC) at the step whose RMS matches (found by bisection on log(step)
//!   between rendered steps), rendered and timed in the same run;
//! - GPU memory per voxel of each method (allocated image sizes).

mod pixel;
mod projection;
mod scale;
mod startup;
mod sweep;
mod table;

use sweep::ScalingRow;

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::Serialize;

use precast::gpu::{Context, ContextOptions, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::picture::rms_u8;
use precast::scene::Scene;
use precast::stats::median;

use super::parse_size;
use super::progress::Bar;

#[derive(Serialize)]
struct PassRow {
    scene: String,
    method: String,
    step: Option<f64>,
    eb: Option<f64>,
    gpu_ms: f64,
    samples: u64,
    samples_per_s: f64,
    rms: Option<f64>,
}

#[derive(Serialize)]
struct AdaptiveRow {
    scene: String,
    eb: f64,
    bits: u32,
    attribute_ms: f64,
    frame_ms: f64,
    rms: f64,
    scr_fraction: f64,
    mean_samples_per_ray: f64,
    rsc_matching_step: f64,
    rsc_matching_rms: f64,
    rsc_matching_ms: f64,
    /// R(SC)'s samples per ray at the matching step.
    rsc_matching_samples_per_ray: f64,
    /// R(SC)'s samples over the adaptive method's, at equal RMS: the speedup
    /// on a device where a sample costs the same in either caster and the
    /// region walk is free (llvmpipe runs both sides of every branch, so
    /// there an adaptive sample costs at least a constant-step one).
    sample_ratio: f64,
    speedup: f64,
}

#[derive(Serialize)]
struct Report {
    /// What made these numbers (build, device, date).
    provenance: precast::provenance::Provenance,
    device: String,
    driver: String,
    size: u32,
    passes: Vec<PassRow>,
    /// (step, cell-gathered (SC)R / R(SC), plain (SC)R / R(SC)).
    scr_over_rsc_cost_per_sample: Vec<(f64, f64, f64)>,
    adaptive: Vec<AdaptiveRow>,
    bytes_per_voxel: Vec<(String, String, f64, f64)>,
    scaling: Vec<ScalingRow>,
    /// Fitted exponent k of time ~ n^k per (axis, method).
    exponents: Vec<(String, String, f64)>,
    /// Whether the Vulkan validation layer was on (PRECAST_VALIDATE=1), and
    /// the errors it reported over the whole run (any fails the command).
    validation_layer: bool,
    validation_errors: u32,
    /// Time to first image of shipped scenes as processes, cold and warm.
    startup: Vec<startup::StartupRow>,
    /// The viewer's next frame after a transfer-function shape change.
    shape_changes: Vec<startup::ShapeChangeRow>,
    /// The per-pixel mode against R(SC) at equal pixel criterion.
    pixel: Vec<pixel::PixelRow>,
}

/// Least-squares slope of log(y) against log(x).
pub(crate) fn loglog_slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |a, p| (a.0 + p.0.ln(), a.1 + p.1.ln()));
    let (mx, my) = (sx / n, sy / n);
    let (num, den) = points.iter().fold((0.0, 0.0), |a, p| {
        let dx = p.0.ln() - mx;
        (a.0 + dx * (p.1.ln() - my), a.1 + dx * dx)
    });
    num / den
}

/// Median GPU ray-casting time of one render's repeats after a warm-up
/// (`timed_in_turns` with one render: its round count).
pub(crate) fn timed(
    r: &mut GpuRenderer,
    sc: &Scene,
    o: &RenderOptions,
    reps: usize,
) -> Result<(precast::render::Rendered, f64)> {
    let [one] = timed_in_turns::<1>(reps, |_| Ok(r.render(&sc.camera, &sc.transfer, o)?))?;
    Ok(one)
}

/// `N` renders (`render(j)` for j in 0..N) timed in turns: every round
/// renders each once, for an odd count of rounds (at least 3 where `reps`
/// > 1, so that the median is one render, not the larger of two: this
/// VM's hiccups only ever slow a render down; covering about 0.6 s of the
/// slowest render's ray casting, at most 15; `reps` rounds otherwise);
/// each render's ray casting time is the median of its rounds, so that a
/// slow spell of the machine weighs on all of them alike (on a 2-core VM
/// timings drift by 15-50 % between runs). Returns each render's last
/// result and its time.
pub(crate) fn timed_in_turns<const N: usize>(
    reps: usize,
    mut render: impl FnMut(usize) -> Result<precast::render::Rendered>,
) -> Result<[(precast::render::Rendered, f64); N]> {
    let ms = |r: &precast::render::Rendered| r.stats.raycast_ms.unwrap_or(r.stats.wall_ms);
    let mut last = Vec::with_capacity(N);
    let mut times: Vec<Vec<f64>> = vec![Vec::new(); N];
    for j in 0..N {
        // A first render of each (its first dispatch may compile).
        last.push(render(j)?);
    }
    let slowest = last.iter().map(ms).fold(1e-3, f64::max);
    let rounds = if reps > 1 {
        ((600.0 / slowest).ceil() as usize).clamp(reps.max(3), 15) | 1
    } else {
        reps
    };
    for _ in 0..rounds {
        for (j, t) in times.iter_mut().enumerate() {
            let r = render(j)?;
            t.push(ms(&r));
            last[j] = r;
        }
    }
    let out: Vec<(precast::render::Rendered, f64)> = last
        .into_iter()
        .zip(times)
        .map(|(r, t)| (r, median(t).unwrap_or(f64::NAN)))
        .collect();
    out.try_into()
        .map_err(|_| anyhow::anyhow!("timed_in_turns: {N} renders expected"))
}

/// Prints one kind of rows alone (`--pixel`, `--pixel --blend`), after
/// checking the validation layer: as JSON with the full report's keys for
/// them beside its provenance and device, or as the provenance line and
/// `print`'s table.
fn rows_report<R: serde::Serialize>(
    ctx: &Context,
    json: bool,
    key: &str,
    rows: &[R],
    print: impl FnOnce(),
) -> Result<()> {
    crate::cli::check_validation(ctx)?;
    let provenance = precast::provenance::Provenance::new(ctx.device_name(), ctx.driver_info());
    if json {
        let mut rep = serde_json::json!({
            "provenance": provenance,
            "device": ctx.device_name(),
            "driver": ctx.driver_info(),
            "validation_layer": ctx.validation_enabled(),
            "validation_errors": ctx.validation_errors(),
        });
        rep[key] = serde_json::to_value(rows)?;
        println!("{}", serde_json::to_string(&rep)?);
    } else {
        println!("{}", provenance.line());
        print();
    }
    Ok(())
}

/// Shader benchmarks (GPU times, samples/s, ratios).
#[derive(clap::Args)]
pub struct Args {
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    /// Smaller sizes, for a quick check.
    #[arg(long)]
    quick: bool,
    /// Only the volume-size sweep of the benchmark volume, 64^3 up to
    /// --scale-max (attribute pass, ray casting whole and in 4 parts).
    #[arg(long)]
    scale: bool,
    /// Largest edge of the --scale sweep (a power of two times 64 is reached
    /// by doubling).
    #[arg(long, default_value_t = 512)]
    scale_max: u32,
    /// Only the per-pixel rows: the per-pixel mode against R(SC) at its
    /// bisected step (with --quick: the jaw at 64^2, E = 1).
    #[arg(long, conflicts_with = "scale")]
    pixel: bool,
    /// With --pixel: the per-pixel rows of these scene files instead of
    /// the shipped scenes (repeatable), e.g. CT data of your own.
    #[arg(long, value_name = "SCENE.toml", requires = "pixel")]
    scene: Vec<PathBuf>,
    /// With --pixel: the rows' image size WxH (or N for NxN), each side at
    /// least 8 (default 256x256, as in the full report; 64x64 with --quick).
    #[arg(long, value_name = "WxH", requires = "pixel")]
    size: Option<String>,
    /// With --pixel: rows of this value projection under the pixel
    /// budget against the same projection at its largest constant R(SC)
    /// step meeting the criterion (shipped scenes: the head CT and the
    /// phantom, or --scene files).
    #[arg(long, value_enum, requires = "pixel")]
    blend: Option<precast::blend::Blend>,
    /// Vulkan device by index or name substring (see `precast info`).
    #[arg(long)]
    device: Option<String>,
}

pub fn run(a: Args) -> Result<()> {
    let (json, quick) = (a.json, a.quick);
    let pixel_size = a.size.as_deref().map(parse_size).transpose()?;
    if let (Some(s), Some((w, h))) = (&a.size, pixel_size) {
        if w.min(h) < 8 {
            anyhow::bail!("--size must be at least 8 on each side, got {s}");
        }
    }
    let ctx = Context::new(&ContextOptions::from_env(a.device))?;
    if a.scale {
        if !(16..=1024).contains(&a.scale_max) {
            anyhow::bail!("--scale-max must be in 16..=1024, got {}", a.scale_max);
        }
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
        let rep = scale::run(&ctx, &root, a.scale_max, json)?;
        crate::cli::check_validation(&ctx)?;
        if json {
            println!("{}", serde_json::to_string(&rep)?);
        } else {
            scale::print(&rep);
        }
        return Ok(());
    }
    let size = if quick { 128 } else { 256 };
    let reps = if quick { 1 } else { 3 };
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    if let Some(blend) = a.blend.filter(|b| b.projects()) {
        let shipped: &[&str] = if quick {
            &["head_ct"]
        } else {
            &["head_ct", "shepp_logan"]
        };
        let scenes = pixel::named_scenes(&root, &a.scene, shipped);
        let rows = projection::run(&ctx, &scenes, blend, quick, pixel_size, reps)?;
        return rows_report(&ctx, json, "projection", &rows, || projection::print(&rows));
    }
    if a.pixel {
        let bar = Bar::new(pixel::scene_count(&a.scene, quick) as u64, "scenes");
        let rows =
            pixel::shipped_or_own(&ctx, &root, &a.scene, quick, pixel_size, reps, json, &bar)?;
        drop(bar);
        return rows_report(&ctx, json, "pixel", &rows, || pixel::print(&rows));
    }
    let mut rep = Report {
        provenance: precast::provenance::Provenance::new(ctx.device_name(), ctx.driver_info()),
        device: ctx.device_name().into(),
        driver: ctx.driver_info().into(),
        size,
        passes: vec![],
        scr_over_rsc_cost_per_sample: vec![],
        adaptive: vec![],
        bytes_per_voxel: vec![],
        scaling: vec![],
        exponents: vec![],
        validation_layer: ctx.validation_enabled(),
        validation_errors: 0,
        startup: vec![],
        shape_changes: vec![],
        pixel: vec![],
    };
    let colour: &[&str] = if quick {
        &["marschner_colour"]
    } else {
        &["marschner_colour", "head_ct_colour"]
    };
    let (scenes, warm_runs): (&[&str], usize) = if quick {
        (&["jaw"], 1)
    } else {
        (&["jaw", "marschner", "head_ct"], 3)
    };
    // Stages: the two pass scenes, the colour scenes, the scaling sweeps,
    // the per-pixel scenes, start-up and the shape changes.
    let stages = 2 + colour.len() + 1 + pixel::scene_count(&[], quick) + 2;
    let bar = Bar::new(stages as u64, "stages");
    for name in ["marschner", "jaw"] {
        bar.set_message(format!("[{name}]"));
        let sc = Scene::load(&root.join(format!("{name}.toml")))?;
        let mut r = GpuRenderer::new(&ctx, &sc.volume)?;
        let base = RenderOptions {
            width: size,
            height: size,
            ..sc.render.clone()
        };
        let opt = |m: Method, step: f64, eb: f64| RenderOptions {
            method: m,
            step,
            eb,
            ..base.clone()
        };
        let plain = |o: RenderOptions| RenderOptions {
            scr_cells: false,
            ..o
        };
        if !json {
            bar.note(format_args!("[{name}] reference: R(SC) step 0.01 ..."));
        }
        let reference = r
            .render(&sc.camera, &sc.transfer, &opt(Method::Rsc, 0.01, 0.0))?
            .image
            .to_u8();
        let rms = |img: &precast::picture::FloatImage| {
            rms_u8(&reference, &img.to_u8()).unwrap_or(f64::NAN)
        };
        // Constant-step methods.
        let mut curve = Vec::new(); // (step, rms, ms) for R(SC)
        for step in [1.0, 0.5, 0.25, 0.1, 0.05] {
            // (SC)R from the cell-gathered R8 tau/sigma (the default) and
            // from the plain textures.
            let mut per_sample = [0.0; 3];
            let runs = [
                ("rsc", opt(Method::Rsc, step, 0.0)),
                ("scr", opt(Method::Scr, step, 0.0)),
                ("scr-plain", plain(opt(Method::Scr, step, 0.0))),
            ];
            for (k, (label, o)) in runs.into_iter().enumerate() {
                if o.method == Method::Scr && step < 0.1 {
                    continue;
                }
                let (out, ms) = timed(&mut r, &sc, &o, reps)?;
                let e = rms(&out.image);
                per_sample[k] = ms / out.stats.samples as f64;
                if o.method == Method::Rsc {
                    curve.push((step, e, ms));
                }
                rep.passes.push(PassRow {
                    scene: name.into(),
                    method: label.into(),
                    step: Some(step),
                    eb: None,
                    gpu_ms: ms,
                    samples: out.stats.samples,
                    samples_per_s: out.stats.samples as f64 / (ms * 1e-3),
                    rms: Some(e),
                });
            }
            if name == "marschner" && per_sample[1] > 0.0 {
                rep.scr_over_rsc_cost_per_sample.push((
                    step,
                    per_sample[1] / per_sample[0],
                    per_sample[2] / per_sample[0],
                ));
            }
        }
        // Adaptive.
        for eb in [0.0, 1.0, 10.0] {
            let o = opt(Method::Adaptive, base.step, eb);
            let mut fresh = GpuRenderer::new(&ctx, &sc.volume)?;
            fresh.render(&sc.camera, &sc.transfer, &o)?;
            // The attribute pass of a render runs once, with whatever the
            // device does on a pipeline's first use (llvmpipe compiles
            // then); time it like a frame instead: the median of `reps`
            // runs of all its dispatches.
            let attribute_ms = fresh
                .time_attribute_parts(&sc.camera, &sc.transfer, &o, reps)?
                .total_ms()
                .unwrap_or(f64::NAN);
            let (out, ms) = timed(&mut fresh, &sc, &o, reps)?;
            let e = rms(&out.image);
            // R(SC) step with the same RMS: bracket on the measured curve,
            // then bisect on log(step) with real renders.
            let (mut lo, mut hi) = (0.01f64, 1.0f64);
            for w in curve.windows(2) {
                let ((s0, e0, _), (s1, e1, _)) = (w[0], w[1]);
                if e0 >= e && e1 <= e {
                    (lo, hi) = (s1, s0);
                }
            }
            let (mut best_step, mut best_rms, mut best_ms) = (lo, f64::NAN, f64::NAN);
            let mut best_spr = f64::NAN;
            for _ in 0..if quick { 3 } else { 5 } {
                let mid = (lo.ln() * 0.5 + hi.ln() * 0.5).exp();
                let (ro, rms_ms) = timed(&mut r, &sc, &opt(Method::Rsc, mid, 0.0), reps.min(1))?;
                let re = rms(&ro.image);
                (best_step, best_rms, best_ms) = (mid, re, rms_ms);
                best_spr = ro.stats.mean_samples_per_ray;
                if re > e {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            // Time the matching step properly.
            let (ro, rms_ms) = timed(&mut r, &sc, &opt(Method::Rsc, lo, 0.0), reps)?;
            if rms(&ro.image) <= e {
                (best_step, best_rms, best_ms) = (lo, rms(&ro.image), rms_ms);
                best_spr = ro.stats.mean_samples_per_ray;
            }
            rep.adaptive.push(AdaptiveRow {
                scene: name.into(),
                eb,
                bits: o.bits,
                attribute_ms,
                frame_ms: ms,
                rms: e,
                scr_fraction: out.stats.scr_fraction,
                mean_samples_per_ray: out.stats.mean_samples_per_ray,
                rsc_matching_step: best_step,
                rsc_matching_rms: best_rms,
                rsc_matching_ms: best_ms,
                rsc_matching_samples_per_ray: best_spr,
                sample_ratio: best_spr / out.stats.mean_samples_per_ray,
                speedup: best_ms / ms,
            });
            if eb == 0.0 {
                // (SC)R's from `r`, which rendered it with both layouts.
                let mems = [
                    ("rsc", fresh.memory(Method::Rsc, false)),
                    ("scr", r.memory(Method::Scr, true)),
                    ("scr-plain", r.memory(Method::Scr, false)),
                    ("adaptive", fresh.memory(Method::Adaptive, false)),
                ];
                for (label, mem) in mems {
                    rep.bytes_per_voxel.push((
                        name.into(),
                        label.into(),
                        mem.bytes_per_voxel(),
                        mem.texel_bytes_per_voxel,
                    ));
                }
            }
        }
        bar.inc();
    }
    // Table 1 for colour tables: one attribute pass holds the three
    // components' tau and sigma in one RGBA texture beside one attribute
    // byte (an 8x8 render of each method allocates what it reads).
    for name in colour {
        bar.set_message(format!("[{name}]"));
        let sc = Scene::load(&root.join(format!("{name}.toml")))?;
        let mut r = GpuRenderer::new(&ctx, &sc.volume)?;
        for (label, m) in [
            ("rsc", Method::Rsc),
            ("scr-plain", Method::Scr),
            ("adaptive", Method::Adaptive),
        ] {
            let o = RenderOptions {
                method: m,
                width: 8,
                height: 8,
                ..sc.render.clone()
            };
            r.render(&sc.camera, &sc.transfer, &o)?;
            let mem = r.memory(m, false);
            rep.bytes_per_voxel.push((
                (*name).into(),
                label.into(),
                mem.bytes_per_voxel(),
                mem.texel_bytes_per_voxel,
            ));
        }
        bar.inc();
    }
    bar.set_message("[scaling]");
    if !json {
        bar.note("[scaling] image and volume sweeps ...");
    }
    let marschner = Scene::load(&root.join("marschner.toml"))?;
    sweep::run(&ctx, &marschner, quick, &mut rep)?;
    bar.inc();
    rep.pixel = pixel::shipped_or_own(&ctx, &root, &[], quick, None, reps, json, &bar)?;
    bar.set_message("[startup]");
    if !json {
        bar.note("[startup] time to first image, cold and warm ...");
    }
    rep.startup = startup::startup(&root, scenes, warm_runs)?;
    bar.inc();
    bar.set_message("[shape changes]");
    let jaw = Scene::load(&root.join("jaw.toml"))?;
    rep.shape_changes = startup::shape_changes(&ctx, "jaw", &jaw)?;
    bar.inc();
    drop(bar);
    rep.validation_errors = ctx.validation_errors();
    if json {
        println!("{}", serde_json::to_string(&rep)?);
        return super::check_validation(&ctx);
    }
    println!("{}, images {size}x{size}", rep.provenance.line());
    use table::{f, label, num, pct, times, Table};
    println!();
    let t = Table::new(&[
        label("scene", 10),
        label("method", 9),
        num("step", 6),
        num("GPU ms", 10),
        num("samples", 11),
        num("samples/s", 12),
        num("RMS", 8),
    ]);
    for p in &rep.passes {
        t.row(&[
            p.scene.clone(),
            p.method.clone(),
            p.step.map(|s| s.to_string()).unwrap_or_default(),
            f(p.gpu_ms, 1),
            p.samples.to_string(),
            format!("{:.3e}", p.samples_per_s),
            f(p.rms.unwrap_or(f64::NAN), 3),
        ]);
    }
    println!("\n(SC)R / R(SC) cost per sample (Marschner; cell-gathered, plain textures):");
    for (s, q, p) in &rep.scr_over_rsc_cost_per_sample {
        println!("  step {s:<5} {q:.3}  {p:.3}");
    }
    println!();
    let t = Table::new(&[
        label("scene", 10),
        num("E_b", 5),
        num("bits", 4),
        num("attr ms", 9),
        num("frame ms", 9),
        num("RMS", 7),
        num("(SC)R", 6),
        num("smp/ray", 8),
        num("R(SC) st", 9),
        num("its RMS", 8),
        num("its ms", 9),
        num("its smp", 8),
        num("smp ratio", 9),
        num("speedup", 8),
    ]);
    for a in &rep.adaptive {
        t.row(&[
            a.scene.clone(),
            a.eb.to_string(),
            a.bits.to_string(),
            f(a.attribute_ms, 1),
            f(a.frame_ms, 1),
            f(a.rms, 3),
            pct(a.scr_fraction, 0),
            f(a.mean_samples_per_ray, 1),
            f(a.rsc_matching_step, 4),
            f(a.rsc_matching_rms, 3),
            f(a.rsc_matching_ms, 1),
            f(a.rsc_matching_samples_per_ray, 1),
            times(a.sample_ratio),
            times(a.speedup),
        ]);
    }
    println!(
        "\nGPU memory per voxel of what each method reads (allocated bytes; texel-format bytes):"
    );
    for (s, m, b, t) in &rep.bytes_per_voxel {
        println!("  {s:<16} {m:<9} {b:.3}  {t:.3}");
    }
    sweep::print(&rep);
    pixel::print(&rep.pixel);
    startup::print(&rep.startup, &rep.shape_changes);
    super::check_validation(&ctx)
}
