//! Reconstruction filters: Catmull-Rom for values, C1-2EF for derivatives,
//! trilinear for (SC)R.
//!
//! Every filter is written as the four (or two) weights applied to the
//! samples around a point, as a function of the fractional position `t` in
//! [0, 1) between sample `i` and `i + 1`: the weights multiply samples
//! `i - 1, i, i + 1, i + 2`. That is the form both the CPU reference and the
//! shaders evaluate (`shaders/include/filter.glsl` mirrors the value and
//! derivative filters and the region reconstruction, `sample_scr.glsl` the
//! trilinear one; the rest says "CPU only"), and it makes the 3D
//! reconstruction a separable 4x4x4 tensor product.
//!
//! Borders: samples outside the grid are clamped to the edge voxel
//! (`Volume::get` on the CPU, integer clamping before `texelFetch` on the GPU).

use glam::DVec3;

use crate::volume::Volume;

/// Catmull-Rom spline weights: the cubic BC-spline with B = 0, C = 1/2
/// (Mitchell & Netravali 1988, Eq. 8; the optimal BC-spline of Möller et al.
/// 1997). Interpolating (w = (0, 1, 0, 0) at t = 0), weights sum to 1.
pub fn catmull_rom(t: f64) -> [f64; 4] {
    let t2 = t * t;
    let t3 = t2 * t;
    [
        0.5 * (-t3 + 2.0 * t2 - t),
        0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
        0.5 * (-3.0 * t3 + 4.0 * t2 + t),
        0.5 * (t3 - t2),
    ]
}

/// C1-2EF derivative filter weights (Möller, Mueller, Kurzion, Machiraju &
/// Yagel 1998, "Design of accurate and smooth filters for function and
/// derivative reconstruction": continuous (C1 reconstruction of the function),
/// 2 error-free orders, four weights; Teem's `tmf:d1,c1,2ef`). Weights sum to 0
/// and the derivative of a polynomial of degree <= 2 is exact.
pub fn c1_2ef(t: f64) -> [f64; 4] {
    let u = 1.0 - t;
    [
        -0.5 * u * u,
        1.5 * t * t - 2.0 * t,
        -1.5 * t * t + t + 0.5,
        0.5 * t * t,
    ]
}

/// Linear interpolation weights for samples `i, i + 1`. CPU only: the
/// shaders' `trilinear` multiplies them out (shaders/include/sample_scr.glsl).
pub fn linear(t: f64) -> [f64; 2] {
    [1.0 - t, t]
}

/// Splits a continuous index-space coordinate into the base sample `i` (the
/// sample at or below) and the fraction `t` in [0, 1). CPU only: the shaders
/// write `floor` and `p - floor(p)`.
pub fn split(x: f64) -> (i64, f64) {
    let f = x.floor();
    (f as i64, x - f)
}

/// Value and index-space gradient reconstructed at `p` (voxel index
/// coordinates: voxel `i` sits at `i`): Catmull-Rom for the value, and for
/// each gradient component C1-2EF along that axis times Catmull-Rom along the
/// other two. Returns `(value, d value / d index)`.
pub fn reconstruct(vol: &Volume, p: DVec3) -> (f64, DVec3) {
    let (ix, tx) = split(p.x);
    let (iy, ty) = split(p.y);
    let (iz, tz) = split(p.z);
    let (wx, wy, wz) = (catmull_rom(tx), catmull_rom(ty), catmull_rom(tz));
    let (dx, dy, dz) = (c1_2ef(tx), c1_2ef(ty), c1_2ef(tz));
    let mut value = 0.0;
    let mut grad = DVec3::ZERO;
    for k in 0..4 {
        for j in 0..4 {
            // Partial sums over x for this (j, k) row.
            let (mut sv, mut sd) = (0.0, 0.0);
            for i in 0..4 {
                let v = vol.get(ix - 1 + i as i64, iy - 1 + j as i64, iz - 1 + k as i64);
                sv += wx[i] * v;
                sd += dx[i] * v;
            }
            value += wy[j] * wz[k] * sv;
            grad.x += wy[j] * wz[k] * sd;
            grad.y += dy[j] * wz[k] * sv;
            grad.z += wy[j] * dz[k] * sv;
        }
    }
    (value, grad)
}

/// Fraction `t` and first index (into the 5 voxels c - 2 ..= c + 2) of the
/// 4 taps of sub-sample `i` (0..4) of the voxel region centred on voxel c:
/// offsets -3/8, -1/8 have base c - 1 (t = 5/8, 7/8), offsets 1/8, 3/8 base
/// c (t = 1/8, 3/8). The sub-sample offsets are those of
/// `attributes::sample_offset`.
pub fn region_tap(i: usize) -> (f64, usize) {
    const T: [f64; 4] = [0.625, 0.875, 0.125, 0.375];
    (T[i], usize::from(i >= 2))
}

