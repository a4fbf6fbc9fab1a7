//! The voxel attributes of the proposed method (Sano et al. §3-4.1): the
//! Haar analysis of the 4^3 tau/sigma samples of a voxel region, the error
//! measure D(c) of Eq. (6) and the per-pixel model's, the RMF, and the
//! attribute byte layout. What the ray caster makes of the byte (the RRL
//! of Eqs. (9)-(10), Eq. (12), the per-pixel allocation) is `subdivision`.
//!
//! Pure functions of numbers: `cpu::attributes` feeds them from the volume and
//! `shaders/include/attributes.glsl` mirrors each one the GPU pass needs
//! (the rest says "CPU only").
//!
//! ## The attribute byte
//! One R8_UINT texel per region, its values defined in `src/layout.rs`:
//! `ATTR_SCR` (0) when the RMF is (SC)R (the region is constant); otherwise
//! the region's error measure D, log-quantised and rounded up
//! ([`encode_d`]): `ATTR_D_ZERO` for D = 0, then D = (1 + m/8) 2^e for e
//! from 2^-12 up, 8 codes per octave. The byte depends on the transfer
//! function and on which error model D is (the paper's Eq. 6 or the
//! per-pixel model), not on E_b, the RRL bits or a pixel budget: those are
//! applied at render time (the paper's RRL through
//! `subdivision::rrl_table`), so changing the precision never reruns the
//! attribute pass. Where the paper stores the RRL for one E_b, precast
//! stores what any E_b is computed from.
//!
//! ## Sub-sample positions
//! Sample `s = i + 4 (j + 4 k)`, `i, j, k` in 0..4, lies at offset
//! `((2i - 3) / 8, (2j - 3) / 8, (2k - 3) / 8)` voxels from the voxel centre
//! (the paper's `(2l - 3) h / 4` with `2h` = one voxel).
//!
//! ## Haar coefficients and derivative estimates
//! The 4^3 samples form 2^3 blocks `(bx, by, bz)` of 2^3 samples. One level of
//! the 3D Haar filter bank (low `(a + b) / 2`, high `(b - a) / 2` per axis,
//! the 3D form of Eq. (8)) gives per block the seven detail coefficients
//! `d^{pqr}`, `p, q, r` in {0, 1} not all 0 (`1` = high-pass along that axis).
//!
//! With `delta_a` the sub-sample spacing along axis `a` in ray-length units
//! (a quarter voxel times the axis' spacing ratio), a Taylor expansion gives
//! `d^{100}_b = (delta_x / 2) (tau_x + tau_xx X_b + tau_xy Y_b + tau_xz Z_b) + O(delta^3)`
//! with block centres `X_b = +-delta_x`, hence the estimates used here:
//!
//! - `tau_x  = sum_b d^{100}_b / (4 delta_x)`
//! - `tau_xx = sum_{by,bz} (d^{100}_{1,by,bz} - d^{100}_{0,by,bz}) / (4 delta_x^2)`
//! - `tau_xy = sum_b d^{110}_b / (2 delta_x delta_y)`
//!
//! and the same with the axes permuted. These are exact for quadratic fields
//! and O(delta^2) otherwise. The second-derivative formula is the paper's 3D
//! formula; the paper's printed 3D first-derivative and cross-derivative
//! formulas (`sum d / h`, `sum 4 d / h^2`) are its 2D formulas carried over and
//! are off by a factor of 2 in 3D with the Eq. (8) normalisation, so the
//! constants above are the ones derived for 3D (checked by the tests below).

use crate::layout::{ATTR_D_FIRST, ATTR_D_MIN_EXP, ATTR_D_SATURATED, ATTR_D_ZERO, ATTR_SCR};

/// Index of sub-sample `(i, j, k)`. CPU only: the shaders index sub-samples
/// inline as `i + 4 (j + 4 k)`.
pub fn sample_index(i: usize, j: usize, k: usize) -> usize {
    i + 4 * (j + 4 * k)
}

