//! `bench --pixel --blend mip|minip|average`: a value projection under a
//! pixel budget (the adaptive method's, `cpu::project::march_pixel`)
//! against the same projection at a constant R(SC) step, each meeting the
//! criterion of the per-pixel rows: at least 99.9 % of pixels within E
//! gray levels of the projection at step 0.01. The constant step is the
//! largest meeting it, bisected on log(step) with real renders; both are
//! timed in turns (ray casting; medians over rounds). The regions' value
//! bounds (made on the host once per volume) are reported beside the
//! frame time, not in it.

use anyhow::Result;
use serde::Serialize;

use precast::blend::Blend;
use precast::gpu::{Context, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::picture::FloatImage;
use precast::scene::Scene;

use super::timed_in_turns;
use crate::cli::progress::Bar;

/// The criterion: the share of pixels that must be within E.
const WITHIN: f64 = 0.999;
/// The constant step's bisection range (voxels).
const STEPS: (f64, f64) = (0.01, 8.0);

#[derive(Serialize)]
pub struct ProjectionRow {
    pub scene: String,
    pub blend: String,
    pub size: u32,
    pub pixel_error: f64,
    /// Under the budget: ray casting ms, the bounds' ms (host, once per
    /// volume), samples per ray, share within E, share where its map (the
    /// per-ray bound) is at least the actual error, and the median map /
    /// actual error where that is at least 0.1 gray level.
    pub frame_ms: f64,
    pub bounds_ms: f64,
    pub samples_per_ray: f64,
    pub within: f64,
    pub map_covers: f64,
    pub map_ratio_median: f64,
    pub error_bound_max: f64,
    /// The constant R(SC) step meeting the criterion: the step, its share
    /// within E, ms, samples per ray; and the ratios.
    pub step: f64,
    pub step_within: f64,
    pub step_ms: f64,
    pub step_samples_per_ray: f64,
    pub sample_ratio: f64,
    pub speedup: f64,
}

fn within(reference: &FloatImage, image: &FloatImage, e: f64) -> f64 {
    let n = reference.data.len().max(1) as f64;
    reference
        .data
        .iter()
        .zip(&image.data)
        .filter(|(r, a)| (f64::from(**r) - f64::from(**a)).abs() <= e)
        .count() as f64
        / n
}

/// Rows for `sc` at `size` and each budget.
#[allow(clippy::too_many_arguments)]
pub fn rows(
    ctx: &std::sync::Arc<Context>,
    name: &str,
    sc: &Scene,
    blend: Blend,
    size: (u32, u32),
    budgets: &[f64],
    reps: usize,
    bisections: usize,
) -> Result<Vec<ProjectionRow>> {
    let base = RenderOptions {
        width: size.0,
        height: size.1,
        blend,
        pixel_error: None,
        ..sc.render.clone()
    };
    let constant = |step: f64| RenderOptions {
        method: Method::Rsc,
        step,
        ..base.clone()
    };
    let mut g = GpuRenderer::new(ctx, &sc.volume)?;
    let reference = g.render(&sc.camera, &sc.transfer, &constant(0.01))?.image;
    let mut out = Vec::new();
    for &e in budgets {
        let o = RenderOptions {
            method: Method::Adaptive,
            pixel_error: Some(e),
            ..base.clone()
        };
        let mut fresh = GpuRenderer::new(ctx, &sc.volume)?;
        let first = fresh.render(&sc.camera, &sc.transfer, &o)?;
        let bounds_ms = first.stats.attribute_ms.unwrap_or(f64::NAN);
        let a = fresh.render(&sc.camera, &sc.transfer, &o)?;
        let actual: Vec<f64> = reference
            .data
            .iter()
            .zip(&a.image.data)
            .map(|(r, x)| (f64::from(*r) - f64::from(*x)).abs())
            .collect();
        let map = a.error_map.as_ref().map(|m| &m.data[..]).unwrap_or(&[]);
        let n = actual.len().max(1) as f64;
        // (1e-4: the f32 rounding of both images.)
        let map_covers = actual
            .iter()
            .zip(map)
            .filter(|(x, m)| **x <= f64::from(**m) + 1e-4)
            .count() as f64
            / n;
        let map_ratio_median = precast::stats::median(
            actual
                .iter()
                .zip(map)
                .filter(|(x, _)| **x >= 0.1)
                .map(|(x, m)| f64::from(*m) / x)
                .collect(),
        )
        .unwrap_or(f64::NAN);
        let (lo, hi) = STEPS;
        let good = if within(
            &reference,
            &g.render(&sc.camera, &sc.transfer, &constant(hi))?.image,
            e,
        ) >= WITHIN
        {
            hi
        } else {
            let (mut good, mut bad) = (lo, hi);
            for _ in 0..bisections {
                let mid = (good.ln() * 0.5 + bad.ln() * 0.5).exp();
                let r = g.render(&sc.camera, &sc.transfer, &constant(mid))?;
                if within(&reference, &r.image, e) >= WITHIN {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
            good
        };
        let c = g.render(&sc.camera, &sc.transfer, &constant(good))?;
        let jobs = [o.clone(), constant(good)];
        let [(_, frame_ms), (_, step_ms)] = timed_in_turns::<2>(reps, |j| {
            let r = if j == 0 { &mut fresh } else { &mut g };
            Ok(r.render(&sc.camera, &sc.transfer, &jobs[j])?)
        })?;
        out.push(ProjectionRow {
            scene: name.into(),
            blend: blend.name().into(),
            size: size.0,
            pixel_error: e,
            frame_ms,
            bounds_ms,
            samples_per_ray: a.stats.mean_samples_per_ray,
            within: within(&reference, &a.image, e),
            map_covers,
            map_ratio_median,
            error_bound_max: a.stats.error_bound_max.unwrap_or(f64::NAN),
            step: good,
            step_within: within(&reference, &c.image, e),
            step_ms,
            step_samples_per_ray: c.stats.mean_samples_per_ray,
            sample_ratio: c.stats.mean_samples_per_ray / a.stats.mean_samples_per_ray,
            speedup: step_ms / frame_ms,
        });
    }
    Ok(out)
}

/// The rows of `scenes` (named) for `blend`: E = 2, 1, 0.5 at 256^2
/// (`--quick`: E = 1 at 64^2, fewer bisection steps), or at `size`.
pub fn run(
    ctx: &std::sync::Arc<Context>,
    scenes: &[(String, std::path::PathBuf)],
    blend: Blend,
    quick: bool,
    size: Option<(u32, u32)>,
    reps: usize,
) -> Result<Vec<ProjectionRow>> {
    let (budgets, bisections): (&[f64], usize) = if quick {
        (&[1.0], 4)
    } else {
        (&[2.0, 1.0, 0.5], 8)
    };
    let edge = if quick { 64 } else { 256 };
    let size = size.unwrap_or((edge, edge));
    let bar = Bar::new(scenes.len() as u64, "scenes");
    let mut out = Vec::new();
    for (name, path) in scenes {
        bar.set_message(format!("[projection] {name}"));
        let sc = Scene::load(path)?;
        out.extend(rows(
            ctx, name, &sc, blend, size, budgets, reps, bisections,
        )?);
        bar.inc();
    }
    Ok(out)
}

pub fn print(rows: &[ProjectionRow]) {
    use super::table::{f, label, num, pct, times, Col, Table, SEP};
    const KEY: [Col; 4] = [
        label("scene", 10),
        label("blend", 7),
        num("size", 5),
        num("E", 5),
    ];
    println!(
        "\nProjections under a pixel budget against a constant R(SC) step, both with {:.1} % of pixels within E of the step-0.01 projection:",
        100.0 * WITHIN
    );
    let t = Table::new(
        &[
            &KEY[..],
            &[
                num("frame ms", 9),
                num("bnds ms", 9),
                num("smp/ray", 8),
                num("within", 8),
                num("map ok", 8),
                num("map/act", 8),
                SEP,
                num("step", 7),
                num("within", 8),
                num("its ms", 9),
                num("its smp", 8),
                num("smp ratio", 9),
                num("speedup", 8),
            ],
        ]
        .concat(),
    );
    for r in rows {
        t.row(&[
            r.scene.clone(),
            r.blend.clone(),
            r.size.to_string(),
            r.pixel_error.to_string(),
            f(r.frame_ms, 1),
            f(r.bounds_ms, 1),
            f(r.samples_per_ray, 1),
            pct(r.within, 3),
            pct(r.map_covers, 3),
            f(r.map_ratio_median, 2),
            f(r.step, 4),
            pct(r.step_within, 3),
            f(r.step_ms, 1),
            f(r.step_samples_per_ray, 1),
            times(r.sample_ratio),
            times(r.speedup),
        ]);
    }
}
