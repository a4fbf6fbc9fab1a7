//! How many subintervals the adaptive ray caster cuts a voxel segment
//! into, from the region's attribute byte (`attributes`) and the render's
//! precision: in the paper's mode the RRL of Eqs. (9)-(10) for E_b and the
//! bits ([`rrl_table`], a host-made table) and Eq. (12) ([`subintervals`]);
//! in the per-pixel mode the allocation of the pixel's budget along the ray
//! ([`allocation_weight`], [`allocation_scale`], [`pixel_subintervals`]) and
//! the estimate each segment spends ([`segment_error`]).
//!
//! Pure functions of numbers, apart from the attribute pass: it runs once
//! per transfer function, these at every render. `cpu::adaptive` calls them
//! per segment and `shaders/include/subdivision.glsl` mirrors each one it
//! calls (the RRL table is the host's).

use crate::attributes::decode_d;
use crate::layout::{ATTR_D_SATURATED, ATTR_SCR, MAX_SEGMENT_SUBINTERVALS, SUBINTERVAL_SLACK};

/// Eqs. (9)-(10): the RRL of a region with error measure `d` for error
/// bound `eb` and `bits`-bit levels: the smallest L >= 0 with
/// `D / (24 * 2^L) <= E_b`, or `2^n - 1` if none below it qualifies. The test
/// is done as `D <= 24 * E_b * 2^L` (exact scaling by a power of two).
/// CPU only: the host applies it to every attribute byte ([`rrl_table`]).
pub fn rrl_from_d(d: f64, eb: f64, bits: u32) -> u32 {
    let top = (1u32 << bits) - 1;
    for level in 0..top {
        if d <= 24.0 * eb * (level as f64).exp2() {
            return level;
        }
    }
    top
}

/// Eq. (12): subintervals of a voxel segment of length `t_s` at level
/// `rrl`: `ceil(sqrt(t_s^3 2^RRL))`, at least 1 for a segment of positive
/// length, at most `MAX_SEGMENT_SUBINTERVALS`. `SUBINTERVAL_SLACK` keeps
/// rounding noise on an exact integer from adding a subinterval.
pub fn subintervals(t_s: f64, rrl: u32) -> u32 {
    if t_s <= 0.0 {
        return 0;
    }
    let x = (t_s * t_s * t_s * (rrl as f64).exp2()).sqrt();
    let n = (x - SUBINTERVAL_SLACK as f64).ceil();
    n.clamp(1.0, MAX_SEGMENT_SUBINTERVALS as f64) as u32
}

/// The paper's mode, at render time: the RRL of every attribute byte for
/// error bound `eb` and `bits`-bit levels (Eqs. 9-10 on the byte's D; the
/// saturated byte takes the top level, an (SC)R region level 0), which
/// the host uploads as a table (`Params::render.rrl_table`), so E_b and bits
/// change without rerunning the attribute pass. CPU only: the host makes
/// the table; the shaders' `rrl_of` (`cpu::adaptive::Precision::rrl_of` on
/// the CPU) reads it.
pub fn rrl_table(eb: f64, bits: u32) -> [u8; 256] {
    let top = (1u32 << bits) - 1;
    let mut t = [0u8; 256];
    for (c, r) in t.iter_mut().enumerate() {
        *r = if c as u32 == ATTR_D_SATURATED {
            top
        } else {
            rrl_from_d(decode_d(c as u8), eb, bits)
        } as u8;
    }
    t
}

/// The per-pixel mode's allocation weight of a voxel segment of length
/// `t_s` entered with transmittance `t` in a region with attribute byte
/// `code`: `t_s (t D)^(1/3)` for R(SC), 0 for (SC)R (integrated exactly).
/// The fewest samples for a total error `sum_k T_k t_k h_k^2 D_k / 24 =
/// E_q` take `h_k = c (T_k D_k)^(-1/3)` with `c = sqrt(24 E_q / sum_k t_k
/// (T_k D_k)^(1/3))` (Lagrange). The transmittances ahead are not known
/// before the ray gets there, so the caster sums the weights at full
/// transmittance in a walk ahead of it (an upper bound on what is left) and
/// gives each segment, at its actual transmittance, the share of the budget
/// left that its weight is of the weight left ([`allocation_scale`]). A
/// segment never takes more than the budget left, so the total stays
/// within the budget; and since the weight left never falls below what is
/// actually left, the scale never falls below its value at the ray's start
/// (the sample bound `gpu::passes::raycast::worst_samples_per_ray` rests on that).
pub fn allocation_weight(t_s: f64, t: f64, code: u8) -> f64 {
    if u32::from(code) == ATTR_SCR || t_s <= 0.0 {
        return 0.0;
    }
    t_s * (t * decode_d(code)).cbrt()
}

