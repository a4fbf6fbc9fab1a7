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
    let mut w = RegionWalk::start(o, d, dims, t0);
    let mut visits = 0;
    while w.t < t1 {
        let tn = w.exit(t1);
        visit(w.cell, w.t, tn);
        visits += 1;
        if tn >= t1 || w.step(tn) {
            break;
        }
    }
    visits
}

/// [`walk`]'s state, one step at a time, for walks that also leave whole
/// blocks of regions at once ([`RegionWalk::leave_block`]).
#[derive(Clone, Debug)]
pub struct RegionWalk {
    o: DVec3,
    d: DVec3,
    dims: [u32; 3],
    /// The region the walk is in.
    pub cell: [i32; 3],
    /// Where the ray leaves it along each axis.
    next: [f64; 3],
    /// Where the walk entered it.
    pub t: f64,
}

impl RegionWalk {
    /// The walk from ray parameter `t0` (on the volume's box or inside).
    pub fn start(o: DVec3, d: DVec3, dims: [u32; 3], t0: f64) -> RegionWalk {
        let p = o + d * t0;
        let mut cell = [0i32; 3];
        let mut next = [f64::INFINITY; 3];
        for a in 0..3 {
            // Cell containing the entry point, clamped because the entry
            // lies on the box surface and rounding may put it just outside.
            let c = (p[a] + 0.5).floor() as i64;
            cell[a] = c.clamp(0, dims[a] as i64 - 1) as i32;
            next[a] = crossing(o[a], d[a], cell[a]);
        }
        RegionWalk {
            o,
            d,
            dims,
            cell,
            next,
            t: t0,
        }
    }

    /// Where the walk leaves its region, at most `t1`.
    pub fn exit(&self, t1: f64) -> f64 {
        self.next[0].min(self.next[1]).min(self.next[2]).min(t1)
    }

    /// Leaves the region at `tn` (its exit): every axis whose crossing is
    /// `tn` advances. True when the walk left the volume.
    pub fn step(&mut self, tn: f64) -> bool {
        let mut outside = false;
        for a in 0..3 {
            if self.next[a] == tn {
                outside |= self.advance(a);
            }
        }
        self.t = tn;
        outside
    }

    fn advance(&mut self, a: usize) -> bool {
        self.cell[a] += if self.d[a] > 0.0 { 1 } else { -1 };
        self.next[a] = crossing(self.o[a], self.d[a], self.cell[a]);
        self.cell[a] < 0 || self.cell[a] >= self.dims[a] as i32
    }

    /// Leaves the block of `side`^3 regions (aligned to multiples of
    /// `side`, clipped to the volume) holding the walk's region, or stops
    /// at `t1` if that comes first: the walk is then where stepping region
    /// by region would have left it, bit for bit (the block's exit is its
    /// last regions' crossing, and every axis takes the steps whose
    /// crossings lie at or before it). True when the walk is over (it
    /// reached `t1` or left the volume).
    pub fn leave_block(&mut self, side: i32, t1: f64) -> bool {
        let mut out = t1;
        for a in 0..3 {
            let base = self.cell[a].div_euclid(side) * side;
            let last = if self.d[a] > 0.0 {
                (base + side - 1).min(self.dims[a] as i32 - 1)
            } else {
                base
            };
            out = out.min(crossing(self.o[a], self.d[a], last));
        }
        if out >= t1 {
            self.t = t1;
            return true;
        }
        let mut outside = false;
        for a in 0..3 {
            while self.next[a] <= out {
                outside |= self.advance(a);
            }
        }
        self.t = out;
        outside
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Leaving a block lands the walk, bit for bit, where stepping region
    /// by region reaches the first region outside the block (or the end),
    /// on random rays from inside and from the faces of a volume whose
    /// sides are not multiples of the block.
    #[test]
    fn leaving_a_block_is_stepping_through_it() {
        let mut rnd = crate::test_rng::unit(0x853c_49e6_748f_ea9bu64);
        let dims = [13u32, 9, 11];
        let mut leaves = 0;
        for ray in 0..400 {
            let o = DVec3::new(rnd() * 12.0, rnd() * 8.0, rnd() * 10.0);
            let mut d = DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5);
            if ray % 5 == 0 {
                // An axis-aligned or planar ray: crossings tie or are infinite.
                d[ray % 3] = 0.0;
            }
            let d = d.normalize();
            let (t1, side) = (6.0 + rnd() * 20.0, 2 + (ray % 3) as i32);
            let mut fast = RegionWalk::start(o, d, dims, 0.0);
            let mut slow = fast.clone();
            while fast.t < t1 {
                let block = fast.cell.map(|c| c.div_euclid(side));
                let fast_done = fast.leave_block(side, t1);
                // Stepping: until the region is outside the block, or the
                // walk ends.
                let slow_done = loop {
                    let tn = slow.exit(t1);
                    if tn >= t1 {
                        slow.t = t1;
                        break true;
                    }
                    if slow.step(tn) {
                        break true;
                    }
                    if slow.cell.map(|c| c.div_euclid(side)) != block {
                        break false;
                    }
                };
                assert_eq!(fast_done, slow_done, "ray {ray}");
                if fast_done {
                    assert_eq!(fast.t, slow.t, "ray {ray}: the walk's end");
                    break;
                }
                assert_eq!(fast.cell, slow.cell, "ray {ray}");
                assert_eq!(fast.next, slow.next, "ray {ray}");
                assert_eq!(fast.t, slow.t, "ray {ray}");
                leaves += 1;
            }
        }
        assert!(leaves > 300, "only {leaves} blocks left mid-walk");
    }
}
