//! The a posteriori error estimate of one ray, from the samples the ray
//! already takes. Mirrored by `shaders/include/estimate.glsl`.
//!
//! The a priori bound (`attributes::pixel_error_measure`, one byte per
//! region) sums per-subinterval bounds in absolute value with
//! direction-free derivative norms. A ray knows more: its own samples,
//! along its own direction, with their signs. Through every three
//! consecutive samples of a run (a chain of samples with no skipped region
//! between them) passes one quadratic per quantity; its derivatives at a
//! sample's midpoint go into the leading-order local errors of the
//! compositing (docs/design.md, "Error model"):
//!
//! ```text
//! e_k = T_k (h_k^3/24) (tau'' - 2 sigma tau' + 2 tau sigma')   intensity added
//! d_k = -(h_k^3/24) sigma''                                      relative error of T after it
//! ```
//!
//! A relative transmittance error `d_k` scales everything composited
//! behind subinterval k, `I_N - I_k` (the final intensity less what was
//! accumulated up to and including k), so to leading order the ray's
//! error (exact minus composited) is
//!
//! ```text
//! E = sum_k e_k + sum_k d_k (I_N - I_k) = sum_k e_k + I_N sum_k d_k - sum_k d_k I_k,
//! ```
//!
//! three running sums, signed, so errors of opposite sign across a shell's
//! profile cancel as they do in the image. A run of one or two samples
//! gives no quadratic; its subintervals keep their a priori bounds
//! (`unseen`), as does what a sample cannot see at all (the termination's
//! residual and the (SC)R quantisation, which the caster adds itself).

/// One subinterval as the estimate keeps it: its midpoint's ray parameter
/// `m`, its length `h`, its midpoint values, its emission weight `w` (as
/// `composite_subinterval` returned it: the caster computes it once), the
/// transmittance it was entered with, the intensity after it, and its a
/// priori bound (used if its run turns out too short for a quadratic).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Taken {
    pub m: f64,
    pub h: f64,
    pub tau: f64,
    pub sigma: f64,
    pub w: f64,
    pub t_in: f64,
    pub i_out: f64,
    pub prior: f64,
}

/// The running estimate of one ray (one colour component).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Estimate {
    /// The two samples before the newest, oldest first.
    pub s0: Taken,
    pub s1: Taken,
    /// Samples in the current run (counted up to 3).
    pub run: u32,
    /// `sum_k e_k` over the subintervals judged so far.
    pub local: f64,
    /// `sum_k d_k`.
    pub rel: f64,
    /// `sum_k d_k I_k`.
    pub rel_i: f64,
    /// The newest sample's terms (e, d, d I) from the last quadratic,
    /// added when its run ends.
    pub pending: [f64; 3],
    /// A priori bounds of the subintervals no quadratic judged.
    pub unseen: f64,
    /// The estimate's doubt: where two quadratics judge a subinterval,
    /// the magnitude of their difference, in the same three sums.
    pub doubt: f64,
    pub doubt_rel: f64,
    pub doubt_rel_i: f64,
}

/// The three terms (e_k, d_k, d_k I_k) of subinterval `s` from the first
/// and second derivatives `(tau', tau'', sigma', sigma'')` at its midpoint.
pub fn local_terms(s: &Taken, d: [f64; 4]) -> [f64; 3] {
    let [t1, t2, s1, s2] = d;
    let k = s.h * s.h * s.h / 24.0;
    let e = s.t_in * k * (t2 - 2.0 * s.sigma * t1 + 2.0 * s.tau * s1 - s.tau * s2 * s.w);
    let rel = -k * s2;
    [e, rel, rel * s.i_out]
}

/// The first derivative at `x` and the (constant) second derivative of the
/// quadratic through `(x0, f0), (x1, f1), (x2, f2)` (Newton's divided
/// differences; exact for quadratics, any spacing).
pub fn quadratic_derivatives(x: [f64; 3], f: [f64; 3], at: f64) -> (f64, f64) {
    let f01 = (f[1] - f[0]) / (x[1] - x[0]);
    let f12 = (f[2] - f[1]) / (x[2] - x[1]);
    let f012 = (f12 - f01) / (x[2] - x[0]);
    (f01 + f012 * (2.0 * at - x[0] - x[1]), 2.0 * f012)
}

impl Estimate {
    /// Adds the next subinterval of the ray, in order.
    pub fn push(&mut self, s: Taken) {
        if self.run >= 2 {
            let x = [self.s0.m, self.s1.m, s.m];
            let tau = [self.s0.tau, self.s1.tau, s.tau];
            let sigma = [self.s0.sigma, self.s1.sigma, s.sigma];
            let at = |p: &Taken| {
                let (t1, t2) = quadratic_derivatives(x, tau, p.m);
                let (s1, s2) = quadratic_derivatives(x, sigma, p.m);
                local_terms(p, [t1, t2, s1, s2])
            };
            if self.run == 2 {
                // The run's first subinterval: this quadratic is the only
                // one through it.
                self.add(at(&self.s0));
            }
            let now = at(&self.s1);
            if self.run >= 3 {
                // The previous quadratic's terms for the same subinterval:
                // where the samples resolve the field the two agree to
                // O(h); where they do not, their difference is of the
                // terms' own size, and counts as the estimate's doubt.
                let before = self.pending;
                self.doubt += (now[0] - before[0]).abs();
                self.doubt_rel += (now[1] - before[1]).abs();
                self.doubt_rel_i += (now[1] - before[1]).abs() * self.s1.i_out;
            }
            self.add(now);
            self.pending = at(&s);
        }
        self.s0 = self.s1;
        self.s1 = s;
        self.run = (self.run + 1).min(3);
    }

