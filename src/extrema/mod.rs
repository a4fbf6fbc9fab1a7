//! Per-region bounds of the reconstructed value field, for the value
//! projections' pixel budget (`blend`, docs/design.md "Projections"):
//! over each voxel region (the cube of side 1 around a voxel, the
//! adaptive walk's regions), an upper and a lower bound of the
//! Catmull-Rom reconstruction and a bound `m2` of its second derivative
//! along any direction of unit index-space length.
//!
//! Derivation (every constant is checked in the tests below): a point of
//! region c reads the taps `floor(p) - 1 ..= floor(p) + 2` per axis, all
//! inside the 5^3 voxels `c - 2 ..= c + 2`.
//! - Value: the largest and smallest of the reconstruction's Bezier
//!   control points over the region (`hull`, exact).
//! - Second derivative along an axis: `sum_i w_i''(t) v_i = (2 - 3t) D_0 +
//!   (3t - 1) D_1` with `D_0`, `D_1` the row's two second differences, and
//!   `|2 - 3t| + |3t - 1| <= 3`, so `|f_xx| <= 3 * 1.25^2 * max |D_xx|`
//!   (the other two axes' value weights).
//! - Mixed: `sum_i w_i'(t) v_i = sum_i c_i(t) (v_(i+1) - v_i)` with
//!   `sum |c_i| <= 1.5` (at t = 1/2), so `|f_xy| <= 1.5^2 * 1.25 * max
//!   |mixed difference|`.
//! - Along a unit direction u, `|u^T H u| <= sum_ab |u_a| |u_b| B_ab`, at
//!   most the largest eigenvalue of the nonnegative bound matrix B, at
//!   most its largest row sum (Gershgorin).
//!
//! A ray's direction has at most unit index-space length per unit of ray
//! parameter (`grid::Grid::index_ray`), so `m2` bounds the second
//! derivative along the ray as well. Catmull-Rom is C1 with a piecewise
//! polynomial second derivative, which is all Taylor's theorem with the
//! integral remainder needs. The bounds are computed on the host, in f64,
//! and stored in f32 rounded outwards; both backends read the same
//! texels (one `[hi, lo, m2, 0]` per region: 16 bytes per voxel), and
//! the same per block of `PROJECT_BLOCK`^3 regions (their largest `hi`,
//! smallest `lo` and largest `m2`), which let the walk pass over a block
//! the value so far settles in one step.

use rayon::prelude::*;

use crate::layout::PROJECT_BLOCK;
use crate::volume::Volume;

mod hull;
pub use hull::{region_net, NET_SCALE};

/// Sum of the Catmull-Rom weights' absolute values per axis, at most.
pub const VALUE_WEIGHTS: f64 = 1.25;
/// `sup |2 - 3t| + |3t - 1|` on [0, 1]: the second-difference form of the
/// Catmull-Rom second derivative.
pub const SECOND_DIFFERENCE_WEIGHTS: f64 = 3.0;
/// `sup sum |c_i(t)|` on [0, 1]: the first-difference form of the
/// Catmull-Rom first derivative.
pub const FIRST_DIFFERENCE_WEIGHTS: f64 = 1.5;
/// The bounds of every region of a volume, x fastest, and of every block
/// of `PROJECT_BLOCK`^3 regions.
#[derive(Clone, Debug, PartialEq)]
pub struct RegionBounds {
    pub dims: [u32; 3],
    /// `[hi, lo, m2, 0]` per region, raw units (`m2` per unit index
    /// length squared).
    pub texels: Vec<[f32; 4]>,
    /// The blocks per axis: `ceil(dims / PROJECT_BLOCK)`.
    pub block_dims: [u32; 3],
    /// Per block (x fastest), the largest `hi`, smallest `lo` and largest
    /// `m2` of its regions (those inside the volume).
    pub blocks: Vec<[f32; 4]>,
}

impl RegionBounds {
    /// The bounds of region `c` (inside the volume).
    pub fn at(&self, c: [i32; 3]) -> [f32; 4] {
        self.texels[index(self.dims, c)]
    }

