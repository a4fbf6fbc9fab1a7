//! CPU mirror of `shaders/adaptive.comp`: the proposed method's ray caster
//! (Sano et al. §4.2). The ray is walked voxel region by voxel region
//! (`grid::walk`); a segment of length t_s is cut into subintervals, each
//! sampled at its midpoint by the reconstruction the region's RMF names:
//! in the paper's mode `n_s = ceil(sqrt(t_s^3 2^RRL))` (Eq. 12) at the RRL
//! of the render's E_b and bits; in the per-pixel mode as many as the
//! per-pixel error model needs for the budget left
//! (`subdivision::pixel_subintervals`), which also accumulates the pixel's
//! estimated error bound. Both stop early once what could still reach the
//! pixel is at most the termination residual: a fixed one in the paper's
//! mode, the budget the ray has left in the per-pixel mode.

use glam::DVec3;

use crate::attributes::unpack_attribute;
use crate::clip::Bounds;
use crate::composite::{composite_subinterval, crosses_half, half_opacity_depth, Accum};
// Public here too: the host's parameter block forms its threshold through
// this path.
use crate::composite::ert_transmittance;
use crate::cpu::{no_entry, Chord, RayStats};
use crate::estimate::{Estimate, Taken};
use crate::grid::walk;
use crate::params::RenderOptions;
use crate::subdivision::{
    allocation_scale, allocation_weight, pixel_subintervals, rrl_table, segment_error, subintervals,
};
use crate::transfer::Transfer;

/// The precision and termination of a render, as the caster applies them
/// (the CPU side of the GPU block's `options.pixel_error` and
/// `render.{rrl_table, pixel_ert_cap, ert_transmittance, scr_quantum}`,
/// with the same names where they hold the same thing).
#[derive(Clone, Debug)]
pub struct Precision {
    /// Per-pixel mode: the pixel budget (gray levels); `None`: the paper's.
    pub pixel_error: Option<f64>,
    /// The paper's mode: the RRL of every attribute byte
    /// (`subdivision::rrl_table`).
    pub rrl_table: [u8; 256],
    /// Early-termination residual (gray levels; 0: never).
    pub ert_residual: f64,
    /// Per-pixel mode: a ray stops once what could still reach its pixel
    /// is at most the budget it has left, and at most this (gray levels;
    /// 0: never; `ert_residual` is then 0).
    pub pixel_ert_cap: f64,
    /// Largest emission tau / sigma.
    pub shade_max: f64,
    /// Error bound per unit length of an (SC)R sample from the texture
    /// quantisation (`options::Derived::scr_quantum`).
    pub scr_quantum: f64,
}

impl Precision {
    /// The caster's view of `opts` and `tf`: the values derived from them
    /// are `RenderOptions::derived`'s, the ones the GPU block carries.
    pub fn new(opts: &RenderOptions, tf: &Transfer) -> Precision {
        let d = opts.derived(tf);
        Precision {
            pixel_error: opts.pixel_error,
            rrl_table: rrl_table(opts.eb, opts.bits),
            ert_residual: d.ert_residual,
            pixel_ert_cap: d.pixel_ert_cap,
            shade_max: tf.shade_max(),
            scr_quantum: d.scr_quantum,
        }
    }

    /// Whether a ray with transmittance `t` stops here: once what could
    /// still reach its pixel, `t` times the largest emission, is at most
    /// the residual, i.e. `t` is at most [`ert_transmittance`].
    pub fn terminates(&self, t: f64) -> bool {
        t <= ert_transmittance(self.ert_residual, self.shade_max)
    }

    /// The paper's mode: the RRL of attribute byte `code`, looked up in
    /// the table made for the render's E_b and bits.
    pub fn rrl_of(&self, code: u8) -> u32 {
        u32::from(self.rrl_table[code as usize])
    }

    /// The transmittance at or below which a ray with `budget` gray levels
    /// left stops: the budget (at most the cap) is the residual in the
    /// per-pixel mode, the fixed residual otherwise.
    pub fn stop_transmittance(&self, budget: f64) -> f64 {
        if self.pixel_ert_cap > 0.0 {
            ert_transmittance(budget.min(self.pixel_ert_cap), self.shade_max)
        } else {
            ert_transmittance(self.ert_residual, self.shade_max)
        }
    }
}

