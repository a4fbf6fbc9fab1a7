//! CPU mirror of `shaders/raycast.comp`: constant-step R(SC) and (SC)R.
//!
//! A ray's chord `[t0, t1]` through the integration box (cut by the clip,
//! `clip::clip_chord`) is cut into
//! `n = ceil((t1 - t0) / step)` equal subintervals (so the actual step is at
//! most the requested one and the last subinterval is never partial), each
//! sampled at its midpoint and composited by `composite::composite_subinterval`,
//! until what could still reach the pixel is at most the termination
//! residual (`cpu::adaptive::Precision::terminates`).

use glam::DVec3;

use crate::clip::Bounds;
use crate::composite::{composite_subinterval, Accum};
use crate::cpu::adaptive::{Crossing, Precision, RayResult};
use crate::cpu::{no_entry, Chord, RayStats};
use crate::layout::MAX_RAY_SAMPLES;

/// Number of subintervals of a chord of length `len` at `step`.
/// Mirrors `chord_subintervals` in `clip.glsl`.
pub fn chord_subintervals(len: f64, step: f64) -> u32 {
    ((len / step).ceil()).clamp(1.0, MAX_RAY_SAMPLES as f64) as u32
}

/// Integrates one index-space ray over its chord in `bounds` at a
/// constant step with the per-sample function `sample(p) -> (tau, sigma)`;
/// `scr` tells the stats which reconstruction that is.
pub fn march(
    o: DVec3,
    d: DVec3,
    bounds: &Bounds,
    step: f64,
    scr: bool,
    precision: &Precision,
    sample: impl Fn(DVec3) -> (f64, f64),
) -> RayResult {
    let mut acc = Accum::default();
    let mut st = RayStats::default();
    let mut cross = Crossing::default();
    let mut first = no_entry(bounds);
    if let Some(Chord { t0, o, len }) = Chord::of(o, d, bounds) {
        let n = chord_subintervals(len, step);
        let h = len / n as f64;
        // A brick takes the whole chord's subintervals whose midpoints are
        // in its box.
        let (k0, k1) = match &bounds.brick {
            Some(b) => b.sample_range(o, d, h, n),
            None => (0, n),
        };
        if k1 > k0 && bounds.brick.is_some() {
            first = t0 + (k0 as f64 + 0.5) * h;
        }
        let mut taken = k0;
        while taken < k1 && !precision.terminates(acc.transmittance) {
            let m = (taken as f64 + 0.5) * h;
            let (tau, sigma) = sample(o + d * m);
            let before = acc.transmittance;
            composite_subinterval(&mut acc, tau, sigma, h);
            cross.note(t0 + taken as f64 * h, before, acc.transmittance, sigma);
            taken += 1;
        }
        st.samples = (taken - k0) as u64;
        if scr {
            st.scr_samples = st.samples;
        }
    }
    RayResult {
        intensity: acc.intensity,
        transmittance: acc.transmittance,
        depth: cross.depth(),
        entry: first,
        stats: st,
        ..RayResult::default()
    }
}
