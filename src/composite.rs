//! The volume rendering integral and the one compositing formula every
//! method uses.
//!
//! I(t_a, t_b) = int tau(t) exp(-int_{t_a}^t sigma(s) ds) dt   (Sano et al., §2.1)
//!
//! is approximated by the open composite midpoint rule: the interval is cut
//! into subintervals, and on a subinterval of length `h` tau and sigma are
//! held at their midpoint values. The subinterval is then integrated exactly
//! for those constants and composited front to back ("over"):
//!
//! ```text
//! I += T * tau * (1 - exp(-sigma h)) / sigma      (= T * tau * h when sigma = 0)
//! T *= exp(-sigma h)
//! ```
//!
//! Holding tau and sigma at the midpoint makes the quadrature second order
//! (the paper's Eq. (1)); integrating the constant piece exactly makes a block
//! of constant tau and sigma come out exact for any step. The pixel value is I
//! on the 0..255 scale (black background). `shaders/include/composite.glsl`
//! mirrors `composite_subinterval`; in f32 it evaluates
//! (1 - e^-x)/x by a Taylor series below `SERIES_THRESHOLD` because GLSL has no
//! expm1; here f64 `exp_m1` is exact to rounding.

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

/// Composite one subinterval of length `h` whose midpoint has `tau`, `sigma`.
pub fn composite_subinterval(acc: &mut Accum, tau: f64, sigma: f64, h: f64) {
    let x = sigma * h;
    // (1 - e^-x) / sigma, written through expm1 so small x keeps its digits.
    let weight = if x > 0.0 { -(-x).exp_m1() / sigma } else { h };
    acc.intensity += acc.transmittance * tau * weight;
    acc.transmittance *= (-x).exp();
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

/// Closed form of the integral along a chord of length `len` through
/// constant `tau`, `sigma`: tau (1 - e^{-sigma len}) / sigma. CPU only: a
/// closed-form reference for the tests.
pub fn constant_integral(tau: f64, sigma: f64, len: f64) -> f64 {
    if sigma == 0.0 {
        tau * len
    } else {
        -tau * (-sigma * len).exp_m1() / sigma
    }
}

/// Pixel value on the 8-bit scale: round(clamp(I, 0, 255)). CPU only: the
/// host converts the float image.
pub fn to_u8(intensity: f64) -> u8 {
    intensity.clamp(0.0, 255.0).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;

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