/// Offset of sub-sample coordinate `i` (0..4) from the voxel centre, voxels.
pub fn sample_offset(i: usize) -> f64 {
    (2.0 * i as f64 - 3.0) / 8.0
}

/// The seven Haar detail coefficients of each of the eight blocks:
/// `haar[block][code - 1]`, block = `bx + 2 (by + 2 bz)`, code = `p + 2q + 4r`
/// (1 = d^{100}, 2 = d^{010}, 3 = d^{110}, 4 = d^{001}, 5 = d^{101},
/// 6 = d^{011}, 7 = d^{111}): the sum over the block's 2^3 samples with the
/// sign `haar_sign` gives per axis, over 8 (Eq. 8 in 3D).
///
/// Computed as the filter bank does it, one axis at a time: each pair along
/// x becomes (sum, difference), then along y, then along z. Besides being
/// cheaper, this is exact on a constant block (every difference is c - c or
/// 2^k c - 2^k c), where summing the eight signed samples in turn is not:
/// -c - c - c rounds, and for 2 in 3 random constants d^{001} came out a
/// rounding error away from 0, which made a constant region R(SC).
pub fn haar_coefficients(c: &[f64; 64]) -> [[f64; 7]; 8] {
    let mut out = [[0.0; 7]; 8];
    for bz in 0..2 {
        for by in 0..2 {
            for bx in 0..2 {
                let block = bx + 2 * (by + 2 * bz);
                // s[a + 2 b + 4 c]: sample (a, b, c) of the block; after the
                // stage of each axis, bit `axis` of the index says "difference".
                let mut s = [0.0; 8];
                for (k, v) in s.iter_mut().enumerate() {
                    *v = c[sample_index(
                        2 * bx + (k & 1),
                        2 * by + ((k >> 1) & 1),
                        2 * bz + (k >> 2),
                    )];
                }
                for axis in 0..3 {
                    let step = 1 << axis;
                    for k in (0..8).filter(|k| k & step == 0) {
                        let (lo, hi) = (s[k], s[k + step]);
                        s[k] = lo + hi;
                        s[k + step] = hi - lo;
                    }
                }
                for code in 1..8 {
                    out[block][code - 1] = s[code] / 8.0;
                }
            }
        }
    }
    out
}

/// Filter tap sign: low-pass `+1, +1`; high-pass `-1, +1`. CPU only: the
/// tests' direct form of the Haar sums.
pub fn haar_sign(high: usize, pos: usize) -> f64 {
    if high == 1 && pos == 0 {
        -1.0
    } else {
        1.0
    }
}

/// First and second partial derivatives estimated from the Haar coefficients.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Derivatives {
    /// (f_x, f_y, f_z)
    pub first: [f64; 3],
    /// (f_xx, f_yy, f_zz)
    pub second: [f64; 3],
    /// (f_xy, f_yz, f_zx)
    pub mixed: [f64; 3],
}

/// Section 3.2's estimates (with the 3D constants derived in the module doc).
/// `delta` is the sub-sample spacing per axis in ray-length units.
// Indexed loops on purpose: they read as the axis formulas above and as
// the GLSL mirror (attributes.glsl) does.
#[allow(clippy::needless_range_loop)]
pub fn haar_derivatives(d: &[[f64; 7]; 8], delta: [f64; 3]) -> Derivatives {
    let mut out = Derivatives::default();
    // Axis a's pure detail code is 1 << a.
    for a in 0..3 {
        let code = 1usize << a;
        let mut sum = 0.0;
        let mut diff = 0.0;
        for (block, coeffs) in d.iter().enumerate() {
            sum += coeffs[code - 1];
            let hi = (block >> a) & 1 == 1;
            diff += if hi {
                coeffs[code - 1]
            } else {
                -coeffs[code - 1]
            };
        }
        out.first[a] = sum / (4.0 * delta[a]);
        out.second[a] = diff / (4.0 * delta[a] * delta[a]);
    }
    // Mixed: xy (code 3), yz (code 6), zx (code 5).
    for (m, (a, b)) in [(0usize, 1usize), (1, 2), (2, 0)].into_iter().enumerate() {
        let code = (1usize << a) | (1usize << b);
        let sum: f64 = d.iter().map(|coeffs| coeffs[code - 1]).sum();
        out.mixed[m] = sum / (2.0 * delta[a] * delta[b]);
    }
    out
}