/// The per-pixel mode's allocation weight of the whole ray: the
/// weights (`subdivision::allocation_weight`) of its segments at full
/// transmittance, an upper bound on the weight any of its segments can
/// have, from a walk ahead of the ray caster's.
pub fn weight_ahead(
    o: DVec3,
    d: DVec3,
    dims: [u32; 3],
    len: f64,
    attr: impl Fn([i32; 3]) -> u8,
) -> f64 {
    let mut sum = 0.0;
    walk(o, d, dims, 0.0, len, |c, ta, tb| {
        sum += allocation_weight(tb - ta, 1.0, attr(c));
    });
    sum
}

/// One ray's result: its intensity, the error bound and estimate
/// (per-pixel mode; 0 otherwise) and its counters.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayResult {
    pub intensity: f64,
    /// The a priori bound: the segments' estimates from their attribute
    /// bytes, plus what no sample sees (the termination's residual and
    /// the (SC)R quantisation).
    pub error_bound: f64,
    /// The a posteriori estimate (`estimate::Estimate`): the magnitude of
    /// the signed estimate, plus its doubt, plus the a priori bounds of
    /// subintervals it could not judge, plus what no sample sees, as the
    /// bound counts it; the bound where that is lower.
    pub error_estimate: f64,
    /// Transmittance left at the end of the ray (alpha = 1 - T).
    pub transmittance: f64,
    /// Ray parameter (from the ray's origin) where the accumulated opacity
    /// first passes 1/2, infinite where it never does.
    pub depth: f64,
    /// Ray parameter where a brick part's samples begin (its place in the
    /// ray's front-to-back order); infinite if it has none, 0 for a whole
    /// render.
    pub entry: f64,
    pub stats: RayStats,
}

/// The subinterval where a ray's transmittance crossed 1/2: its start,
/// the transmittance before it and its extinction.
#[derive(Clone, Copy, Debug, Default)]
pub struct Crossing(pub Option<(f64, f64, f64)>);

impl Crossing {
    /// Notes a subinterval starting at `t_a` (absolute ray parameter) that
    /// took the transmittance from `before` to `after` at extinction
    /// `sigma`.
    pub fn note(&mut self, t_a: f64, before: f64, after: f64, sigma: f64) {
        if crosses_half(before, after) {
            self.0 = Some((t_a, before, sigma));
        }
    }
    pub fn depth(&self) -> f64 {
        self.0
            .map_or(f64::INFINITY, |(t, b, s)| half_opacity_depth(t, b, s))
    }
}