/// The 5^3 voxels around voxel `c` (c - 2 ..= c + 2 per axis, clamped to the
/// edge as `Volume::get`), `x + 5 (y + 5 z)`: what the 4^3 sub-samples of its
/// region read. GLSL mirror: `region_voxels` in filter.glsl (which also
/// gives their range; attributes.comp calls it).
pub fn region_voxels(vol: &Volume, c: [i64; 3]) -> [f64; 125] {
    let mut vox = [0.0; 125];
    for z in 0..5 {
        for y in 0..5 {
            for x in 0..5 {
                vox[x + 5 * (y + 5 * z)] = vol.get(
                    c[0] + x as i64 - 2,
                    c[1] + y as i64 - 2,
                    c[2] + z as i64 - 2,
                );
            }
        }
    }
    vox
}

/// `reconstruct` at the 4^3 sub-samples of the voxel region centred on a
/// voxel, given the 5^3 voxels around it (`vox[x + 5 (y + 5 z)]`, the voxel
/// at c + (x, y, z) - 2, clamped to the edge by the caller). Returns the
/// values and index-space gradients at sample `i + 4 (j + 4 k)`.
///
/// The same weights as `reconstruct`, applied one axis at a time (x, then
/// y, then z) so that the partial sums are shared between the samples: about
/// 2,800 multiply-adds for the region instead of 64 x 250. The result equals
/// 64 calls of `reconstruct` up to rounding (tested).
pub fn reconstruct_region(vox: &[f64; 125]) -> ([f64; 64], [DVec3; 64]) {
    let cr: [([f64; 4], [f64; 4], usize); 4] = std::array::from_fn(|i| {
        let (t, b) = region_tap(i);
        (catmull_rom(t), c1_2ef(t), b)
    });
    // Along x: per row (y, z) and sample i, the value and derivative sums.
    let mut xv = [[0.0; 25]; 4];
    let mut xd = [[0.0; 25]; 4];
    for (i, (w, dw, b)) in cr.iter().enumerate() {
        for row in 0..25 {
            let (mut sv, mut sd) = (0.0, 0.0);
            for a in 0..4 {
                let v = vox[b + a + 5 * row];
                sv += w[a] * v;
                sd += dw[a] * v;
            }
            xv[i][row] = sv;
            xd[i][row] = sd;
        }
    }
    // Along y: per (i, j) and slice z: value (wy wx), d/dy (dy wx), d/dx (wy dx).
    let mut yv = [[[0.0; 5]; 4]; 4];
    let mut yy = [[[0.0; 5]; 4]; 4];
    let mut yx = [[[0.0; 5]; 4]; 4];
    for i in 0..4 {
        for (j, (w, dw, b)) in cr.iter().enumerate() {
            for z in 0..5 {
                let (mut sv, mut sy, mut sx) = (0.0, 0.0, 0.0);
                for c in 0..4 {
                    let row = b + c + 5 * z;
                    sv += w[c] * xv[i][row];
                    sy += dw[c] * xv[i][row];
                    sx += w[c] * xd[i][row];
                }
                yv[i][j][z] = sv;
                yy[i][j][z] = sy;
                yx[i][j][z] = sx;
            }
        }
    }
    // Along z.
    let mut value = [0.0; 64];
    let mut grad = [DVec3::ZERO; 64];
    for (k, (w, dw, b)) in cr.iter().enumerate() {
        for j in 0..4 {
            for i in 0..4 {
                let (mut f, mut g) = (0.0, DVec3::ZERO);
                for c in 0..4 {
                    let z = b + c;
                    f += w[c] * yv[i][j][z];
                    g.x += w[c] * yx[i][j][z];
                    g.y += w[c] * yy[i][j][z];
                    g.z += dw[c] * yv[i][j][z];
                }
                value[i + 4 * (j + 4 * k)] = f;
                grad[i + 4 * (j + 4 * k)] = g;
            }
        }
    }
    (value, grad)
}