    /// The bounds of block `b` (inside the volume's blocks).
    pub fn block(&self, b: [i32; 3]) -> [f32; 4] {
        self.blocks[index(self.block_dims, b)]
    }

    /// The regions' texels as bytes (an RGBA32F texture's upload).
    pub fn bytes(&self) -> Vec<u8> {
        texel_bytes(&self.texels)
    }

    /// The blocks' texels as bytes.
    pub fn block_bytes(&self) -> Vec<u8> {
        texel_bytes(&self.blocks)
    }
}

/// Where cell `c` of a `dims` grid (x fastest) lies.
fn index(dims: [u32; 3], c: [i32; 3]) -> usize {
    let [nx, ny, _] = dims.map(|n| n as usize);
    c[0] as usize + nx * (c[1] as usize + ny * c[2] as usize)
}

fn texel_bytes(t: &[[f32; 4]]) -> Vec<u8> {
    t.iter()
        .flat_map(|t| t.iter().flat_map(|v| v.to_le_bytes()))
        .collect()
}

/// The blocks of `texels` (regions of a `dims` volume): per block of
/// `PROJECT_BLOCK`^3 regions, the largest `hi`, smallest `lo`, largest
/// `m2`.
fn blocks_of(texels: &[[f32; 4]], dims: [u32; 3]) -> ([u32; 3], Vec<[f32; 4]>) {
    let side = PROJECT_BLOCK;
    let bd = dims.map(|n| n.div_ceil(side));
    let [nx, ny, _] = dims.map(|n| n as usize);
    let blocks = (0..bd[0] * bd[1] * bd[2])
        .into_par_iter()
        .map(|i| {
            let b = [i % bd[0], (i / bd[0]) % bd[1], i / (bd[0] * bd[1])];
            let range = |a: usize| b[a] * side..((b[a] + 1) * side).min(dims[a]);
            let mut t = [f32::MIN, f32::MAX, 0.0, 0.0];
            for z in range(2) {
                for y in range(1) {
                    for x in range(0) {
                        let r = texels[x as usize + nx * (y as usize + ny * z as usize)];
                        t = [t[0].max(r[0]), t[1].min(r[1]), t[2].max(r[2]), 0.0];
                    }
                }
            }
            t
        })
        .collect();
    (bd, blocks)
}

