//! The volume rendering integral every method approximates, its closed
//! form on a constant block, and the pixel value it gives.
//!
//! I(t_a, t_b) = int tau(t) exp(-int_{t_a}^t sigma(s) ds) dt   (Sano et al., §2.1)
//!
//! is approximated by the open composite midpoint rule: the interval is cut
//! into subintervals, and on a subinterval tau and sigma are held at their
//! midpoint values and the piece is integrated exactly for those constants
//! ([`crate::composite`], the one formula every caster composites with).
//! Holding tau and sigma at the midpoint makes the quadrature second order
//! (the paper's Eq. (1)); integrating the constant piece exactly makes a block
//! of constant tau and sigma come out exact for any step ([`constant_integral`]
//! is that exact value). The pixel value is I on the 0..255 scale (black
//! background).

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