    fn add(&mut self, t: [f64; 3]) {
        self.local += t[0];
        self.rel += t[1];
        self.rel_i += t[2];
    }

    /// Ends the current run (a skipped region follows, or the ray ends):
    /// its last subinterval takes the last quadratic's terms; a run too
    /// short for one keeps its subintervals' a priori bounds.
    pub fn end_run(&mut self) {
        match self.run {
            0 => {}
            1 => self.unseen += self.s1.prior,
            2 => self.unseen += self.s0.prior + self.s1.prior,
            _ => self.add(self.pending),
        }
        self.run = 0;
    }

    /// The ray's signed estimate (exact minus composited, gray levels) for
    /// its final intensity `i_final`, once its last run has ended.
    pub fn signed(&self, i_final: f64) -> f64 {
        self.local + i_final * self.rel - self.rel_i
    }

    /// The doubt for the final intensity `i_final`: `sum |de| + sum |dd|
    /// (I_N - I_k)`, at least 0.
    pub fn doubt(&self, i_final: f64) -> f64 {
        (self.doubt + i_final * self.doubt_rel - self.doubt_rel_i).max(0.0)
    }
}

/// The pixels (row-major indices) a refined render's second pass renders
/// again at the budget: those whose estimate from the first pass exceeds
/// it. CPU only: both backends read their first pass's estimates back and
/// call this.
pub fn refine_list(estimates: &[f32], budget: f64) -> Vec<u32> {
    (0u32..)
        .zip(estimates)
        .filter(|(_, &v)| f64::from(v) > budget)
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A closed form for the signed estimate and its doubt: tau = m^3 with
    /// sigma = 0, n equal subintervals of length h from a. The midpoint
    /// rule's error on a cubic is exactly k tau''(m) = 6 m h^3 / 24 per
    /// subinterval. Each interior subinterval is judged by the quadratic
    /// through it and its neighbours (tau'' = 2 f[m-h, m, m+h] = 6 m,
    /// exact) and, before, by the one ending at it (6 m - 6 h): their
    /// difference is 6 h k = h^4 / 4, once for each of the n - 3 samples
    /// after the third. The run's first and last subintervals take the
    /// first and last quadratic's terms, off by +6 h k and -6 h k, which
    /// cancel: the signed estimate is the exact error, and the doubt
    /// (n - 3) h^4 / 4, by hand.
    #[test]
    fn cubic_estimate_is_exact_and_its_doubt_is_h4_over_4_per_sample() {
        let (a, h, n) = (1.0f64, 0.25f64, 9usize);
        let mut e = Estimate::default();
        let mut acc = crate::composite::Accum::default();
        for j in 0..n {
            let m = a + (j as f64 + 0.5) * h;
            let before = acc.transmittance;
            let w = crate::composite::composite_subinterval(&mut acc, m * m * m, 0.0, h);
            e.push(Taken {
                m,
                h,
                tau: m * m * m,
                sigma: 0.0,
                w,
                t_in: before,
                i_out: acc.intensity,
                prior: 0.0,
            });
        }
        e.end_run();
        let b = a + n as f64 * h;
        let exact = (b.powi(4) - a.powi(4)) / 4.0;
        let error = exact - acc.intensity;
        assert!((e.signed(acc.intensity) - error).abs() < 1e-12);
        let doubt = (n - 3) as f64 * h.powi(4) / 4.0;
        assert!(
            (e.doubt(acc.intensity) - doubt).abs() < 1e-12,
            "{}",
            e.doubt(acc.intensity)
        );
        assert_eq!(e.unseen, 0.0);
    }

    #[test]
    fn quadratic_derivatives_are_exact_on_quadratics() {
        let f = |x: f64| 3.0 - 2.0 * x + 0.75 * x * x;
        let x = [0.1, 0.35, 1.2];
        for at in [0.1, 0.35, 1.2, 0.6] {
            let (d1, d2) = quadratic_derivatives(x, x.map(f), at);
            assert!((d1 - (-2.0 + 1.5 * at)).abs() < 1e-12, "{at}: {d1}");
            assert!((d2 - 1.5).abs() < 1e-12);
        }
    }

    #[test]
    fn short_runs_keep_their_priors_and_constants_estimate_zero() {
        let mut e = Estimate::default();
        let s = |m: f64| Taken {
            m,
            h: 0.5,
            tau: 4.0,
            sigma: 0.2,
            w: crate::composite::composite_subinterval(&mut Default::default(), 4.0, 0.2, 0.5),
            t_in: 1.0,
            i_out: m,
            prior: 0.01,
        };
        e.push(s(0.25));
        e.push(s(0.75));
        e.end_run();
        assert_eq!(e.unseen, 0.02);
        e.push(s(5.25));
        e.end_run();
        assert_eq!(e.unseen, 0.03);
        for k in 0..5 {
            e.push(s(8.25 + 0.5 * k as f64));
        }
        e.end_run();
        assert_eq!(e.unseen, 0.03);
        assert_eq!(e.signed(10.0), 0.0);
    }
}