/// Integrates one index-space ray adaptively over its chord in `bounds`
/// (`clip::clip_chord`). `attr(c)` is region c's
/// attribute byte and `empty(c)` tells whether its stored voxel tau and
/// sigma are both 0; `rsc` and `scr` are the two per-sample
/// reconstructions.
///
/// An (SC)R region that is empty is skipped: by the RMF support condition
/// (`cpu::rmf_support::rmf_support`) the voxels its interpolation reads are all
/// zero, so each of its samples would composite (0, 0), which changes
/// nothing. The skipped subintervals are not counted as samples.
#[allow(clippy::too_many_arguments)]
pub fn march(
    o: DVec3,
    d: DVec3,
    dims: [u32; 3],
    bounds: &Bounds,
    precision: &Precision,
    attr: impl Fn([i32; 3]) -> u8,
    empty: impl Fn([i32; 3]) -> bool,
    rsc: impl Fn(DVec3) -> (f64, f64),
    scr: impl Fn(DVec3) -> (f64, f64),
) -> RayResult {
    let mut acc = Accum::default();
    let mut st = RayStats::default();
    // The a priori bound of the quadrature (the segments' estimates), and
    // what both the bound and the estimate count as they are.
    let mut err = 0.0;
    let mut fixed = 0.0;
    let mut post = Estimate::default();
    let mut cross = Crossing::default();
    let mut first = no_entry(bounds);
    if let Some(Chord { t0: entry, o, len }) = Chord::of(o, d, bounds) {
        // The per-pixel mode's budget left: the quadrature takes from it,
        // and the termination's residual is whatever is left when the ray
        // stops.
        let mut budget = precision.pixel_error.unwrap_or(0.0);
        let mut stop_t = precision.stop_transmittance(budget);
        let pixel_mode = precision.pixel_error.is_some();
        let mut weight = if pixel_mode {
            weight_ahead(o, d, dims, len, &attr)
        } else {
            0.0
        };
        let mut done = false;
        walk(o, d, dims, 0.0, len, |c, ta, tb| {
            if done {
                return;
            }
            if acc.transmittance <= stop_t {
                fixed += acc.transmittance * precision.shade_max;
                done = true;
                return;
            }
            if let Some(b) = &bounds.brick {
                // Another part's region (brick::Brick).
                if !b.contains_cell(c) {
                    post.end_run();
                    return;
                }
                first = first.min(entry + ta);
            }
            let code = attr(c);
            let (is_scr, dv) = unpack_attribute(code);
            let ts = tb - ta;
            let skip = is_scr && empty(c);
            let n = match precision.pixel_error {
                _ if skip => 0,
                None => subintervals(ts, precision.rrl_of(code)),
                Some(_) if is_scr => {
                    fixed += acc.transmittance * ts * precision.scr_quantum;
                    u32::from(ts > 0.0)
                }
                Some(_) => {
                    // This segment's share of the budget left: its weight at
                    // the actual transmittance over the weight left (at full
                    // transmittance), at most all of it.
                    let w = allocation_weight(ts, acc.transmittance, code);
                    let scale = allocation_scale(budget, weight, w);
                    let n = pixel_subintervals(ts, acc.transmittance, code, scale);
                    let est = segment_error(ts, n, acc.transmittance, dv);
                    budget -= est;
                    stop_t = precision.stop_transmittance(budget);
                    err += est;
                    n
                }
            };
            if pixel_mode {
                // The walk ahead's weight of this segment leaves the
                // weight left.
                weight -= allocation_weight(ts, 1.0, code);
            }
            let h = ts / n.max(1) as f64;
            // Segments sampled (an empty (SC)R region's is skipped).
            st.segments += u64::from(!skip);
            if skip {
                // The estimate's quadratics do not reach across a gap.
                post.end_run();
            }
            // A subinterval's own a priori bound, T h^3 D / 24, kept in
            // case its run is too short for the estimate.
            let prior_h3 = if is_scr { 0.0 } else { h * h * h * dv / 24.0 };
            for i in 0..n {
                let m = ta + (i as f64 + 0.5) * h;
                let p = o + d * m;
                let (tau, sigma) = if is_scr { scr(p) } else { rsc(p) };
                let before = acc.transmittance;
                let w = composite_subinterval(&mut acc, tau, sigma, h);
                post.push(Taken {
                    m,
                    h,
                    tau,
                    sigma,
                    w,
                    t_in: before,
                    i_out: acc.intensity,
                    prior: before * prior_h3,
                });
                cross.note(entry + ta + i as f64 * h, before, acc.transmittance, sigma);
                st.samples += 1;
                st.scr_samples += u64::from(is_scr);
                if acc.transmittance <= stop_t {
                    break;
                }
            }
        });
        // The shader checks for termination before it looks for the next
        // region, so a ray whose last segment took it below the residual
        // counts the residual too.
        if !done && acc.transmittance <= stop_t {
            fixed += acc.transmittance * precision.shade_max;
        }
    }
    post.end_run();
    RayResult {
        intensity: acc.intensity,
        error_bound: err + fixed,
        // The bound, where it is lower, is the better statement.
        error_estimate: (post.signed(acc.intensity).abs()
            + post.doubt(acc.intensity)
            + post.unseen
            + fixed)
            .min(err + fixed),
        transmittance: acc.transmittance,
        depth: cross.depth(),
        entry: first,
        stats: st,
    }
}
