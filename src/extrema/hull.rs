//! The value bounds `hi` and `lo` of a region: the largest and smallest
//! Bezier control point of the Catmull-Rom reconstruction over it.
//!
//! On a cell (taps a, b, c, d along an axis, t from b to c) Catmull-Rom is
//! the cubic with Bezier points `b, b + (c - a)/6, c - (d - b)/6, c`
//! (Hermite ends with the tangents `(c - a)/2`, `(d - b)/2`). A region
//! (side 1 around voxel c) is the upper half of cell c - 1 and the lower
//! half of cell c along each axis; split at t = 1/2 by de Casteljau, each
//! half is again a cubic with four Bezier points, the two halves sharing
//! the voxel value at c: seven points per axis, each a combination of the
//! five taps `c - 2 ..= c + 2` ([`region_net`]). The tricubic is the
//! tensor product, so over each of the region's eight octants it is a
//! tensor-product Bezier patch whose control points are the products of
//! the axes' points applied to the voxels: 7^3 points in all. Bernstein
//! polynomials are nonnegative and sum to 1, so the value lies between
//! the smallest and the largest of them (the convex hull property), and
//! the bound is attained wherever the field is linear (its Bezier points
//! then lie on it, the region's corners among them).
//!
//! Exact arithmetic: every point times 48 is an integer combination of the
//! taps (sixths, then eighths), so the three passes work on 48-scaled
//! values, integers below 2^53 for any 16-bit volume, and one division by
//! 48^3 ends them. The passes are separable: one axis's points over the
//! whole volume, then the next axis's over those, and the last axis's
//! folded straight into the running largest and smallest.

use rayon::prelude::*;

/// 48 times the seven Bezier points of Catmull-Rom over a region along one
/// axis, from its five taps `v[0..5]` (`c - 2 ..= c + 2`): the upper half
/// of cell c - 1 (from f(c - 1/2) to v(c)), then the lower half of cell c
/// (from v(c) to f(c + 1/2)). Exact for integer taps.
pub fn region_net(v: [f64; 5]) -> [f64; 7] {
    // Six times a cell's Bezier points (taps a, b, c, d).
    let net6 =
        |a: f64, b: f64, c: f64, d: f64| [6.0 * b, 6.0 * b + c - a, 6.0 * c - (d - b), 6.0 * c];
    let l = net6(v[0], v[1], v[2], v[3]);
    let r = net6(v[1], v[2], v[3], v[4]);
    // de Casteljau at t = 1/2, times 8.
    let mid = |b: [f64; 4]| b[0] + 3.0 * b[1] + 3.0 * b[2] + b[3];
    [
        mid(l),
        2.0 * (l[1] + 2.0 * l[2] + l[3]),
        4.0 * (l[2] + l[3]),
        8.0 * l[3],
        4.0 * (r[0] + r[1]),
        2.0 * (r[0] + 2.0 * r[1] + r[2]),
        mid(r),
    ]
}

/// The scale of [`region_net`]'s points per axis.
pub const NET_SCALE: f64 = 48.0;

/// `region_net` as weights of the five taps, one row per point.
fn net_weights() -> [[f64; 5]; 7] {
    let mut w = [[0.0; 5]; 7];
    for j in 0..5 {
        let mut e = [0.0; 5];
        e[j] = 1.0;
        for (k, p) in region_net(e).into_iter().enumerate() {
            w[k][j] = p;
        }
    }
    w
}

/// For every voxel q of a `dims` field `src` (x fastest), `f` of its five
/// values `q - 2 ..= q + 2` along `axis` (clamped to the volume, as the
/// reconstruction reads) and of `out[q]`. Row by row: across x the five
/// taps are five source rows (or one row shifted), so the inner loop runs
/// over contiguous memory.
fn along<S: Copy + Sync, T: Send>(
    src: &[S],
    dims: [usize; 3],
    axis: usize,
    out: &mut [T],
    f: impl Fn([S; 5], &mut T) + Sync,
) {
    let [nx, ny, nz] = dims;
    let clamp = |c: usize, k: i64, n: usize| (c as i64 + k).clamp(0, n as i64 - 1) as usize;
    let row = |y: usize, z: usize| &src[nx * (y + ny * z)..][..nx];
    out.par_chunks_mut(nx * ny)
        .enumerate()
        .for_each(|(z, slice)| {
            for (y, o) in slice.chunks_mut(nx).enumerate() {
                if axis == 0 {
                    let r = row(y, z);
                    for (x, o) in o.iter_mut().enumerate() {
                        f([-2, -1, 0, 1, 2].map(|k| r[clamp(x, k, nx)]), o);
                    }
                } else {
                    let rows = [-2, -1, 0, 1, 2].map(|k| match axis {
                        1 => row(clamp(y, k, ny), z),
                        _ => row(y, clamp(z, k, nz)),
                    });
                    let [r0, r1, r2, r3, r4] = rows;
                    for (x, o) in o.iter_mut().enumerate() {
                        f([r0[x], r1[x], r2[x], r3[x], r4[x]], o);
                    }
                }
            }
        });
}

