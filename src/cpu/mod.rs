//! The f64 CPU reference renderer: one module per shader it mirrors, of
//! the same name (`raycast` <-> `shaders/raycast.comp`, `sample` <->
//! `shaders/include/sample.glsl`; the rule and its check are in
//! tests/mirrors.rs), the renderer that drives them (`renderer`), and here
//! what the casters share: a ray's chord, its counters and the parallel
//! loop over pixels. Rows are rendered in parallel with rayon; every pixel
//! is a pure function of its ray, so the result does not depend on the
//! thread count.

pub mod adaptive;
pub mod attributes;
pub mod project;
pub mod raycast;
pub mod renderer;
pub mod rmf_support;
pub mod sample;
pub mod sample_scr;
pub mod scr_cells;

use glam::DVec3;
use rayon::prelude::*;

use crate::clip::{clip_chord, Bounds};
use crate::picture::FloatImage;

/// Per-pixel counters, summed into `RenderStats`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayStats {
    /// Subintervals (midpoint samples) taken.
    pub samples: u64,
    /// Of which reconstructed by (SC)R.
    pub scr_samples: u64,
    /// Voxel segments visited (adaptive only).
    pub segments: u64,
}

impl std::ops::AddAssign for RayStats {
    fn add_assign(&mut self, o: RayStats) {
        self.samples += o.samples;
        self.scr_samples += o.scr_samples;
        self.segments += o.segments;
    }
}

/// A ray's chord through what the render integrates (`clip::clip_chord`),
/// measured from its entry point: both casters work from there, as their
/// shaders do, which keeps the f32 mirrors' ray parameters (differences of
/// parameters) small and accurate far from the eye.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chord {
    /// Ray parameter of the entry point, from the ray's origin.
    pub t0: f64,
    /// The entry point, `o + d t0`: the origin the caster measures from.
    pub o: DVec3,
    /// The chord's length in ray parameter, `t1 - t0`.
    pub len: f64,
}

impl Chord {
    /// The chord of index-space ray `o + t d` in `bounds`, if it has one.
    pub fn of(o: DVec3, d: DVec3, bounds: &Bounds) -> Option<Chord> {
        clip_chord(o, d, bounds).map(|(t0, t1)| Chord {
            t0,
            o: o + d * t0,
            len: t1 - t0,
        })
    }
}

/// A ray's `RayResult::entry` before any sample: 0 for a whole render,
/// infinite (none yet) in a brick part.
pub fn no_entry(bounds: &Bounds) -> f64 {
    if bounds.brick.is_some() {
        f64::INFINITY
    } else {
        0.0
    }
}

/// The per-pixel results of a CPU render.
pub struct Pixels {
    pub image: FloatImage,
    /// The a priori error bound of each pixel (per-pixel mode).
    pub errors: FloatImage,
    /// The a posteriori error estimate of each pixel (per-pixel mode).
    pub estimates: FloatImage,
    pub transmittance: FloatImage,
    /// Ray parameter of the half-opacity crossing (ray-length units from
    /// the ray's origin; infinite where there is none).
    pub depth: FloatImage,
    /// Where a brick part's samples begin (ray-length units; 0 for a whole
    /// render, infinite for none).
    pub entry: FloatImage,
    pub stats: RayStats,
}

/// Renders every pixel with `shade(px, py)` in parallel rows, reporting
/// each finished row to `progress`.
pub fn render_pixels(
    width: u32,
    height: u32,
    progress: Option<&indicatif::ProgressBar>,
    shade: impl Fn(u32, u32) -> adaptive::RayResult + Sync,
) -> Pixels {
    let rows: Vec<([Vec<f32>; 6], RayStats)> = (0..height)
        .into_par_iter()
        .map(|py| {
            let mut row: [Vec<f32>; 6] = Default::default();
            let mut st = RayStats::default();
            for px in 0..width {
                let r = shade(px, py);
                for (v, x) in row.iter_mut().zip([
                    r.intensity,
                    r.error_bound,
                    r.error_estimate,
                    r.transmittance,
                    r.depth,
                    r.entry,
                ]) {
                    v.push(x as f32);
                }
                st += r.stats;
            }
            if let Some(p) = progress {
                p.inc(1);
            }
            (row, st)
        })
        .collect();
    let mut planes: [Vec<f32>; 6] = Default::default();
    let mut total = RayStats::default();
    for (row, st) in rows {
        for (p, r) in planes.iter_mut().zip(row) {
            p.extend(r);
        }
        total += st;
    }
    let [image, errors, estimates, transmittance, depth, entry] = planes.map(|data| FloatImage {
        width,
        height,
        data,
    });
    Pixels {
        image,
        errors,
        estimates,
        transmittance,
        depth,
        entry,
        stats: total,
    }
}

/// Renders the pixels of `list` (row-major indices) again with `shade`,
/// in parallel, replacing what `px` holds there; their samples add to
/// `px.stats` (a refined render's second pass: `estimate::refine_list`).
pub fn rerender(
    px: &mut Pixels,
    list: &[u32],
    shade: impl Fn(u32, u32) -> adaptive::RayResult + Sync,
) {
    let w = px.image.width;
    let results: Vec<adaptive::RayResult> = list.par_iter().map(|&i| shade(i % w, i / w)).collect();
    for (&i, r) in list.iter().zip(&results) {
        let i = i as usize;
        px.image.data[i] = r.intensity as f32;
        px.errors.data[i] = r.error_bound as f32;
        px.estimates.data[i] = r.error_estimate as f32;
        px.transmittance.data[i] = r.transmittance as f32;
        px.depth.data[i] = r.depth as f32;
        px.entry.data[i] = r.entry as f32;
        px.stats += r.stats;
    }
}
