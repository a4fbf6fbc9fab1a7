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
use crate::grid::RegionWalk;
use crate::layout::PROJECT_BLOCK;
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
/// none more than `m2 h^2 / 8` above its samples. A block of
/// `PROJECT_BLOCK`^3 regions (`block`, the largest `hi` and smallest `lo`
/// of its regions, by block index) that the value so far settles is left
/// whole: every region in it would have been passed over, so the samples
/// are the region walk's, in fewer steps. A MinIP mirrors this with
/// `lo`. The result's error bound is the largest of those amounts over
/// the regions (an average's: the segments' `m2 h^2 / 24` weighted by
/// their share of the chord), in gray levels.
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
    block: impl Fn([i32; 3]) -> [f32; 4],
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
        let mut w = RegionWalk::start(chord.o, d, dims, 0.0);
        let side = PROJECT_BLOCK as i32;
        // The block last checked and the value it was checked against: a
        // block is checked again only when the walk enters the next one
        // or a sample has moved the value.
        let mut checked: Option<([i32; 3], f64)> = None;
        while w.t < len {
            if extremum {
                let blk = w.cell.map(|c| c.div_euclid(side));
                if checked != Some((blk, acc.value)) {
                    checked = Some((blk, acc.value));
                    let [hi, lo, _, _] = block(blk).map(f64::from);
                    let over = beyond(&acc, hi, lo);
                    if over <= e_gray {
                        err = err.max(over);
                        if w.leave_block(side, len) {
                            break;
                        }
                        continue;
                    }
                }
            }
            let (c, ta, tb) = (w.cell, w.t, w.exit(len));
            let [hi, lo, m2, _] = region(c).map(f64::from);
            let over = if extremum {
                beyond(&acc, hi, lo)
            } else {
                f64::INFINITY
            };
            if tb > ta && over <= e_gray {
                err = err.max(over);
            } else if tb > ta {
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
            }
            if tb >= len || w.step(tb) {
                break;
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::extrema::region_bounds;

    /// Passing over the blocks the value so far settles takes the samples
    /// the region walk takes (the same image, bit for bit), and only
    /// widens the error bound within the budget (a block's bounds hold its
    /// regions'): on random rays through a volume of bright and dark blobs
    /// with a noisy floor, for a MIP and a MinIP.
    #[test]
    fn passing_over_blocks_keeps_the_samples() {
        let dims = [22u32, 19, 17];
        let mut rnd = crate::test_rng::unit(0x2545_f491_4f6c_dd1du64);
        let mut data = Vec::new();
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    let p = DVec3::new(x as f64, y as f64, z as f64);
                    let blob = |c: DVec3, r: f64| (-(p - c).length_squared() / (r * r)).exp();
                    let v = 20_000.0 + 30_000.0 * blob(DVec3::new(6.0, 9.0, 8.0), 3.0)
                        - 15_000.0 * blob(DVec3::new(15.0, 8.0, 9.0), 2.5)
                        + 300.0 * rnd();
                    data.push(v as u16);
                }
            }
        }
        let vol = Volume::new(dims, [1.0; 3], 16, data).unwrap();
        let b = region_bounds(&vol);
        let bounds = Bounds::volume(DVec3::new(22.0, 19.0, 17.0));
        let scale = crate::blend::gray_scale(16);
        let centre = DVec3::new(10.5, 9.0, 8.0);
        let mut widened = 0;
        for ray in 0..300 {
            let u = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
            let o = centre + u * 40.0;
            let target = centre + DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 14.0;
            let d = (target - o).normalize();
            let blend = if ray % 2 == 0 {
                Blend::Mip
            } else {
                Blend::Minip
            };
            let e = [0.5, 1.0, 2.0][ray % 3];
            let run = |block: &dyn Fn([i32; 3]) -> [f32; 4]| {
                let value = |p| value_rsc(&vol, p);
                march_pixel(
                    o,
                    d,
                    &bounds,
                    dims,
                    blend,
                    scale,
                    e,
                    |c| b.at(c),
                    block,
                    value,
                )
            };
            let with = run(&|c| b.block(c));
            let without = run(&|_| [f32::MAX, f32::MIN, 0.0, 0.0]);
            assert_eq!(with.intensity, without.intensity, "ray {ray}");
            assert_eq!(with.depth, without.depth, "ray {ray}");
            assert_eq!(with.stats.samples, without.stats.samples, "ray {ray}");
            assert!(
                with.error_bound >= without.error_bound && with.error_bound <= e,
                "ray {ray}: {} against {} (E {e})",
                with.error_bound,
                without.error_bound
            );
            if with.error_bound > without.error_bound {
                widened += 1;
            }
        }
        // Not vacuous: blocks were passed over (their bounds, wider than
        // their regions', showed in the error bound).
        assert!(widened > 30, "only {widened} rays passed over a block");
    }
}