/// The next f32 above (`up`) or below `x` unless `x as f32` is already on
/// that side of it: an f64 bound stored in f32 without losing its side.
fn outward(x: f64, up: bool) -> f32 {
    let f = x as f32;
    let beyond = if up {
        f64::from(f) >= x
    } else {
        f64::from(f) <= x
    };
    if beyond || !f.is_finite() {
        return f;
    }
    let bits = f.to_bits();
    // Positive floats grow with their bits, negative ones shrink.
    let step_up = (f > 0.0) == up;
    if f == 0.0 {
        let tiny = f32::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    f32::from_bits(if step_up { bits + 1 } else { bits - 1 })
}

/// The largest (`max`) or smallest value of `src` (x fastest, `dims`)
/// over the window `[q + a, q + b]` along `axis` (clamped to the volume),
/// at every voxel q. Every value the bounds take through it is an integer
/// below 2^24 (voxel values and their differences), so f32 holds it
/// exactly.
fn window(src: &[f32], dims: [usize; 3], axis: usize, a: i64, b: i64, max: bool) -> Vec<f32> {
    let [nx, ny, _] = dims;
    let pick = move |x: f32, y: f32| if max { x.max(y) } else { x.min(y) };
    let range = |q: usize, n: usize| {
        let q = q as i64;
        ((q + a).max(0) as usize, (q + b).min(n as i64 - 1) as usize)
    };
    // The window's lines, combined element by element: whole slices (z),
    // whole rows within a slice (y), single values within a row (x).
    let combine = |out: &mut [f32], lines: &mut dyn Iterator<Item = &[f32]>| {
        if let Some(first) = lines.next() {
            out.copy_from_slice(first);
        }
        for line in lines {
            for (o, v) in out.iter_mut().zip(line) {
                *o = pick(*o, *v);
            }
        }
    };
    let mut out = vec![0.0f32; src.len()];
    let slice = nx * ny;
    match axis {
        2 => {
            let nz = src.len() / slice.max(1);
            out.par_chunks_mut(slice).enumerate().for_each(|(z, o)| {
                let (lo, hi) = range(z, nz);
                combine(o, &mut (lo..=hi).map(|k| &src[k * slice..(k + 1) * slice]));
            });
        }
        1 => out.par_chunks_mut(slice).enumerate().for_each(|(z, o)| {
            let s = &src[z * slice..(z + 1) * slice];
            for (y, row) in o.chunks_mut(nx).enumerate() {
                let (lo, hi) = range(y, ny);
                combine(row, &mut (lo..=hi).map(|k| &s[k * nx..(k + 1) * nx]));
            }
        }),
        _ => out.par_chunks_mut(nx).enumerate().for_each(|(r, o)| {
            let row = &src[r * nx..(r + 1) * nx];
            for (x, v) in o.iter_mut().enumerate() {
                let (lo, hi) = range(x, nx);
                *v = row[lo..=hi].iter().copied().fold(row[lo], pick);
            }
        }),
    }
    out
}

/// The bounds of every region of `vol` (see the module note).
pub fn region_bounds(vol: &Volume) -> RegionBounds {
    let d = [
        vol.dims[0] as usize,
        vol.dims[1] as usize,
        vol.dims[2] as usize,
    ];
    let [nx, ny, nz] = d;
    let v: Vec<f32> = vol.data.iter().map(|&x| f32::from(x)).collect();
    // Per voxel: each axis's second difference centred there and each
    // pair of axes' mixed difference with its lower corner there (clamped
    // reads, as the reconstruction's; beyond the volume both are 0). The
    // neighbour of voxel i along axis a, clamped: its index.
    let strides = [1, nx, nx * ny];
    let step = move |i: usize, q: [usize; 3], a: usize, up: bool| -> usize {
        match (up, q[a]) {
            (true, c) if c + 1 < d[a] => i + strides[a],
            (false, c) if c > 0 => i - strides[a],
            _ => i,
        }
    };
    let per_voxel = |f: &(dyn Fn(usize, [usize; 3]) -> f32 + Sync)| -> Vec<f32> {
        let mut out = vec![0.0f32; nx * ny * nz];
        out.par_chunks_mut(nx * ny).enumerate().for_each(|(z, s)| {
            for y in 0..ny {
                for x in 0..nx {
                    s[x + nx * y] = f(x + nx * (y + ny * z), [x, y, z]);
                }
            }
        });
        out
    };
    let second = |a: usize| {
        let v = &v;
        per_voxel(&move |i, q| {
            (v[step(i, q, a, false)] - 2.0 * v[i] + v[step(i, q, a, true)]).abs()
        })
    };
    let mixed = |a: usize, b: usize| {
        let v = &v;
        per_voxel(&move |i, q| {
            let (ia, ib) = (step(i, q, a, true), step(i, q, b, true));
            let mut qa = q;
            qa[a] = (q[a] + 1).min(d[a] - 1);
            let iab = step(ia, qa, b, true);
            (v[iab] - v[ia] - v[ib] + v[i]).abs()
        })
    };
    // A windowed maximum (or minimum) over a box given per axis as
    // offsets [a, b].
    let boxed = |data: Vec<f32>, win: [(i64, i64); 3], max: bool| -> Vec<f32> {
        let mut cur = data;
        for (axis, (a, b)) in win.into_iter().enumerate() {
            cur = window(&cur, d, axis, a, b, max);
        }
        cur
    };
    let all = (-2, 2);
    let values: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
    let value = hull::hull(&values, d);
    drop(values);
    // Second differences along a: centres c - 1 ..= c + 1 along a, rows
    // c - 2 ..= c + 2 across; mixed ones: lower corners c - 2 ..= c along
    // both of their axes, c - 2 ..= c + 2 along the third.
    let dd: Vec<Vec<f32>> = (0..3)
        .map(|a| {
            let mut w = [all; 3];
            w[a] = (-1, 1);
            boxed(second(a), w, true)
        })
        .collect();
    let mm = |a: usize, b: usize| {
        let mut w = [all; 3];
        w[a] = (-2, 0);
        w[b] = (-2, 0);
        boxed(mixed(a, b), w, true)
    };
    let (mxy, mxz, myz) = (mm(0, 1), mm(0, 2), mm(1, 2));
    let kd = SECOND_DIFFERENCE_WEIGHTS * VALUE_WEIGHTS * VALUE_WEIGHTS;
    let km = FIRST_DIFFERENCE_WEIGHTS * FIRST_DIFFERENCE_WEIGHTS * VALUE_WEIGHTS;
    let texels: Vec<[f32; 4]> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|i| {
            let f = |p: &[Vec<f32>], a: usize| f64::from(p[a][i]);
            let (mxy, mxz, myz) = (f64::from(mxy[i]), f64::from(mxz[i]), f64::from(myz[i]));
            let rows = [
                kd * f(&dd, 0) + km * (mxy + mxz),
                kd * f(&dd, 1) + km * (mxy + myz),
                kd * f(&dd, 2) + km * (mxz + myz),
            ];
            let m2 = rows[0].max(rows[1]).max(rows[2]);
            let (hi, lo) = value[i];
            [
                outward(hi, true),
                outward(lo, false),
                outward(m2, true),
                0.0,
            ]
        })
        .collect();
    let (block_dims, blocks) = blocks_of(&texels, vol.dims);
    RegionBounds {
        dims: vol.dims,
        texels,
        block_dims,
        blocks,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::filter::{c1_2ef, catmull_rom};
    use crate::test_rng::xorshift;

    fn grid(n: usize) -> impl Iterator<Item = f64> {
        (0..=n).map(move |i| i as f64 / n as f64)
    }

    /// The constants are the suprema they are said to be (to 1e-9 on a
    /// fine grid, and attained where stated).
    #[test]
    fn constants_are_the_filters_suprema() {
        let abs_sum = |w: [f64; 4]| w.iter().map(|x| x.abs()).sum::<f64>();
        let v = grid(10_000)
            .map(|t| abs_sum(catmull_rom(t)))
            .fold(0.0, f64::max);
        assert!((v - VALUE_WEIGHTS).abs() < 1e-9, "{v}");
        let s = grid(10_000)
            .map(|t| (2.0 - 3.0 * t).abs() + (3.0 * t - 1.0).abs())
            .fold(0.0, f64::max);
        assert!((s - SECOND_DIFFERENCE_WEIGHTS).abs() < 1e-9, "{s}");
        // Catmull-Rom's derivative weights, by differentiating its
        // weights numerically, in first-difference form.
        let dw = |t: f64| {
            let e = 1e-6;
            let (a, b) = (catmull_rom(t + e), catmull_rom(t - e));
            [0, 1, 2, 3].map(|i| (a[i] - b[i]) / (2.0 * e))
        };
        let f = grid(2_000)
            .map(|t| {
                let w = dw(t.clamp(1e-5, 1.0 - 1e-5));
                w[0].abs() + (w[0] + w[1]).abs() + w[3].abs()
            })
            .fold(0.0, f64::max);
        assert!((f - FIRST_DIFFERENCE_WEIGHTS).abs() < 1e-6, "{f}");
        // (C1-2EF, the gradient filter, is not what the bound needs: the
        // bound is of the Catmull-Rom value's own derivatives.)
        assert!(c1_2ef(0.5).iter().map(|x| x.abs()).sum::<f64>() <= 1.5);
    }

    /// The second-difference form of the second derivative is an
    /// identity: on random rows it equals the weights' second derivative
    /// applied directly.
    #[test]
    fn second_difference_form_is_exact() {
        let w2 = |t: f64| [2.0 - 3.0 * t, 9.0 * t - 5.0, 4.0 - 9.0 * t, 3.0 * t - 1.0];
        // w2 is the second derivative of catmull_rom (checked numerically).
        for t in [0.1, 0.37, 0.8] {
            let e = 1e-4;
            let (a, b, c) = (catmull_rom(t + e), catmull_rom(t), catmull_rom(t - e));
            for i in 0..4 {
                let num = (a[i] - 2.0 * b[i] + c[i]) / (e * e);
                assert!((num - w2(t)[i]).abs() < 1e-5, "t {t} tap {i}: {num}");
            }
            let v = [3.0, -7.0, 11.0, 2.5];
            let direct: f64 = (0..4).map(|i| w2(t)[i] * v[i]).sum();
            let (d0, d1) = (v[0] - 2.0 * v[1] + v[2], v[1] - 2.0 * v[2] + v[3]);
            assert!((direct - ((2.0 - 3.0 * t) * d0 + (3.0 * t - 1.0) * d1)).abs() < 1e-12);
        }
    }

    /// On random volumes, the reconstruction and its second derivative
    /// along random unit directions, at random points of every region,
    /// stay within the region's bounds (the Hessian by central differences
    /// of `filter::reconstruct`, away from the cell faces where Catmull-Rom's
    /// second derivative jumps).
    #[test]
    fn bounds_hold_on_random_volumes() {
        let mut bits = xorshift(0x9e37_79b9_7f4a_7c15);
        let mut rnd = move || (bits() >> 11) as f64 / (1u64 << 53) as f64;
        let dims = [7u32, 6, 5];
        let n = (dims[0] * dims[1] * dims[2]) as usize;
        let data: Vec<u16> = (0..n).map(|_| (rnd() * 4000.0) as u16).collect();
        let vol = Volume::new(dims, [1.0; 3], 16, data).unwrap();
        let b = region_bounds(&vol);
        let mut worst: f64 = 0.0;
        for z in 0..5 {
            for y in 0..6 {
                for x in 0..7 {
                    let [hi, lo, m2, _] = b.at([x, y, z]);
                    for _ in 0..40 {
                        // A point of the region, away from the cell faces
                        // at integer + 0 (region c spans c - 1/2 .. c + 1/2).
                        let mut q = [0.0; 3];
                        for (a, c) in [x, y, z].iter().enumerate() {
                            let mut off = rnd() - 0.5;
                            if off.abs() < 0.01 {
                                off = 0.02;
                            }
                            q[a] = *c as f64 + off.clamp(-0.49, 0.49);
                        }
                        let p = glam::DVec3::from_array(q);
                        let f = |p: glam::DVec3| crate::filter::reconstruct(&vol, p).0;
                        let v = f(p);
                        assert!(
                            v <= f64::from(hi) && v >= f64::from(lo),
                            "{v} outside {lo}..{hi}"
                        );
                        let u = glam::DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5).normalize();
                        let e = 1e-3;
                        let d2 = (f(p + u * e) - 2.0 * v + f(p - u * e)) / (e * e);
                        assert!(
                            d2.abs() <= f64::from(m2) * (1.0 + 1e-6) + 1e-3,
                            "{d2} > {m2}"
                        );
                        worst = worst.max(d2.abs() / f64::from(m2).max(1e-9));
                    }
                }
            }
        }
        // Not vacuous: the bound is approached within a factor of 10.
        assert!(worst > 0.1, "largest |f''| / m2 only {worst}");
    }

    /// The separable passes give, bit for bit, the bounds written out per
    /// region from its 5^3 clamped voxels as the module note states them
    /// (a straightforward reading of the derivation, region by region), on
    /// a random volume with one axis of a single voxel.
    #[test]
    fn separable_passes_equal_the_per_region_reading() {
        let mut bits = xorshift(0x2545_f491_4f6c_dd1d);
        let mut rnd = move || (bits() >> 40) as u16 % 3000;
        for dims in [[6u32, 5, 4], [7, 1, 3]] {
            let n = (dims[0] * dims[1] * dims[2]) as usize;
            let vol = Volume::new(dims, [1.0; 3], 16, (0..n).map(|_| rnd()).collect()).unwrap();
            let b = region_bounds(&vol);
            let g = |p: [i64; 3]| vol.get(p[0], p[1], p[2]);
            for z in 0..dims[2] as i64 {
                for y in 0..dims[1] as i64 {
                    for x in 0..dims[0] as i64 {
                        let c = [x, y, z];
                        let mut dd = [0.0f64; 3];
                        let mut mm = [[0.0f64; 3]; 3];
                        for k in -2..=2i64 {
                            for j in -2..=2i64 {
                                for i in -2..=2i64 {
                                    let o = [i, j, k];
                                    let p = [c[0] + i, c[1] + j, c[2] + k];
                                    for a in 0..3 {
                                        let mut e = [0i64; 3];
                                        e[a] = 1;
                                        let at = |s: i64| {
                                            g([p[0] + s * e[0], p[1] + s * e[1], p[2] + s * e[2]])
                                        };
                                        if o[a].abs() <= 1 {
                                            dd[a] = dd[a].max((at(-1) - 2.0 * at(0) + at(1)).abs());
                                        }
                                        for bb in a + 1..3 {
                                            if o[a] <= 0 && o[bb] <= 0 {
                                                let mut f = [0i64; 3];
                                                f[bb] = 1;
                                                let q = |s: i64, t: i64| {
                                                    g([
                                                        p[0] + s * e[0] + t * f[0],
                                                        p[1] + s * e[1] + t * f[1],
                                                        p[2] + s * e[2] + t * f[2],
                                                    ])
                                                };
                                                let m =
                                                    (q(1, 1) - q(1, 0) - q(0, 1) + q(0, 0)).abs();
                                                mm[a][bb] = mm[a][bb].max(m);
                                                mm[bb][a] = mm[a][bb];
                                            }
                                        }
                                    }
                                }
                            }
                        }
                        let kd = SECOND_DIFFERENCE_WEIGHTS * VALUE_WEIGHTS * VALUE_WEIGHTS;
                        let km =
                            FIRST_DIFFERENCE_WEIGHTS * FIRST_DIFFERENCE_WEIGHTS * VALUE_WEIGHTS;
                        let m2 = (0..3)
                            .map(|a| {
                                kd * dd[a]
                                    + km * (0..3)
                                        .filter(|&bb| bb != a)
                                        .map(|bb| mm[a][bb])
                                        .sum::<f64>()
                            })
                            .fold(0.0, f64::max);
                        // The value: the largest and smallest of the 7^3
                        // tensor-product Bezier points, each the net's
                        // weights of the three axes applied to the 5^3
                        // voxels (integers, so exact in any order).
                        let w = |k: usize, t: usize| {
                            let mut e = [0.0; 5];
                            e[t] = 1.0;
                            region_net(e)[k]
                        };
                        let (mut hi, mut lo) = (f64::MIN, f64::MAX);
                        for pk in 0..7 {
                            for pj in 0..7 {
                                for pi in 0..7 {
                                    let mut point = 0.0;
                                    for (k, tk) in (-2..=2i64).enumerate() {
                                        for (j, tj) in (-2..=2i64).enumerate() {
                                            for (i, ti) in (-2..=2i64).enumerate() {
                                                point += w(pi, i)
                                                    * w(pj, j)
                                                    * w(pk, k)
                                                    * g([c[0] + ti, c[1] + tj, c[2] + tk]);
                                            }
                                        }
                                    }
                                    hi = hi.max(point / NET_SCALE.powi(3));
                                    lo = lo.min(point / NET_SCALE.powi(3));
                                }
                            }
                        }
                        let want = [
                            outward(hi, true),
                            outward(lo, false),
                            outward(m2, true),
                            0.0,
                        ];
                        let c32 = [x as i32, y as i32, z as i32];
                        assert_eq!(b.at(c32), want, "{dims:?} region {c:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn outward_rounding_keeps_the_side() {
        for x in [0.1f64, -0.1, 1e-30, 12_345.678_901_234, -7.3e5, 0.0] {
            assert!(f64::from(outward(x, true)) >= x);
            assert!(f64::from(outward(x, false)) <= x);
        }
    }

    /// A constant volume has no curvature and its value for bounds.
    #[test]
    fn constant_volume_is_flat() {
        let vol = Volume::new([4, 4, 4], [1.0; 3], 8, vec![77; 64]).unwrap();
        let b = region_bounds(&vol);
        assert!(b.texels.iter().all(|t| *t == [77.0, 77.0, 0.0, 0.0]));
    }
}
