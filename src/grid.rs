//! The three coordinate systems of a render and the exact voxel-region walk.
//!
//! - world: physical units, volume centred at the origin (see `camera`);
//! - index: voxel `(i, j, k)` sits at `(i, j, k)`; voxel regions (Fig. 1 of
//!   the paper) are the boxes `[i - 1/2, i + 1/2]` and their union, the box
//!   `[-1/2, n - 1/2]` per axis, is the integration domain of every method;
//! - ray length: the ray parameter `t` is measured in units of the smallest
//!   voxel spacing (`Grid::unit`), so for isotropic data "one voxel" is one
//!   unit as in the paper, and for anisotropic data a voxel segment's `t_s`
//!   is its physical length over the smallest spacing.
//!
//! `walk` is an exact 3D DDA (Amanatides & Woo 1987) on the voxel-centred
//! cells: every boundary crossing is computed from the ray origin (not
//! accumulated), all axes whose crossing ties advance together, and each
//! segment starts where the previous one ended, so the segment lengths
//! telescope to the chord. `shaders/include/grid.glsl` mirrors its
//! crossings and its step (`crossing`, `step_region`); adaptive.comp runs
//! the loop itself (GLSL has no closures).

use glam::DVec3;

/// Geometry of a volume as the renderer sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    pub dims: [u32; 3],
    /// World spacing per axis.
    pub spacing: DVec3,
}

impl Grid {
    pub fn new(dims: [u32; 3], spacing: [f64; 3]) -> Grid {
        Grid {
            dims,
            spacing: DVec3::from_array(spacing),
        }
    }
    /// The unit of ray length: the smallest spacing.
    pub fn unit(&self) -> f64 {
        self.spacing.min_element()
    }
    /// Length of one index step per axis, in ray-length units (>= 1).
    pub fn ratio(&self) -> DVec3 {
        self.spacing / self.unit()
    }
    /// Index coordinates of the volume centre.
    pub fn centre(&self) -> DVec3 {
        (DVec3::new(
            self.dims[0] as f64,
            self.dims[1] as f64,
            self.dims[2] as f64,
        ) - 1.0)
            * 0.5
    }
    pub fn dims_f(&self) -> DVec3 {
        DVec3::new(
            self.dims[0] as f64,
            self.dims[1] as f64,
            self.dims[2] as f64,
        )
    }
    /// World ray (origin, unit direction) to an index-space ray whose
    /// parameter is ray length: `p(t) = o + d t`.
    pub fn index_ray(&self, origin: DVec3, dir: DVec3) -> (DVec3, DVec3) {
        (
            origin / self.spacing + self.centre(),
            dir * self.unit() / self.spacing,
        )
    }
}

/// Parameter interval `[t0, t1]` (t0 >= 0) where the index-space ray lies in
/// the box `[-1/2, n - 1/2]^3`, or `None` if it misses (or only touches).
/// CPU only: the shaders cut every chord with `clip_chord`, which without a
/// clip is this.
pub fn ray_box(o: DVec3, d: DVec3, dims: DVec3) -> Option<(f64, f64)> {
    ray_slab(o, d, DVec3::splat(-0.5), dims - 0.5)
}

/// Parameter interval `[t0, t1]` (t0 >= 0) where the ray lies in the box
/// `[lo, hi]`, or `None` if it misses (or only touches); the slab method.
pub fn ray_slab(o: DVec3, d: DVec3, lo: DVec3, hi: DVec3) -> Option<(f64, f64)> {
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    for a in 0..3 {
        if d[a] == 0.0 {
            if o[a] < lo[a] || o[a] > hi[a] {
                return None;
            }
        } else {
            let ta = (lo[a] - o[a]) / d[a];
            let tb = (hi[a] - o[a]) / d[a];
            t0 = t0.max(ta.min(tb));
            t1 = t1.min(ta.max(tb));
        }
    }
    if t1 > t0 {
        Some((t0, t1))
    } else {
        None
    }
}

/// Walks the voxel regions crossed by the ray on `[t0, t1]` front to back,
/// calling `visit(voxel, t_enter, t_exit)` for each (zero-length visits may
/// occur where the ray passes exactly through an edge or corner; they carry
/// no length). Returns the number of visits.
pub fn walk(
    o: DVec3,
    d: DVec3,
    dims: [u32; 3],
    t0: f64,
    t1: f64,
    mut visit: impl FnMut([i32; 3], f64, f64),
) -> u32 {
    let p = o + d * t0;
    let mut cell = [0i32; 3];
    let mut next = [f64::INFINITY; 3];
    for a in 0..3 {
        // Cell containing the entry point, clamped because the entry lies on
        // the box surface and rounding may put it just outside.
        let c = (p[a] + 0.5).floor() as i64;
        cell[a] = c.clamp(0, dims[a] as i64 - 1) as i32;
        next[a] = crossing(o[a], d[a], cell[a]);
    }
    let mut t = t0;
    let mut visits = 0;
    while t < t1 {
        let tn = next[0].min(next[1]).min(next[2]).min(t1);
        visit(cell, t, tn);
        visits += 1;
        if tn >= t1 {
            break;
        }
        let mut outside = false;
        for a in 0..3 {
            if next[a] == tn {
                cell[a] += if d[a] > 0.0 { 1 } else { -1 };
                outside |= cell[a] < 0 || cell[a] >= dims[a] as i32;
                next[a] = crossing(o[a], d[a], cell[a]);
            }
        }
        t = tn;
        if outside {
            break;
        }
    }
    visits
}

/// Ray parameter where the ray leaves cell `c` along one axis.
fn crossing(o: f64, d: f64, c: i32) -> f64 {
    if d > 0.0 {
        (c as f64 + 0.5 - o) / d
    } else if d < 0.0 {
        (c as f64 - 0.5 - o) / d
    } else {
        f64::INFINITY
    }
}