/// True when every detail coefficient is within `tolerance` of zero.
pub fn is_constant(d: &[[f64; 7]; 8], tolerance: f64) -> bool {
    d.iter().flatten().all(|v| v.abs() <= tolerance)
}

fn abs_sum(v: [f64; 3]) -> f64 {
    v[0].abs() + v[1].abs() + v[2].abs()
}

/// Eq. (6): D(c) from tau and sigma at the centre and their derivatives:
/// the bound on |f''| (f = tau e^{-int sigma}) that makes `t_s h^2 D / 24`
/// the error bound of the idealised midpoint rule `h f(m)` on a segment
/// counted from full transmittance (docs/design.md, "Error model").
pub fn error_measure(tau: f64, sigma: f64, dt: &Derivatives, ds: &Derivatives) -> f64 {
    abs_sum(dt.second)
        + abs_sum(dt.mixed)
        + 2.0 * abs_sum(dt.first) * sigma.abs()
        + tau.abs() * (sigma * sigma + abs_sum(ds.first))
}

/// The largest |u . g| over unit directions u: the Euclidean norm of the
/// gradient (Cauchy-Schwarz). Eqs. (3)-(5)'s sum of |partials| is up to
/// sqrt(3) times larger.
pub fn gradient_norm(g: [f64; 3]) -> f64 {
    (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt()
}

/// A bound on the largest |u^T H u| over unit directions u, the spectral
/// norm of the symmetric Hessian H with diagonal `second` and off-diagonal
/// `mixed` (xy, yz, zx): the smaller of its largest absolute row sum (an
/// induced norm, so at least the spectral radius; exact on H = I) and its
/// Frobenius norm (exact on rank 1, the Hessian of a planar surface
/// profile). Never above Eqs. (3)-(5)'s `sum |f_aa| + sum |f_ab|`, which
/// is at least every row sum.
pub fn hessian_norm(second: [f64; 3], mixed: [f64; 3]) -> f64 {
    let [xx, yy, zz] = second.map(f64::abs);
    let [xy, yz, zx] = mixed.map(f64::abs);
    let rows = (xx + xy + zx).max(yy + xy + yz).max(zz + yz + zx);
    let frobenius = (xx * xx + yy * yy + zz * zz + 2.0 * (xy * xy + yz * yz + zx * zx)).sqrt();
    rows.min(frobenius)
}

/// The per-pixel error measure: the bound, along any ray direction, on the
/// leading-order error of precast's compositing (tau and sigma held at
/// their midpoint values, that piece integrated exactly) on a subinterval
/// of length h entered with transmittance T:
/// `T (h^3 / 24) (|tau''| + 2 |tau sigma' - sigma tau'|)` in the intensity
/// it adds (`tau'' - 2 sigma tau' + 2 tau sigma'`, its first-derivative
/// terms taken together: along a direction u they are `2 u . (tau grad
/// sigma - sigma grad tau)`, which is `-2 sigma^2 u . grad S` for the shade
/// `S = tau / sigma`, small where the shade varies slowly), plus
/// `T (h^3 / 24) |sigma''| S_max` through the transmittance it leaves,
/// which scales everything behind it (at most `S_max` = `shade_max`, the
/// largest emission tau / sigma). Directional derivatives are bounded over
/// all unit directions by [`gradient_norm`] and [`hessian_norm`]. Derived
/// in docs/design.md ("Error model") and checked against closed-form
/// integrals in tests/error_model.rs.
pub fn pixel_error_measure(
    tau: f64,
    sigma: f64,
    dt: &Derivatives,
    ds: &Derivatives,
    shade_max: f64,
) -> f64 {
    let cross = [0, 1, 2].map(|a| tau * ds.first[a] - sigma * dt.first[a]);
    hessian_norm(dt.second, dt.mixed)
        + 2.0 * gradient_norm(cross)
        + shade_max * hessian_norm(ds.second, ds.mixed)
}

/// True when no iso surface can give opacity anywhere reconstructed from
/// voxels with values in `[lo, hi]`: Catmull-Rom keeps the value within
/// `FAR_VALUE_MARGIN * (hi - lo)` of that range and C1-2EF the gradient
/// below `FAR_GRADIENT_MARGIN * (hi - lo)` per unit length, so Levoy's
/// `|f_v - f| <= r |grad f|` cannot hold if `f_v` is further than
/// `(FAR_VALUE_MARGIN + FAR_GRADIENT_MARGIN r) (hi - lo)` from the range.
/// Lets the attribute pass skip regions in empty space exactly.
pub fn far_from_surfaces(lo: f64, hi: f64, surfaces: &[crate::transfer::IsoSurface]) -> bool {
    use crate::layout::{FAR_GRADIENT_MARGIN, FAR_VALUE_MARGIN};
    let range = hi - lo;
    surfaces.iter().all(|s| {
        let m = (FAR_VALUE_MARGIN as f64 + FAR_GRADIENT_MARGIN as f64 * s.thickness) * range;
        s.value < lo - m || s.value > hi + m
    })
}

/// The attribute byte of a region: `ATTR_SCR` if its RMF is (SC)R, else
/// its error measure `d` log-quantised ([`encode_d`]).
pub fn pack_attribute(scr: bool, d: f64) -> u8 {
    if scr {
        ATTR_SCR as u8
    } else {
        encode_d(d)
    }
}

/// The attribute byte as (RMF is (SC)R, the D it stands for). CPU only: the
/// shaders read the byte with `decode_d` and the host-made RRL table.
pub fn unpack_attribute(a: u8) -> (bool, f64) {
    (u32::from(a) == ATTR_SCR, decode_d(a))
}

/// `x = f * 2^e` with `f` in [1, 2) for a positive normal or subnormal `x`
/// (what GLSL's `frexp` gives, scaled by 2).
fn split_exponent(x: f64) -> (f64, i32) {
    let bits = x.to_bits();
    let raw = ((bits >> 52) & 0x7ff) as i32;
    if raw == 0 {
        // Subnormal: scale into the normal range first.
        let (f, e) = split_exponent(x * 2f64.powi(64));
        return (f, e - 64);
    }
    let f = f64::from_bits((bits & !(0x7ff << 52)) | (1023 << 52));
    (f, raw - 1023)
}

/// Log-quantises an error measure into an R(SC) attribute byte, rounding
/// up: the byte's D ([`decode_d`]) is the smallest code value at or above
/// `d`, `(1 + m/8) 2^e` (at most 12.5 % above it), `ATTR_D_ZERO` for 0,
/// the smallest code for positive `d` below `2^ATTR_D_MIN_EXP`, and
/// `ATTR_D_SATURATED` at or above the largest (and for NaN).
pub fn encode_d(d: f64) -> u8 {
    if d <= 0.0 {
        return ATTR_D_ZERO as u8;
    }
    if d.is_nan() || d.is_infinite() {
        return ATTR_D_SATURATED as u8;
    }
    let (f, mut e) = split_exponent(d);
    // m = ceil(8 (f - 1)), exact: f - 1 and the scaling by 8 are exact.
    let mut m = (8.0 * (f - 1.0)).ceil() as i32;
    if m == 8 {
        m = 0;
        e += 1;
    }
    if e < ATTR_D_MIN_EXP {
        return ATTR_D_FIRST as u8;
    }
    let code = ATTR_D_FIRST as i64 + 8 * i64::from(e - ATTR_D_MIN_EXP) + i64::from(m);
    code.min(i64::from(ATTR_D_SATURATED)) as u8
}

/// The D an attribute byte stands for: 0 for `ATTR_SCR` and `ATTR_D_ZERO`,
/// else `(1 + m/8) 2^e` (exact in f32 and f64).
pub fn decode_d(code: u8) -> f64 {
    let c = u32::from(code);
    if c < ATTR_D_FIRST {
        return 0.0;
    }
    let k = c - ATTR_D_FIRST;
    let e = (k / 8) as i32 + ATTR_D_MIN_EXP;
    (1.0 + f64::from(k % 8) / 8.0) * 2f64.powi(e)
}

/// What a set of attributes is computed from. Both renderers cache their
/// attributes under the key they were made for and reuse them for a render
/// whose key they [`serve`](AttributeKey::serves): this is the one rule for
/// when cached attributes are stale. Neither the camera nor the image size
/// is in it, so a walk-through reuses them, as the paper intends.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeKey {
    pub transfer: crate::transfer::Transfer,
    pub format: crate::params::TexFormat,
    /// What the attribute bytes depend on besides the transfer function:
    /// the error model (`layout::ERROR_MODEL_*`) and the RMF tolerance (as
    /// its bit pattern); `None`: the voxel tau/sigma alone, which is all
    /// (SC)R reads. Not E_b, the RRL bits or a pixel budget: the ray caster
    /// applies those to the stored D.
    pub adaptive: Option<(u32, u64)>,
}

