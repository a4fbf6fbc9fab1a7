//! The per-pixel mode against R(SC), each meeting the same criterion: at
//! least 99.9 % of pixels within E gray levels of the step-0.01 R(SC)
//! reference (float images). R(SC) runs with its default early
//! termination, at the largest step that meets the criterion, found by
//! bisection on log(step) with real renders; both are timed the same way
//! (ray casting, median of several renders). The attribute pass of the
//! per-pixel mode is reported beside, not in, its frame time.

use anyhow::Result;
use serde::Serialize;

use precast::gpu::GpuRenderer;
use precast::params::{Method, RenderOptions};
use precast::picture::FloatImage;
use precast::scene::Scene;

use super::timed;

/// The criterion: the share of pixels that must be within E.
const WITHIN: f64 = 0.999;

#[derive(Serialize)]
pub struct PixelRow {
    pub scene: String,
    pub size: u32,
    pub pixel_error: f64,
    /// Per-pixel mode: frame (ray casting) and attribute pass, ms.
    pub frame_ms: f64,
    pub attribute_ms: f64,
    pub samples_per_ray: f64,
    /// Share of its pixels within E of the reference, and share where its
    /// error map is at least the actual error.
    pub within: f64,
    pub map_covers: f64,
    pub error_bound_max: f64,
    /// R(SC) (with early termination) at the largest step meeting the
    /// criterion: the step, its share within E, frame ms, samples per ray.
    pub rsc_step: f64,
    pub rsc_within: f64,
    pub rsc_ms: f64,
    pub rsc_samples_per_ray: f64,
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

/// Rows for `scene` at `size`^2 and each budget.
pub fn rows(
    ctx: &std::sync::Arc<precast::gpu::Context>,
    name: &str,
    sc: &Scene,
    size: u32,
    budgets: &[f64],
    reps: usize,
    bisections: usize,
) -> Result<Vec<PixelRow>> {
    let base = RenderOptions {
        width: size,
        height: size,
        ..sc.render.clone()
    };
    let mut g = GpuRenderer::new(ctx, &sc.volume)?;
    let reference = g
        .render(
            &sc.camera,
            &sc.transfer,
            &RenderOptions {
                method: Method::Rsc,
                step: 0.01,
                ert_residual: 0.0,
                ..base.clone()
            },
        )?
        .image;
    let rsc = |step: f64| RenderOptions {
        method: Method::Rsc,
        step,
        ..base.clone()
    };
    let mut out = Vec::new();
    for &e in budgets {
        let o = RenderOptions {
            method: Method::Adaptive,
            pixel_error: Some(e),
            ..base.clone()
        };
        let mut fresh = GpuRenderer::new(ctx, &sc.volume)?;
        fresh.render(&sc.camera, &sc.transfer, &o)?;
        let attribute_ms = fresh
            .time_attribute_parts(&sc.camera, &sc.transfer, &o, reps)?
            .total_ms()
            .unwrap_or(f64::NAN);
        let (a, frame_ms) = timed(&mut fresh, sc, &o, reps)?;
        let map = a.error_map.as_ref();
        let map_covers = map.map_or(f64::NAN, |m| {
            let n = m.data.len().max(1) as f64;
            reference
                .data
                .iter()
                .zip(&a.image.data)
                .zip(&m.data)
                .filter(|((r, x), b)| {
                    (f64::from(**r) - f64::from(**x)).abs() <= f64::from(**b) + 1e-4
                })
                .count() as f64
                / n
        });
        // Largest R(SC) step meeting the criterion: bracket, then bisect.
        let (mut good, mut bad) = (0.01f64, 1.0f64);
        let ok = |g: &mut GpuRenderer, step: f64| -> Result<(bool, f64)> {
            let r = g.render(&sc.camera, &sc.transfer, &rsc(step))?;
            let w = within(&reference, &r.image, e);
            Ok((w >= WITHIN, w))
        };
        if ok(&mut g, bad)?.0 {
            good = bad;
        } else {
            for _ in 0..bisections {
                let mid = (good.ln() * 0.5 + bad.ln() * 0.5).exp();
                if ok(&mut g, mid)?.0 {
                    good = mid;
                } else {
                    bad = mid;
                }
            }
        }
        let (_, rsc_within) = ok(&mut g, good)?;
        let (r, rsc_ms) = timed(&mut g, sc, &rsc(good), reps)?;
        let rsc_spr = r.stats.mean_samples_per_ray;
        out.push(PixelRow {
            scene: name.into(),
            size,
            pixel_error: e,
            frame_ms,
            attribute_ms,
            samples_per_ray: a.stats.mean_samples_per_ray,
            within: within(&reference, &a.image, e),
            map_covers,
            error_bound_max: a.stats.error_bound_max.unwrap_or(f64::NAN),
            rsc_step: good,
            rsc_within,
            rsc_ms,
            rsc_samples_per_ray: rsc_spr,
            sample_ratio: rsc_spr / a.stats.mean_samples_per_ray,
            speedup: rsc_ms / frame_ms,
        });
    }
    Ok(out)
}

pub fn print(rows: &[PixelRow]) {
    println!(
        "\nPer-pixel mode against R(SC) (with early termination) at the largest step with {:.1} % of pixels within E of the step-0.01 reference:",
        100.0 * WITHIN
    );
    println!(
        "{:<10} {:>5} {:>5} {:>9} {:>9} {:>8} {:>8} {:>8} | {:>8} {:>8} {:>9} {:>8} {:>9} {:>8}",
        "scene",
        "size",
        "E",
        "frame ms",
        "attr ms",
        "smp/ray",
        "within",
        "map ok",
        "R(SC) st",
        "within",
        "its ms",
        "its smp",
        "smp ratio",
        "speedup"
    );
    for r in rows {
        println!(
            "{:<10} {:>5} {:>5} {:>9.1} {:>9.1} {:>8.1} {:>7.3}% {:>7.3}% | {:>8.4} {:>7.3}% {:>9.1} {:>8.1} {:>8.2}x {:>7.2}x",
            r.scene,
            r.size,
            r.pixel_error,
            r.frame_ms,
            r.attribute_ms,
            r.samples_per_ray,
            100.0 * r.within,
            100.0 * r.map_covers,
            r.rsc_step,
            100.0 * r.rsc_within,
            r.rsc_ms,
            r.rsc_samples_per_ray,
            r.sample_ratio,
            r.speedup
        );
    }
}