/// Trilinear interpolation of a scalar field given at voxel positions
/// (`get(i, j, k)`, clamp-to-edge done by the caller) at index-space `p`.
// Indexed loops on purpose: i, j, k are also the voxel offsets.
#[allow(clippy::needless_range_loop)]
pub fn trilinear(get: impl Fn(i64, i64, i64) -> f64, p: DVec3) -> f64 {
    let (ix, tx) = split(p.x);
    let (iy, ty) = split(p.y);
    let (iz, tz) = split(p.z);
    let (wx, wy, wz) = (linear(tx), linear(ty), linear(tz));
    let mut acc = 0.0;
    for k in 0..2 {
        for j in 0..2 {
            for i in 0..2 {
                acc += wx[i] * wy[j] * wz[k] * get(ix + i as i64, iy + j as i64, iz + k as i64);
            }
        }
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The separable region reconstruction equals `reconstruct` at each of
    /// the 64 sub-samples (up to f64 rounding of differently ordered sums),
    /// on random voxels, including regions clamped at the volume's corner.
    #[test]
    fn region_reconstruction_equals_pointwise() {
        let mut bits = crate::test_rng::xorshift(0x2545_f491_4f6c_dd1d);
        let mut rnd = move || (bits() >> 40) as u16 % 4096;
        let dims = [7u32, 6, 5];
        let data: Vec<u16> = (0..7 * 6 * 5).map(|_| rnd()).collect();
        let vol = Volume::new(dims, [1.0; 3], 16, data).unwrap();
        for c in [[3i64, 3, 2], [0, 0, 0], [6, 5, 4], [1, 4, 3]] {
            let vox = region_voxels(&vol, c);
            let (value, grad) = reconstruct_region(&vox);
            for k in 0..4 {
                for j in 0..4 {
                    for i in 0..4 {
                        let off = |n: usize| (2.0 * n as f64 - 3.0) / 8.0;
                        let p = DVec3::new(
                            c[0] as f64 + off(i),
                            c[1] as f64 + off(j),
                            c[2] as f64 + off(k),
                        );
                        let (f, g) = reconstruct(&vol, p);
                        let s = i + 4 * (j + 4 * k);
                        assert!(
                            (value[s] - f).abs() <= 1e-9 * 4096.0,
                            "{c:?} {s}: {} vs {f}",
                            value[s]
                        );
                        assert!(
                            (grad[s] - g).abs().max_element() <= 1e-9 * 4096.0,
                            "{c:?} {s}"
                        );
                    }
                }
            }
        }
    }

    /// 1D reconstruction of samples `s(i)` at x with the given 4-tap weights.
    fn recon1(s: impl Fn(f64) -> f64, x: f64, w: fn(f64) -> [f64; 4]) -> f64 {
        let (i, t) = split(x);
        let w = w(t);
        (0..4).map(|k| w[k] * s((i - 1 + k as i64) as f64)).sum()
    }

    /// Independent cubic B-spline weights (de Boor), written from the basis
    /// definition rather than from `c1_2ef`.
    fn bspline(t: f64) -> [f64; 4] {
        let u = 1.0 - t;
        [
            u * u * u / 6.0,
            (3.0 * t * t * t - 6.0 * t * t + 4.0) / 6.0,
            (-3.0 * t * t * t + 3.0 * t * t + 3.0 * t + 1.0) / 6.0,
            t * t * t / 6.0,
        ]
    }

    #[test]
    fn weights_sum_to_one_and_zero() {
        for n in 0..=100 {
            let t = n as f64 / 100.0;
            let s: f64 = catmull_rom(t).iter().sum();
            let d: f64 = c1_2ef(t).iter().sum();
            assert!((s - 1.0).abs() < 1e-15, "Catmull-Rom sum {s} at t={t}");
            assert!(d.abs() < 1e-15, "C1-2EF sum {d} at t={t}");
        }
    }

    #[test]
    fn catmull_rom_interpolates_and_reproduces_quadratics() {
        assert_eq!(catmull_rom(0.0), [0.0, 1.0, 0.0, 0.0]);
        let quad = |x: f64| 3.0 - 2.0 * x + 0.7 * x * x;
        for n in 0..200 {
            let x = -3.0 + n as f64 * 0.0371;
            let r = recon1(quad, x, catmull_rom);
            assert!((r - quad(x)).abs() < 1e-12, "x={x}: {r} vs {}", quad(x));
        }
        // ...but not cubics (so the test above can tell).
        let cubic = |x: f64| x * x * x;
        assert!((recon1(cubic, 0.25, catmull_rom) - 0.015625).abs() > 1e-3);
    }

    #[test]
    fn c1_2ef_differentiates_quadratics_exactly() {
        let quad = |x: f64| 3.0 - 2.0 * x + 0.7 * x * x;
        let dquad = |x: f64| -2.0 + 1.4 * x;
        for n in 0..200 {
            let x = -3.0 + n as f64 * 0.0371;
            let r = recon1(quad, x, c1_2ef);
            assert!((r - dquad(x)).abs() < 1e-12, "x={x}: {r} vs {}", dquad(x));
        }
    }

    #[test]
    fn c1_2ef_is_the_cubic_bspline_derivative() {
        // Central difference of the independent B-spline weights.
        let e = 1e-6;
        for n in 1..100 {
            let t = n as f64 / 100.0;
            let (a, b) = (bspline(t + e), bspline(t - e));
            let w = c1_2ef(t);
            for k in 0..4 {
                let fd = (a[k] - b[k]) / (2.0 * e);
                assert!((fd - w[k]).abs() < 1e-8, "t={t} k={k}: {fd} vs {}", w[k]);
            }
        }
    }

    #[test]
    fn derivative_reconstruction_is_continuous_across_cells() {
        // Arbitrary (non-polynomial) samples: the reconstruction must not jump
        // at integer positions, where the active samples change.
        let s = |x: f64| (1.3 * x).sin() * 10.0 + (x * x * 0.1).cos();
        for i in -3..4 {
            let x = i as f64;
            for w in [c1_2ef as fn(f64) -> [f64; 4], catmull_rom] {
                let left = recon1(s, x - 1e-12, w);
                let right = recon1(s, x, w);
                assert!(
                    (left - right).abs() < 1e-9,
                    "jump at {x}: {left} vs {right}"
                );
            }
        }
    }
}
