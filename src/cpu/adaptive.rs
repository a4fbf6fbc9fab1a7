//! CPU mirror of `shaders/adaptive.comp`: the proposed method's ray caster
//! (Sano et al. §4.2). The ray is walked voxel region by voxel region
//! (`grid::walk`); a segment of length t_s in a region with level RRL is cut
//! into `n_s = ceil(sqrt(t_s^3 2^RRL))` subintervals (Eq. 12), each sampled
//! at its midpoint by the reconstruction the region's RMF names.

use glam::DVec3;

use crate::attributes::{subintervals, unpack_attribute};
use crate::cpu::RayStats;
use crate::grid::{ray_box, walk};
use crate::integral::{composite_subinterval, Accum};

/// Integrates one index-space ray adaptively. `attr(voxel)` is the region's
/// attribute byte and `empty(voxel)` tells whether its stored voxel tau and
/// sigma are both 0; `rsc` and `scr` are the two per-sample reconstructions.
///
/// An (SC)R region that is empty is skipped: by the RMF support condition
/// (`cpu::attributes::rmf_support`) the voxels its interpolation reads are all
/// zero, so each of its samples would composite (0, 0), which changes
/// nothing. The skipped subintervals are not counted as samples.
pub fn march(
    o: DVec3,
    d: DVec3,
    dims: [u32; 3],
    attr: impl Fn([i32; 3]) -> u8,
    empty: impl Fn([i32; 3]) -> bool,
    rsc: impl Fn(DVec3) -> (f64, f64),
    scr: impl Fn(DVec3) -> (f64, f64),
) -> (f64, RayStats) {
    let mut acc = Accum::default();
    let mut st = RayStats::default();
    let dims_f = DVec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64);
    if let Some((t0, t1)) = ray_box(o, d, dims_f) {
        // Walk from the entry point: keeps the f32 mirror's segment lengths
        // (differences of ray parameters) accurate far from the eye.
        let o = o + d * t0;
        walk(o, d, dims, 0.0, t1 - t0, |voxel, ta, tb| {
            let (is_scr, rrl) = unpack_attribute(attr(voxel));
            let ts = tb - ta;
            let n = if is_scr && empty(voxel) {
                0
            } else {
                subintervals(ts, rrl)
            };
            let h = ts / n.max(1) as f64;
            for i in 0..n {
                let p = o + d * (ta + (i as f64 + 0.5) * h);
                let (tau, sigma) = if is_scr { scr(p) } else { rsc(p) };
                composite_subinterval(&mut acc, tau, sigma, h);
            }
            st.segments += 1;
            st.samples += n as u64;
            if is_scr {
                st.scr_samples += n as u64;
            }
        });
    }
    (acc.intensity, st)
}
