//! The per-pixel mode against R(SC), each meeting the same criterion: at
//! least 99.9 % of pixels within E gray levels of the step-0.01 R(SC)
//! reference (float images). R(SC) runs with its default early
//! termination, at the largest step that meets the criterion, found by
//! bisection on log(step) with real renders; both are timed the same way
//! and in turns (ray casting; rounds that render each row's configurations
//! once each, medians over the rounds). The attribute pass of the
//! per-pixel mode is reported beside, not in, its frame time.
//!
//! Beside each row, the per-pixel mode is also calibrated the way R(SC) is:
//! the largest factor k such that a render whose quadrature is asked for k
//! E (its early termination still leaving at most E) has 99.9 % of its
//! pixels within E, bisected on log(k) in [1, 64] with real renders. k
//! measures how far the quadrature's bound is above the actual error at
//! the criterion (its conservatism), and the time ratio at k E is what the
//! allocation and the walk would give with a bound that tight. It is a
//! measurement, not a mode: k is known only after comparing with the
//! reference.

use anyhow::Result;
use serde::Serialize;

use precast::gpu::GpuRenderer;
use precast::params::{Method, RenderOptions};
use precast::picture::FloatImage;
use precast::scene::Scene;

use std::path::{Path, PathBuf};

use precast::gpu::Context;

use super::timed_in_turns;
use crate::cli::progress::Bar;

/// The criterion: the share of pixels that must be within E.
const WITHIN: f64 = 0.999;

/// The refined rows' first-pass factor (`--refine`).
const REFINED: f64 = 3.0;
/// What the step-0.01 reference cannot resolve (gray levels): its f32
/// rounding, measured against the f64 CPU reference at the same step, is
/// below this on every benchmarked volume (docs/performance.md). A map
/// that misses the actual error by less is not counted a miss in
/// `map_covers_resolved`.
const REFERENCE_ACCURACY: f64 = 0.02;

#[derive(Serialize)]
pub struct PixelRow {
    pub scene: String,
    /// The image's width, its edge for a square image (all default rows).
    pub size: u32,
    /// The image's height where it differs from the width.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub height: Option<u32>,
    pub pixel_error: f64,
    /// Per-pixel mode: frame (ray casting) and attribute pass, ms.
    pub frame_ms: f64,
    pub attribute_ms: f64,
    pub samples_per_ray: f64,
    /// Share of its pixels within E of the reference, and share where its
    /// error map is at least the actual error.
    pub within: f64,
    pub map_covers: f64,
    /// The share where the estimate map is at least the actual error less
    /// `REFERENCE_ACCURACY` (misses the reference can resolve).
    pub map_covers_resolved: f64,
    /// The a posteriori estimate's largest value, the share where the a
    /// priori bound is at least the actual error, and, over pixels whose
    /// actual error is at least 0.1 gray level, the median of estimate /
    /// actual and of bound / actual (how tight each map is).
    pub error_estimate_max: f64,
    pub bound_covers: f64,
    pub map_ratio_median: f64,
    pub bound_ratio_median: f64,
    pub error_bound_max: f64,
    /// The refined render (`refine` = `REFINED`): the share of pixels it rendered
    /// again, its largest estimate, share within E, samples per ray,
    /// ray-casting ms (both passes) and time ratio against the tuned
    /// R(SC).
    pub refined_share: f64,
    pub refined_estimate_max: f64,
    pub refined_within: f64,
    pub refined_samples_per_ray: f64,
    pub refined_ms: f64,
    pub refined_speedup: f64,
    /// R(SC) (with early termination) at the largest step meeting the
    /// criterion: the step, its share within E, frame ms, samples per ray.
    pub rsc_step: f64,
    pub rsc_within: f64,
    pub rsc_ms: f64,
    pub rsc_samples_per_ray: f64,
    pub sample_ratio: f64,
    pub speedup: f64,
    /// The per-pixel mode calibrated after the fact: the largest budget
    /// factor k meeting the criterion at E, and at k E its share within E,
    /// samples per ray, ray-casting ms and time ratio against the tuned
    /// R(SC).
    pub calibrated_factor: f64,
    pub calibrated_within: f64,
    pub calibrated_samples_per_ray: f64,
    pub calibrated_ms: f64,
    pub calibrated_speedup: f64,
}

