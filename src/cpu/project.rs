//! CPU mirror of `shaders/project.comp`: the value projections (MIP,
//! MinIP, average; `blend`) at a constant step.
//!
//! A ray's chord is cut as the compositing casters cut it
//! (`cpu::raycast::chord_subintervals`) and every subinterval's midpoint
//! is sampled: no early termination (a projection's later samples can
//! always change it) and, in a brick, the whole chord's samples whose
//! midpoints are in the brick's slab. The result's intensity is the
//! projected gray level, its transmittance 0 where the ray took a sample
//! and 1 where it took none (it missed the volume or its clip), and its
//! depth the ray parameter of a MIP's or MinIP's extreme sample.

use glam::DVec3;

use crate::blend::{error_constant, project_sample, projection_subintervals, Blend, Projection};
use crate::clip::Bounds;
use crate::cpu::adaptive::RayResult;
use crate::cpu::raycast::chord_subintervals;
use crate::cpu::{no_entry, Chord, RayStats};
use crate::filter;
use crate::grid::walk;
use crate::volume::Volume;

/// R(SC)'s value at index-space point `p`: Catmull-Rom
/// (`filter::reconstruct`'s value).
pub fn value_rsc(vol: &Volume, p: DVec3) -> f64 {
    filter::reconstruct(vol, p).0
}

/// (SC)R's value at index-space point `p`: the trilinear interpolation of
/// the voxel values (clamped to the edge).
pub fn value_scr(vol: &Volume, p: DVec3) -> f64 {
    filter::trilinear(|x, y, z| vol.get(x, y, z), p)
}

/// Projects one index-space ray over its chord in `bounds` at a constant
/// `step` with `value(p)`, a raw value, taken to gray levels by `scale`
/// (`blend::gray_scale`); `scr` tells the stats which reconstruction that
/// is.
#[allow(clippy::too_many_arguments)]
pub fn march(
    o: DVec3,
    d: DVec3,
    bounds: &Bounds,
    step: f64,
    blend: Blend,
    scale: f64,
    scr: bool,
    value: impl Fn(DVec3) -> f64,
) -> RayResult {
    let mut acc = Projection::default();
    let mut st = RayStats::default();
    let mut first = no_entry(bounds);
    if let Some(chord) = Chord::of(o, d, bounds) {
        let n = chord_subintervals(chord.len, step);
        let h = chord.len / n as f64;
        let (k0, k1) = match &bounds.brick {
            Some(b) => b.sample_range(chord.o, d, h, n),
            None => (0, n),
        };
        if k1 > k0 && bounds.brick.is_some() {
            first = chord.t0 + (k0 as f64 + 0.5) * h;
        }
        let inv_n = 1.0 / n as f64;
        for i in k0..k1 {
            let m = (i as f64 + 0.5) * h;
            let v = value(chord.o + d * m) * scale;
            project_sample(&mut acc, blend, v, inv_n, chord.t0 + m);
        }
        st.samples = u64::from(k1.saturating_sub(k0));
        if scr {
            st.scr_samples = st.samples;
        }
    }
    finish(acc, blend, first, st)
}

/// Projects one ray under a pixel budget of `e_gray` gray levels (the
/// adaptive method's projection, docs/design.md "Projections"), walking
/// the chord region by region (`grid::walk`) with each region's bounds
/// `[hi, lo, m2, _]` (`extrema::RegionBounds`, from `region`).
///
/// An average samples every region's segment at the subintervals that
/// keep its midpoint rule within the budget
/// (`blend::projection_subintervals`). A MIP first samples the chord's two
/// ends (where an extremum need not have a zero derivative), then samples,
/// at the budget's subintervals, only the regions whose `hi` exceeds the
/// value so far by more than the budget. A region passed over cannot hold
/// a maximum more than the budget above the result; a sampled one holds
/// none more than `m2 h^2 / 8` above its samples. A MinIP mirrors
/// this with `lo`. The result's error bound is the largest of those
/// amounts over the regions (an average's: the segments' `m2 h^2 / 24`
/// weighted by their share of the chord), in gray levels.
#[allow(clippy::too_many_arguments)]
pub fn march_pixel(
    o: DVec3,
    d: DVec3,
    bounds: &Bounds,
    dims: [u32; 3],
    blend: Blend,
    scale: f64,
    e_gray: f64,
    region: impl Fn([i32; 3]) -> [f32; 4],
    value: impl Fn(DVec3) -> f64,
) -> RayResult {
    let mut acc = Projection::default();
    let mut st = RayStats::default();
    let mut err: f64 = 0.0;
    if let Some(chord) = Chord::of(o, d, bounds) {
        let (len, k) = (chord.len, error_constant(blend));
        let e_raw = e_gray / scale;
        let extremum = blend != Blend::Average;
        // How far region bounds (hi, lo) could lie beyond the value so far
        // (gray levels; <= 0: nowhere).
        let beyond = |acc: &Projection, hi: f64, lo: f64| match blend {
            Blend::Minip => acc.value - lo * scale,
            _ => hi * scale - acc.value,
        };
        if extremum {
            for m in [0.0, len] {
                project_sample(
                    &mut acc,
                    blend,
                    value(chord.o + d * m) * scale,
                    0.0,
                    chord.t0 + m,
                );
            }
            st.samples += 2;
        }
        walk(chord.o, d, dims, 0.0, len, |c, ta, tb| {
            let [hi, lo, m2, _] = region(c).map(f64::from);
            if tb <= ta {
                return;
            }
            if extremum {
                let over = beyond(&acc, hi, lo);
                if over <= e_gray {
                    err = err.max(over);
                    return;
                }
            }
            st.segments += 1;
            let n = projection_subintervals(tb - ta, m2, e_raw, k);
            let h = (tb - ta) / f64::from(n);
            for i in 0..n {
                let m = ta + (f64::from(i) + 0.5) * h;
                project_sample(
                    &mut acc,
                    blend,
                    value(chord.o + d * m) * scale,
                    h / len,
                    chord.t0 + m,
                );
            }
            st.samples += u64::from(n);
            let e = scale * m2 * h * h / k;
            err = if extremum {
                err.max(e)
            } else {
                err + e * (tb - ta) / len
            };
        });
    }
    RayResult {
        error_bound: err,
        ..finish(acc, blend, 0.0, st)
    }
}

/// The ray's result from its projection: a ray with no sample is empty
/// (intensity 0, transmittance 1, no depth).
pub fn finish(acc: Projection, blend: Blend, entry: f64, stats: RayStats) -> RayResult {
    let depth = if acc.hit && blend != Blend::Average {
        acc.at
    } else {
        f64::INFINITY
    };
    RayResult {
        intensity: if acc.hit { acc.value } else { 0.0 },
        transmittance: if acc.hit { 0.0 } else { 1.0 },
        depth,
        entry,
        stats,
        ..RayResult::default()
    }
}
