//! The one compositing formula every caster uses, front to back ("over"),
//! and the early ray termination threshold it is tested against. Mirrored by
//! `shaders/include/composite.glsl`.
//!
//! A subinterval of length `h` whose midpoint has `tau` and `sigma` is
//! integrated exactly for those constants (the midpoint rule of
//! [`crate::integral`]) and composited:
//!
//! ```text
//! I += T * tau * (1 - exp(-sigma h)) / sigma      (= T * tau * h when sigma = 0)
//! T *= exp(-sigma h)
//! ```
//!
//! In f32 the shaders evaluate (1 - e^-x)/x by a Taylor series below
//! `SERIES_THRESHOLD` because GLSL has no expm1; here f64 `exp_m1` is exact
//! to rounding.

/// Running front-to-back state of one ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accum {
    /// Accumulated intensity I (0..255 scale).
    pub intensity: f64,
    /// Transmittance T = exp(-optical depth so far).
    pub transmittance: f64,
}

impl Default for Accum {
    fn default() -> Self {
        Accum {
            intensity: 0.0,
            transmittance: 1.0,
        }
    }
}

/// Composite one subinterval of length `h` whose midpoint has `tau`,
/// `sigma`; returns its emission weight `(1 - e^{-sigma h}) / sigma`
/// (the a posteriori estimate's `Taken::w` reuses it).
pub fn composite_subinterval(acc: &mut Accum, tau: f64, sigma: f64, h: f64) -> f64 {
    let x = sigma * h;
    // (1 - e^-x) / sigma, written through expm1 so small x keeps its digits.
    let weight = if x > 0.0 { -(-x).exp_m1() / sigma } else { h };
    acc.intensity += acc.transmittance * tau * weight;
    acc.transmittance *= (-x).exp();
    weight
}

/// Where the transmittance reaches 1/2 (accumulated opacity first passes
/// 1/2: the pixel's depth) inside a subinterval starting at `t_a` with
/// transmittance `t_before` and extinction `sigma`, given that it does
/// there (`t_before > 1/2 >= ` the transmittance after it; then `sigma > 0`):
/// `t_before e^{-sigma (t - t_a)} = 1/2`. The compositing holds sigma
/// constant over the subinterval, so this is exact for it.
pub fn half_opacity_depth(t_a: f64, t_before: f64, sigma: f64) -> f64 {
    t_a + (2.0 * t_before).ln() / sigma
}

/// True when a subinterval took the transmittance from `before` above 1/2
/// to `after` at or below it.
pub fn crosses_half(before: f64, after: f64) -> bool {
    before > 0.5 && after <= 0.5
}

/// The transmittance at or below which a ray stops early, for a residual
/// (gray levels) and largest emission: `residual / shade_max`; 0 (stop
/// only when nothing gets through) for no residual, and infinite (stop at
/// once) when nothing can emit. The casters compare with this one number
/// rather than each forming `t * shade_max` (two such products in one
/// shader may round differently once the compiler fuses one into a
/// multiply-add, and then a ray can skip samples without stopping).
pub fn ert_transmittance(residual: f64, shade_max: f64) -> f64 {
    if residual <= 0.0 {
        0.0
    } else if shade_max <= 0.0 {
        f64::INFINITY
    } else {
        residual / shade_max
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integral::constant_integral;

    #[test]
    fn constant_block_is_exact_for_any_subdivision() {
        let (tau, sigma, len) = (37.0, 0.35, 11.3);
        let exact = constant_integral(tau, sigma, len);
        for n in [1usize, 2, 7, 100, 1000] {
            let mut a = Accum::default();
            for _ in 0..n {
                composite_subinterval(&mut a, tau, sigma, len / n as f64);
            }
            assert!(((a.intensity - exact) / exact).abs() < 1e-12, "n={n}");
            assert!((a.transmittance - (-sigma * len).exp()).abs() < 1e-14);
        }
    }

    #[test]
    fn transparent_medium_sums_emission() {
        let mut a = Accum::default();
        composite_subinterval(&mut a, 2.0, 0.0, 3.0);
        assert_eq!(a.intensity, 6.0);
        assert_eq!(a.transmittance, 1.0);
    }

    #[test]
    fn midpoint_rule_is_second_order() {
        // tau(t) = a + b t, sigma constant: I = int (a + b t) e^{-s t} dt on [0, L]
        // = a (1 - e^{-sL})/s + b (1 - e^{-sL}(1 + sL)) / s^2.
        let (a0, b, s, l): (f64, f64, f64, f64) = (10.0, 3.0, 0.4, 5.0);
        let e = (-s * l).exp();
        let exact = a0 * (1.0 - e) / s + b * (1.0 - e * (1.0 + s * l)) / (s * s);
        let err = |n: usize| {
            let h = l / n as f64;
            let mut acc = Accum::default();
            for i in 0..n {
                let m = (i as f64 + 0.5) * h;
                composite_subinterval(&mut acc, a0 + b * m, s, h);
            }
            (acc.intensity - exact).abs()
        };
        for n in [4usize, 8, 16, 32] {
            let ratio = err(n) / err(2 * n);
            assert!((ratio - 4.0).abs() < 0.1, "n={n}: error ratio {ratio}");
        }
    }
}