/// The largest and smallest Bezier point of every region of the `dims`
/// volume `v` (x fastest), exactly: `(hi, lo)` per voxel.
pub fn hull(v: &[f64], dims: [usize; 3]) -> Vec<(f64, f64)> {
    let n = v.len();
    let w = net_weights();
    let dot = |row: &[f64; 5], t: [f64; 5]| row.iter().zip(t).map(|(a, b)| a * b).sum::<f64>();
    let mut acc = vec![(f64::MIN, f64::MAX); n];
    let (mut xs, mut xys) = (vec![0.0; n], vec![0.0; n]);
    for wi in &w {
        along(v, dims, 0, &mut xs, |t, o| *o = dot(wi, t));
        for wj in &w {
            along(&xs, dims, 1, &mut xys, |t, o| *o = dot(wj, t));
            along(&xys, dims, 2, &mut acc, |t, o| {
                for p in region_net(t) {
                    o.0 = o.0.max(p);
                    o.1 = o.1.min(p);
                }
            });
        }
    }
    let s = NET_SCALE.powi(3);
    acc.into_iter().map(|(hi, lo)| (hi / s, lo / s)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The net's end points are Catmull-Rom's value at the cells' midpoints
    /// (weights `(-1, 9, 9, -1) / 16`, times 48), its middle the voxel.
    #[test]
    fn net_ends_are_the_half_cell_values() {
        let w = net_weights();
        assert_eq!(w[0], [-3.0, 27.0, 27.0, -3.0, 0.0]);
        assert_eq!(w[3], [0.0, 0.0, 48.0, 0.0, 0.0]);
        assert_eq!(w[6], [0.0, -3.0, 27.0, 27.0, -3.0]);
        // Every point is an affine combination of the taps (Bezier points
        // of a constant are that constant) whose negative weights sum to
        // at most 1/8 (so the hull never exceeds the 5^3 voxels' range by
        // more than (1.25^3 - 1) / 2 of it over three axes).
        for row in w {
            assert_eq!(row.iter().sum::<f64>(), NET_SCALE);
            let neg: f64 = row.iter().filter(|x| **x < 0.0).sum();
            assert!(-neg <= NET_SCALE / 8.0, "{row:?}");
        }
    }

    /// On a line (Catmull-Rom reproduces it) the seven points are evenly
    /// spaced from the value at c - 1/2 to the value at c + 1/2.
    #[test]
    fn net_of_a_line_is_evenly_spaced() {
        let (a, s) = (1000.0, -37.0);
        let p = region_net([-2.0, -1.0, 0.0, 1.0, 2.0].map(|k| a + s * k));
        for (k, x) in p.iter().enumerate() {
            assert_eq!(
                *x,
                NET_SCALE * (a + s * (k as f64 - 3.0) / 6.0),
                "point {k}"
            );
        }
    }

    /// On a linear field the bounds are attained: the largest and the
    /// smallest of the region's corner values, exactly (inside, where no
    /// clamp bends the field).
    #[test]
    fn hull_of_a_ramp_is_its_corners() {
        let dims = [7usize, 6, 8];
        let g = [3.0, -5.0, 2.0];
        let f = |q: [f64; 3]| 100.0 + g[0] * q[0] + g[1] * q[1] + g[2] * q[2];
        let mut v = vec![0.0; dims.iter().product()];
        for z in 0..dims[2] {
            for y in 0..dims[1] {
                for x in 0..dims[0] {
                    v[x + dims[0] * (y + dims[1] * z)] = f([x, y, z].map(|c| c as f64));
                }
            }
        }
        let h = hull(&v, dims);
        let half: f64 = g.iter().map(|x| x.abs() / 2.0).sum();
        for z in 2..dims[2] - 2 {
            for y in 2..dims[1] - 2 {
                for x in 2..dims[0] - 2 {
                    let c = f([x, y, z].map(|c| c as f64));
                    assert_eq!(h[x + dims[0] * (y + dims[1] * z)], (c + half, c - half));
                }
            }
        }
    }

    /// A single voxel of 48 in zeros, by hand from the net's columns (the
    /// impulse's weights in each point, per axis: at the voxel's own
    /// region `27, 38, 48, 48, 48, 38, 27`; one region on `27, 16, 4, 0,
    /// -4, -4, -3`; two on `-3, -2, 0, ...`), times the other two axes'
    /// own-region column, all over 48^2: the voxel's region spans 48 down
    /// to `27^3 / 48^2` (the field at its corners), the next one 27
    /// (`f(4.5)`, the half-cell value 9/16 of 48) down to the
    /// undershoot -4, the one after 0 down to -3, and the third none.
    #[test]
    fn hull_of_an_impulse() {
        let dims = [9usize, 9, 9];
        let mut v = vec![0.0; 9 * 9 * 9];
        let at = |x: usize, y: usize, z: usize| x + 9 * (y + 9 * z);
        v[at(4, 4, 4)] = 48.0;
        let h = hull(&v, dims);
        assert_eq!(h[at(4, 4, 4)], (48.0, 27.0f64.powi(3) / 48.0f64.powi(2)));
        assert_eq!(h[at(5, 4, 4)], (27.0, -4.0));
        assert_eq!(h[at(4, 3, 4)], (27.0, -4.0));
        assert_eq!(h[at(4, 4, 6)], (0.0, -3.0));
        assert_eq!(h[at(7, 4, 4)], (0.0, 0.0));
    }
}