/// The scale c of the allocation for a budget `budget` left over segments
/// of weight `weight` left (at least the current segment's, `own`):
/// `sqrt(24 budget / weight)`, infinite when no weight is left. With it the
/// segment's error is at most `budget * own / max(weight, own)`.
pub fn allocation_scale(budget: f64, weight: f64, own: f64) -> f64 {
    let w = weight.max(own);
    if w <= 0.0 {
        return f64::INFINITY;
    }
    (24.0 * budget.max(0.0) / w).sqrt()
}

/// The per-pixel mode: subintervals of a voxel segment of length `t_s`
/// entered with transmittance `t` in an R(SC) region of error measure `d`
/// (from its attribute byte `code`), at allocation scale `c`: the fewest
/// `n` with `h = t_s / n <= c (t d)^(-1/3)`, within 1 ..= the segment cap
/// (the cap for a saturated byte or no budget left). The segment's error
/// `t t_s h^2 d / 24` is then at most `c^2 t_s (t d)^(1/3) / 24`, `c^2 /
/// 24` times its weight.
pub fn pixel_subintervals(t_s: f64, t: f64, code: u8, c: f64) -> u32 {
    if t_s <= 0.0 {
        return 0;
    }
    if u32::from(code) == ATTR_D_SATURATED || c.is_nan() || c <= 0.0 {
        return MAX_SEGMENT_SUBINTERVALS;
    }
    let n = (t_s * (t * decode_d(code)).cbrt() / c).ceil();
    n.clamp(1.0, MAX_SEGMENT_SUBINTERVALS as f64) as u32
}