impl AttributeKey {
    /// The attributes a render with `opts` reads.
    pub fn for_render(
        tf: &crate::transfer::Transfer,
        opts: &crate::params::RenderOptions,
    ) -> AttributeKey {
        let full = opts.method == crate::params::Method::Adaptive;
        let mut key = AttributeKey::full(tf, opts);
        if !full {
            key.adaptive = None;
        }
        key
    }

    /// The whole set (tau/sigma, RMF and RRL) for `opts`'s adaptive parameters.
    pub fn full(
        tf: &crate::transfer::Transfer,
        opts: &crate::params::RenderOptions,
    ) -> AttributeKey {
        // One set serves every component of a colour table: its pass
        // computes all three (`cpu::attributes::attribute_voxel`).
        let mut transfer = tf.clone();
        if let Some(t) = transfer.table.as_mut().filter(|t| t.is_colour()) {
            t.channel = 0;
        }
        AttributeKey {
            transfer,
            format: opts.tau_sigma_format,
            adaptive: Some((opts.error_model(), opts.rmf_tolerance.to_bits())),
        }
    }

    /// Whether attributes made for `self` serve a render that needs `need`:
    /// the same transfer function and format, and for an adaptive render
    /// the same adaptive parameters (a full set also serves (SC)R).
    pub fn serves(&self, need: &AttributeKey) -> bool {
        self.transfer == need.transfer
            && self.format == need.format
            && (need.adaptive.is_none() || self.adaptive == need.adaptive)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sample a field at the 4^3 sub-positions of a region centred at `c`,
    /// with the offsets scaled by `h` (h = 1: a real voxel region).
    fn sample(f: &dyn Fn([f64; 3]) -> f64, c: [f64; 3], h: f64) -> [f64; 64] {
        let mut out = [0.0; 64];
        for k in 0..4 {
            for j in 0..4 {
                for i in 0..4 {
                    let p = [
                        c[0] + h * sample_offset(i),
                        c[1] + h * sample_offset(j),
                        c[2] + h * sample_offset(k),
                    ];
                    out[sample_index(i, j, k)] = f(p);
                }
            }
        }
        out
    }

    fn estimate(f: &dyn Fn([f64; 3]) -> f64, c: [f64; 3], h: f64) -> Derivatives {
        haar_derivatives(&haar_coefficients(&sample(f, c, h)), [h / 4.0; 3])
    }

    #[test]
    fn exact_on_linear_and_quadratic_fields() {
        let c = [0.3, -1.2, 2.0];
        let lin = |p: [f64; 3]| 1.0 + 2.0 * p[0] - 3.0 * p[1] + 0.5 * p[2];
        let e = estimate(&lin, c, 1.0);
        for (got, want) in e.first.iter().zip([2.0, -3.0, 0.5]) {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert!(e.second.iter().chain(&e.mixed).all(|v| v.abs() < 1e-12));

        // f = x^2 + 2 y^2 - z^2 + 3xy - yz + 0.5 zx + x
        let quad = |p: [f64; 3]| {
            let [x, y, z] = p;
            x * x + 2.0 * y * y - z * z + 3.0 * x * y - y * z + 0.5 * z * x + x
        };
        let [x, y, z] = c;
        let e = estimate(&quad, c, 1.0);
        let first = [
            2.0 * x + 3.0 * y + 0.5 * z + 1.0,
            4.0 * y + 3.0 * x - z,
            -2.0 * z - y + 0.5 * x,
        ];
        let second = [2.0, 4.0, -2.0];
        let mixed = [3.0, -1.0, 0.5];
        for (got, want) in e
            .first
            .iter()
            .zip(first)
            .chain(e.second.iter().zip(second))
            .chain(e.mixed.iter().zip(mixed))
        {
            assert!((got - want).abs() < 1e-10, "{got} vs {want}");
        }
    }

    #[test]
    fn trigonometric_field_error_is_second_order() {
        let f =
            |p: [f64; 3]| (1.1 * p[0] + 0.3).sin() * (0.7 * p[1]).cos() * (0.9 * p[2] - 0.2).sin();
        // Analytic derivatives at c.
        let c: [f64; 3] = [0.4, 0.2, -0.3];
        let (a, b, g) = (1.1 * c[0] + 0.3, 0.7 * c[1], 0.9 * c[2] - 0.2);
        let fx = 1.1 * a.cos() * b.cos() * g.sin();
        let fxx = -1.21 * a.sin() * b.cos() * g.sin();
        let fxy = -1.1 * 0.7 * a.cos() * b.sin() * g.sin();
        let err = |h: f64| {
            let e = estimate(&f, c, h);
            [
                (e.first[0] - fx).abs(),
                (e.second[0] - fxx).abs(),
                (e.mixed[0] - fxy).abs(),
            ]
        };
        let (e1, e2) = (err(0.5), err(0.25));
        for q in 0..3 {
            let ratio = e1[q] / e2[q];
            // O(h^2): halving h divides the error by ~4.
            assert!(
                (3.5..4.5).contains(&ratio),
                "quantity {q}: ratio {ratio} ({} -> {})",
                e1[q],
                e2[q]
            );
        }
    }

    #[test]
    fn anisotropic_spacing_scales_derivatives() {
        // Region of a voxel 2.5 units long in z: sub-sample spacing 2.5/4 in z.
        let r = [1.0, 1.0, 2.5];
        let lin = |p: [f64; 3]| 3.0 * p[2];
        let mut s = [0.0; 64];
        for k in 0..4 {
            for j in 0..4 {
                for i in 0..4 {
                    s[sample_index(i, j, k)] = lin([0.0, 0.0, r[2] * sample_offset(k)]);
                }
            }
        }
        let e = haar_derivatives(&haar_coefficients(&s), [r[0] / 4.0, r[1] / 4.0, r[2] / 4.0]);
        assert!((e.first[2] - 3.0).abs() < 1e-12);
    }

    /// Eq. 8 in 3D as written: each coefficient the signed sum of its block's
    /// eight samples, over 8, summed in sample order.
    fn signed_sums(c: &[f64; 64]) -> [[f64; 7]; 8] {
        let mut out = [[0.0; 7]; 8];
        for (block, coefficients) in out.iter_mut().enumerate() {
            let (bx, by, bz) = (block & 1, (block >> 1) & 1, block >> 2);
            for code in 1..8 {
                let mut acc = 0.0;
                for k in 0..8 {
                    let (a, b, cc) = (k & 1, (k >> 1) & 1, k >> 2);
                    let s = haar_sign(code & 1, a)
                        * haar_sign((code >> 1) & 1, b)
                        * haar_sign(code >> 2, cc);
                    acc += s * c[sample_index(2 * bx + a, 2 * by + b, 2 * bz + cc)];
                }
                coefficients[code - 1] = acc / 8.0;
            }
        }
        out
    }

    /// The filter-bank stages compute Eq. 8's signed sums (to rounding), on
    /// pseudo-random samples; a swapped sign or stage order fails this.
    #[test]
    fn haar_stages_equal_the_signed_sums() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..200 {
            let mut c = [0.0; 64];
            for v in c.iter_mut() {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *v = (x >> 11) as f64 / (1u64 << 53) as f64 * 512.0 - 256.0;
            }
            let (a, b) = (haar_coefficients(&c), signed_sums(&c));
            for block in 0..8 {
                for code in 0..7 {
                    // Sums of 8 terms of magnitude <= 256: rounding below 1e-12.
                    assert!((a[block][code] - b[block][code]).abs() < 1e-12);
                }
            }
        }
    }

    /// A constant block has all coefficients exactly 0, whatever the
    /// constant, so the RMF's tolerance 0 finds every constant region. The
    /// signed sums in sample order do not: -c - c - c rounds, and the check
    /// below that they miss some of these constants keeps the test honest.
    #[test]
    fn haar_of_a_constant_block_is_exactly_zero() {
        let mut missed_by_sums = 0;
        for n in 1..2000 {
            let v = n as f64 * 0.1273 + 1.0 / n as f64;
            let c = [v; 64];
            assert!(
                haar_coefficients(&c).iter().flatten().all(|&d| d == 0.0),
                "constant {v}"
            );
            if !is_constant(&signed_sums(&c), 0.0) {
                missed_by_sums += 1;
            }
        }
        assert!(missed_by_sums > 0);
    }

    #[test]
    fn constant_detection() {
        let c = [5.0; 64];
        assert!(is_constant(&haar_coefficients(&c), 0.0));
        let mut c2 = c;
        c2[37] += 1e-9;
        assert!(!is_constant(&haar_coefficients(&c2), 0.0));
        assert!(is_constant(&haar_coefficients(&c2), 1e-6));
    }

    /// The D code rounds up, by at most one step of 1/8 of an octave
    /// (12.5 %), is monotonic, and decodes exactly; 0, tiny, huge and NaN
    /// values get their documented codes.
    #[test]
    fn d_codes_round_up_within_an_eighth_of_an_octave() {
        let mut prev = 0u8;
        let mut d = 2f64.powi(ATTR_D_MIN_EXP);
        while d < 8e5 {
            let c = encode_d(d);
            let back = decode_d(c);
            assert!(
                back >= d && back <= d * 1.125 * (1.0 + 1e-15),
                "{d}: {c} -> {back}"
            );
            assert!(c >= prev, "not monotonic at {d}");
            // A code's own value encodes to itself (exact decode).
            assert_eq!(encode_d(back), c, "{d}");
            prev = c;
            d *= 1.013;
        }
        assert_eq!(encode_d(0.0), ATTR_D_ZERO as u8);
        assert_eq!(encode_d(-1.0), ATTR_D_ZERO as u8);
        assert_eq!(decode_d(ATTR_D_ZERO as u8), 0.0);
        assert_eq!(decode_d(ATTR_SCR as u8), 0.0);
        assert_eq!(encode_d(1e-30), ATTR_D_FIRST as u8);
        assert_eq!(encode_d(f64::MIN_POSITIVE / 4.0), ATTR_D_FIRST as u8);
        assert_eq!(decode_d(ATTR_D_FIRST as u8), 2f64.powi(ATTR_D_MIN_EXP));
        assert_eq!(encode_d(1e9), ATTR_D_SATURATED as u8);
        assert_eq!(encode_d(f64::NAN), ATTR_D_SATURATED as u8);
        assert_eq!(encode_d(f64::INFINITY), ATTR_D_SATURATED as u8);
        // Exact powers of two and their eighths sit on the grid.
        assert_eq!(decode_d(encode_d(1.0)), 1.0);
        assert_eq!(decode_d(encode_d(1.125)), 1.125);
        assert_eq!(decode_d(encode_d(1.126)), 1.25);
        assert_eq!(pack_attribute(true, 123.0), ATTR_SCR as u8);
        assert_eq!(unpack_attribute(pack_attribute(false, 1.0)), (false, 1.0));
        assert_eq!(unpack_attribute(pack_attribute(true, 1.0)), (true, 0.0));
    }
}