impl PixelRow {
    /// The size column: the edge of a square image, else WxH.
    fn size_text(&self) -> String {
        match self.height {
            Some(h) => format!("{}x{h}", self.size),
            None => self.size.to_string(),
        }
    }
}

/// Largest `x` in [`lo`, `hi`] (bisected on log x) for which `pass(x)`
/// holds, taking `pass(lo)` as given.
fn largest_passing(
    lo: f64,
    hi: f64,
    bisections: usize,
    mut pass: impl FnMut(f64) -> Result<bool>,
) -> Result<f64> {
    if pass(hi)? {
        return Ok(hi);
    }
    let (mut good, mut bad) = (lo, hi);
    for _ in 0..bisections {
        let mid = (good.ln() * 0.5 + bad.ln() * 0.5).exp();
        if pass(mid)? {
            good = mid;
        } else {
            bad = mid;
        }
    }
    Ok(good)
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

/// Rows for `scene` at `size` (width, height) pixels and each budget.
pub fn rows(
    ctx: &std::sync::Arc<precast::gpu::Context>,
    name: &str,
    sc: &Scene,
    size: (u32, u32),
    budgets: &[f64],
    reps: usize,
    bisections: usize,
) -> Result<Vec<PixelRow>> {
    let (width, height) = size;
    let base = RenderOptions {
        width,
        height,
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
        let a = fresh.render(&sc.camera, &sc.transfer, &o)?;
        // The same render with its a posteriori estimate, for the maps
        // (timed without: the estimate is made only when asked for).
        let with_estimate = fresh.render(
            &sc.camera,
            &sc.transfer,
            &RenderOptions {
                estimate: true,
                ..o.clone()
            },
        )?;
        let actual: Vec<f64> = reference
            .data
            .iter()
            .zip(&a.image.data)
            .map(|(r, x)| (f64::from(*r) - f64::from(*x)).abs())
            .collect();
        // Share of pixels a map covers (at least the actual error, less
        // `slack`: 1e-4 for the f32 rounding of both images, or what the
        // reference resolves), and its median ratio to the
        // actual error where that is at least 0.1 gray level.
        let covers = |m: Option<&FloatImage>, slack: f64| {
            m.map_or(f64::NAN, |m| {
                let n = m.data.len().max(1) as f64;
                actual
                    .iter()
                    .zip(&m.data)
                    .filter(|(x, b)| **x <= f64::from(**b) + slack)
                    .count() as f64
                    / n
            })
        };
        let ratio = |m: Option<&FloatImage>| {
            m.and_then(|m| {
                precast::stats::median(
                    actual
                        .iter()
                        .zip(&m.data)
                        .filter(|(x, _)| **x >= 0.1)
                        .map(|(x, b)| f64::from(*b) / x)
                        .collect(),
                )
            })
            .unwrap_or(f64::NAN)
        };
        let refined_opts = RenderOptions {
            refine: REFINED,
            ..o.clone()
        };
        // Largest R(SC) step meeting the criterion: bracket, then bisect.
        let good = largest_passing(0.01, 1.0, bisections, |step| {
            let r = g.render(&sc.camera, &sc.transfer, &rsc(step))?;
            Ok(within(&reference, &r.image, e) >= WITHIN)
        })?;
        let r = g.render(&sc.camera, &sc.transfer, &rsc(good))?;
        let rsc_within = within(&reference, &r.image, e);
        let rsc_spr = r.stats.mean_samples_per_ray;
        // The same criterion for the per-pixel mode asked for k E, its
        // termination held within E as at E, so that k scales the
        // quadrature's bound alone (the attribute textures are reused: only
        // the budget changes).
        let at = |k: f64| RenderOptions {
            pixel_error: Some(k * e),
            pixel_ert_cap: Some(e),
            refine: 1.0,
            ..o.clone()
        };
        let k = largest_passing(1.0, 64.0, bisections, |k| {
            let r = fresh.render(&sc.camera, &sc.transfer, &at(k))?;
            Ok(within(&reference, &r.image, e) >= WITHIN)
        })?;
        // The four renders timed in turns: one of each per round, so that
        // a slow spell of the machine weighs on all of them alike.
        let jobs = [o.clone(), refined_opts, rsc(good), at(k)];
        let times = timed_in_turns::<4>(reps, |j| {
            let r = if j == 2 { &mut g } else { &mut fresh };
            Ok(r.render(&sc.camera, &sc.transfer, &jobs[j])?)
        })?;
        let [(_, frame_ms), (f, refined_ms), (_, rsc_ms), (c, calibrated_ms)] = times;
        out.push(PixelRow {
            scene: name.into(),
            size: width,
            height: (height != width).then_some(height),
            pixel_error: e,
            frame_ms,
            attribute_ms,
            samples_per_ray: a.stats.mean_samples_per_ray,
            within: within(&reference, &a.image, e),
            map_covers: covers(with_estimate.error_estimate.as_ref(), 1e-4),
            map_covers_resolved: covers(with_estimate.error_estimate.as_ref(), REFERENCE_ACCURACY),
            error_estimate_max: with_estimate.stats.error_estimate_max.unwrap_or(f64::NAN),
            bound_covers: covers(a.error_map.as_ref(), 1e-4),
            map_ratio_median: ratio(with_estimate.error_estimate.as_ref()),
            bound_ratio_median: ratio(a.error_map.as_ref()),
            error_bound_max: a.stats.error_bound_max.unwrap_or(f64::NAN),
            refined_share: f.stats.refined_share.unwrap_or(0.0),
            refined_estimate_max: f.stats.error_estimate_max.unwrap_or(f64::NAN),
            refined_within: within(&reference, &f.image, e),
            refined_samples_per_ray: f.stats.mean_samples_per_ray,
            refined_ms,
            refined_speedup: rsc_ms / refined_ms,
            rsc_step: good,
            rsc_within,
            rsc_ms,
            rsc_samples_per_ray: rsc_spr,
            sample_ratio: rsc_spr / a.stats.mean_samples_per_ray,
            speedup: rsc_ms / frame_ms,
            calibrated_factor: k,
            calibrated_within: within(&reference, &c.image, e),
            calibrated_samples_per_ray: c.stats.mean_samples_per_ray,
            calibrated_ms,
            calibrated_speedup: rsc_ms / calibrated_ms,
        });
    }
    Ok(out)
}

/// The per-pixel rows of the shipped scenes (`--quick`: the jaw at 64^2,
/// E = 1, fewer bisection steps), or of the scene files `own` (each row
/// named by its file's stem, or by the path as given where two files share
/// a stem), at the same budgets, at `size` (width, height; `None`: 256^2,
/// 64^2 with `--quick`). `bar` advances once per scene.
#[allow(clippy::too_many_arguments)]
pub fn shipped_or_own(
    ctx: &std::sync::Arc<Context>,
    root: &Path,
    own: &[PathBuf],
    quick: bool,
    size: Option<(u32, u32)>,
    reps: usize,
    json: bool,
    bar: &Bar,
) -> Result<Vec<PixelRow>> {
    if !json {
        bar.note("[pixel] the per-pixel mode against R(SC) ...");
    }
    let shipped: &[&str] = if quick {
        &["jaw"]
    } else {
        &["marschner", "jaw", "head_ct", "shepp_logan"]
    };
    let (budgets, bisections): (&[f64], usize) = if quick {
        (&[1.0], 4)
    } else {
        (&[2.0, 1.0, 0.5], 7)
    };
    let scenes = named_scenes(root, own, shipped);
    let edge = if quick { 64 } else { 256 };
    let size = size.unwrap_or((edge, edge));
    let mut out = Vec::new();
    for (name, path) in &scenes {
        bar.set_message(format!("[pixel] {name}"));
        let sc = Scene::load(path)?;
        out.extend(rows(ctx, name, &sc, size, budgets, reps, bisections)?);
        bar.inc();
    }
    Ok(out)
}

/// The scenes a row set runs: the shipped ones named (`root/NAME.toml`),
/// or the files `own`, each named by its stem, or by the path as given
/// where two files share a stem.
pub fn named_scenes(root: &Path, own: &[PathBuf], shipped: &[&str]) -> Vec<(String, PathBuf)> {
    if own.is_empty() {
        return shipped
            .iter()
            .map(|n| (n.to_string(), root.join(format!("{n}.toml"))))
            .collect();
    }
    let stem = |p: &PathBuf| p.file_stem().map(|s| s.to_string_lossy().into_owned());
    own.iter()
        .map(|p| {
            let shared = own.iter().filter(|q| stem(q) == stem(p)).count() > 1;
            let name = match stem(p) {
                Some(s) if !shared => s,
                _ => p.display().to_string(),
            };
            (name, p.clone())
        })
        .collect()
}

/// How many scenes [`shipped_or_own`] benchmarks.
pub fn scene_count(own: &[PathBuf], quick: bool) -> usize {
    match (own.len(), quick) {
        (0, true) => 1,
        (0, false) => 4,
        (n, _) => n,
    }
}

pub fn print(rows: &[PixelRow]) {
    use super::table::{f, label, num, pct, times, Col, Table, SEP};
    // The columns that name a row, first in every table, and their cells.
    const KEY: [Col; 3] = [label("scene", 10), num("size", 5), num("E", 5)];
    let key = |r: &PixelRow| [r.scene.clone(), r.size_text(), r.pixel_error.to_string()];
    println!(
        "\nPer-pixel mode against R(SC) (with early termination) at the largest step with {:.1} % of pixels within E of the step-0.01 reference:",
        100.0 * WITHIN
    );
    let t = Table::new(
        &[
            &KEY[..],
            &[
                num("frame ms", 9),
                num("attr ms", 9),
                num("smp/ray", 8),
                num("within", 8),
                num("map ok", 8),
                SEP,
                num("R(SC) st", 8),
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
        t.row(
            &[
                &key(r)[..],
                &[
                    f(r.frame_ms, 1),
                    f(r.attribute_ms, 1),
                    f(r.samples_per_ray, 1),
                    pct(r.within, 3),
                    pct(r.map_covers, 3),
                    f(r.rsc_step, 4),
                    pct(r.rsc_within, 3),
                    f(r.rsc_ms, 1),
                    f(r.rsc_samples_per_ray, 1),
                    times(r.sample_ratio),
                    times(r.speedup),
                ],
            ]
            .concat(),
        );
    }
    println!(
        "\nIts maps, the a posteriori estimate (the default --error-map) and the a priori bound: the share of pixels each covers (the estimate's also resolved: a miss counted only beyond {REFERENCE_ACCURACY} gray level, the accuracy of the reference), the median map / actual error where that is at least 0.1 gray level; and the refined render (--refine {REFINED}):"
    );
    let t = Table::new(
        &[
            &KEY[..],
            &[
                num("est ok", 8),
                num("resolved", 8),
                num("est/act", 9),
                num("bound ok", 8),
                num("bnd/act", 9),
                num("refined", 8),
                SEP,
                num("within", 8),
                num("smp/ray", 8),
                num("its ms", 8),
                num("smp ratio", 9),
                num("speedup", 8),
            ],
        ]
        .concat(),
    );
    for r in rows {
        t.row(
            &[
                &key(r)[..],
                &[
                    pct(r.map_covers, 3),
                    pct(r.map_covers_resolved, 3),
                    f(r.map_ratio_median, 2),
                    pct(r.bound_covers, 3),
                    f(r.bound_ratio_median, 2),
                    pct(r.refined_share, 3),
                    pct(r.refined_within, 3),
                    f(r.refined_samples_per_ray, 1),
                    f(r.refined_ms, 1),
                    times(r.rsc_samples_per_ray / r.refined_samples_per_ray),
                    times(r.refined_speedup),
                ],
            ]
            .concat(),
        );
    }
    println!(
        "\nThe per-pixel mode calibrated like R(SC): asked for k E (its termination held within E) at the largest k with {:.1} % of pixels within E (k: the quadrature bound's conservatism; not a mode, k is found against the reference):",
        100.0 * WITHIN
    );
    let t = Table::new(
        &[
            &KEY[..],
            &[
                num("k", 7),
                num("smp/ray", 8),
                num("frame ms", 9),
                num("smp ratio", 9),
                num("speedup", 8),
            ],
        ]
        .concat(),
    );
    for r in rows {
        t.row(
            &[
                &key(r)[..],
                &[
                    f(r.calibrated_factor, 2),
                    f(r.calibrated_samples_per_ray, 1),
                    f(r.calibrated_ms, 1),
                    times(r.rsc_samples_per_ray / r.calibrated_samples_per_ray),
                    times(r.calibrated_speedup),
                ],
            ]
            .concat(),
        );
    }
}