/// The estimated error bound of `n` subintervals on a segment of length
/// `t_s` entered with transmittance `t`, error measure `d`: `t t_s h^2 d /
/// 24` with h = t_s / n (the per-pixel model above, summed over them).
pub fn segment_error(t_s: f64, n: u32, t: f64, d: f64) -> f64 {
    if n == 0 {
        return 0.0;
    }
    let h = t_s / f64::from(n);
    t * t_s * h * h * d / 24.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::{ATTR_D_FIRST, ATTR_D_ZERO};

    #[test]
    fn rrl_follows_eqs_9_and_10() {
        // D / 24 = 8: level L satisfies 8 / 2^L <= E_b < 8 / 2^(L-1).
        let d = 192.0;
        assert_eq!(rrl_from_d(d, 8.0, 3), 0); // Eq. 10 lower clamp: D/24 <= E_b
        assert_eq!(rrl_from_d(d, 100.0, 3), 0);
        assert_eq!(rrl_from_d(d, 4.0, 3), 1); // 8/2 <= 4 < 8
        assert_eq!(rrl_from_d(d, 5.0, 3), 1);
        assert_eq!(rrl_from_d(d, 3.99, 3), 2); // 2 <= 3.99 < 4
        assert_eq!(rrl_from_d(d, 2.0, 3), 2);
        assert_eq!(rrl_from_d(d, 1.0, 3), 3);
        assert_eq!(rrl_from_d(d, 0.125, 3), 6); // 8/64 <= 0.125: L = 6 = 2^3 - 2
        assert_eq!(rrl_from_d(d, 0.1, 3), 7); // Eq. 10 upper clamp
        assert_eq!(rrl_from_d(d, 0.0625, 3), 7); // 8/128: beyond the top, clamped
        assert_eq!(rrl_from_d(d, 0.5, 1), 1); // n = 1: levels 0, 1 only
        assert_eq!(rrl_from_d(d, 0.0, 7), 127); // E_b = 0: top wherever D > 0
        assert_eq!(rrl_from_d(1e-300, 0.0, 2), 3);
        assert_eq!(rrl_from_d(0.0, 0.0, 3), 0); // D = 0 satisfies D <= 0
    }

    #[test]
    fn subintervals_follow_eq_12() {
        assert_eq!(subintervals(1.0, 0), 1);
        assert_eq!(subintervals(1.0, 2), 2);
        assert_eq!(subintervals(1.0, 3), 3); // sqrt(8) = 2.83
        assert_eq!(subintervals(1.0, 7), 12); // sqrt(128) = 11.3
        assert_eq!(subintervals(0.5, 7), 4); // sqrt(16) = 4 exactly
        assert_eq!(subintervals(1.0 + 1e-7, 0), 1); // float noise does not double
        assert_eq!(subintervals(3f64.sqrt(), 7), 26);
        assert_eq!(subintervals(0.0, 7), 0);
        assert_eq!(subintervals(1e-6, 0), 1);
        assert_eq!(subintervals(1.7, 127), MAX_SEGMENT_SUBINTERVALS);
        // Inequality (11) holds for the count chosen: t_s h^2 <= 2^-RRL.
        for rrl in 0..8 {
            for t in [0.1, 0.37, 0.8, 1.0, 1.3, 1.7] {
                let n = subintervals(t, rrl) as f64;
                let h = t / n;
                assert!(
                    // SUBINTERVAL_SLACK lets the bound be exceeded by 1/(1 - 0.001)^2 < 1.0021.
                    t * h * h <= (-(rrl as f64)).exp2() * 1.0021,
                    "t={t} rrl={rrl} n={n}"
                );
            }
        }
    }

    /// The RRL table is Eqs. (9)-(10) on each byte's D; E_b = 0 puts every
    /// region with D > 0 at the top level and keeps D = 0 and (SC)R at 0.
    #[test]
    fn rrl_table_applies_eqs_9_10_to_the_stored_d() {
        for (eb, bits) in [(0.0, 3), (1.0, 3), (10.0, 1), (0.5, 7)] {
            let t = rrl_table(eb, bits);
            let top = (1u32 << bits) - 1;
            for c in 0..=255u8 {
                let expect = if u32::from(c) == ATTR_D_SATURATED {
                    top
                } else {
                    rrl_from_d(decode_d(c), eb, bits)
                };
                assert_eq!(
                    u32::from(t[c as usize]),
                    expect,
                    "eb {eb} bits {bits} code {c}"
                );
            }
        }
        let zero = rrl_table(0.0, 3);
        assert_eq!(zero[ATTR_SCR as usize], 0);
        assert_eq!(zero[ATTR_D_ZERO as usize], 0);
        assert!(zero[ATTR_D_FIRST as usize..].iter().all(|&l| l == 7));
    }

    /// The per-pixel subdivision spends at most its allotment: the
    /// segment's estimated error is at most c^2 / 24 times its weight
    /// (below the cap), and one subinterval fewer would exceed the target
    /// length.
    #[test]
    fn pixel_subintervals_meet_their_allotment_with_the_fewest() {
        for code in [ATTR_D_FIRST as u8, 40, 100, 160, 200, 254] {
            for t_s in [0.01, 0.3, 1.0, 1.7] {
                for t in [1.0, 0.5, 1e-3] {
                    for c in [0.05, 0.3, 1.0, 4.0] {
                        let n = pixel_subintervals(t_s, t, code, c);
                        let d = decode_d(code);
                        let est = segment_error(t_s, n, t, d);
                        let w = allocation_weight(t_s, t, code);
                        if n < MAX_SEGMENT_SUBINTERVALS {
                            assert!(
                                est <= c * c * w / 24.0 * (1.0 + 1e-12),
                                "{code} {t_s} {t} {c}: {n}"
                            );
                            let target = c / (t * d).cbrt();
                            assert!(t_s / f64::from(n) <= target * (1.0 + 1e-12));
                            if n > 1 {
                                assert!(t_s / f64::from(n - 1) > target, "{n} is not the fewest");
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(pixel_subintervals(1.0, 1.0, ATTR_D_ZERO as u8, 0.01), 1);
        assert_eq!(
            pixel_subintervals(1.0, 1.0, ATTR_D_SATURATED as u8, 0.01),
            MAX_SEGMENT_SUBINTERVALS
        );
        assert_eq!(
            pixel_subintervals(1.0, 1.0, 100, 0.0),
            MAX_SEGMENT_SUBINTERVALS
        );
        assert_eq!(pixel_subintervals(0.0, 1.0, 100, 0.01), 0);
        assert_eq!(allocation_weight(1.0, 1.0, ATTR_SCR as u8), 0.0);
        assert_eq!(allocation_scale(1.0, 0.0, 0.0), f64::INFINITY);
        assert_eq!(allocation_scale(-1.0, 2.0, 1.0), 0.0);
        assert!((allocation_scale(3.0, 2.0, 8.0) - 3.0).abs() < 1e-12);
    }
}
