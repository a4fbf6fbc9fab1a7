//! The error models against closed forms, with no shader involved: along a
//! ray, tau and sigma are polynomials or exponentials whose derivatives are
//! known exactly, the volume rendering integral is computed in f64 to near
//! machine precision (nested composite Gauss-Legendre), and the errors of
//! the quadratures are compared with what the models predict.
//!
//! - precast's compositing (`composite::composite_subinterval`: tau and
//!   sigma held at the midpoint, that piece integrated exactly) has local
//!   error `(h^3/24)(tau'' - 2 sigma tau' + 2 tau sigma')` in intensity and
//!   `-(h^3/24) sigma''` in relative transmittance (derivation in
//!   docs/design.md, "Error model");
//! - the idealised midpoint rule `h f(m)` has the error of Eq. (2),
//!   `(h^3/24) f''` with `f'' = tau'' - 2 tau' sigma + tau (sigma^2 - sigma')`,
//!   which pins Eq. (6)'s D so that a factor wrong the same way in Rust and
//!   GLSL cannot pass;
//! - Eq. (6) is not a bound for the compositing precast uses, and the
//!   per-pixel bound (`attributes::pixel_error_measure` times the
//!   transmittance, summed along the ray) is, in the asymptotic regime.

use precast::composite::{composite_subinterval, Accum};

/// A field along the ray: value and first two derivatives at x.
trait Field {
    fn at(&self, x: f64) -> [f64; 3];
}

/// c0 + c1 x + c2 x^2 + c3 x^3.
#[derive(Clone, Copy, Debug)]
struct Poly([f64; 4]);

impl Field for Poly {
    fn at(&self, x: f64) -> [f64; 3] {
        let [a, b, c, d] = self.0;
        [
            a + x * (b + x * (c + x * d)),
            b + x * (2.0 * c + 3.0 * d * x),
            2.0 * c + 6.0 * d * x,
        ]
    }
}

/// a e^{b x}.
#[derive(Clone, Copy, Debug)]
struct Exp(f64, f64);

impl Field for Exp {
    fn at(&self, x: f64) -> [f64; 3] {
        let v = self.0 * (self.1 * x).exp();
        [v, self.1 * v, self.1 * self.1 * v]
    }
}

/// 16-point Gauss-Legendre nodes and weights on [-1, 1] (Abramowitz &
/// Stegun 25.4.30): exact for polynomials of degree 31.
const GL: [(f64, f64); 8] = [
    (0.095_012_509_837_637_44, 0.189_450_610_455_068_5),
    (0.281_603_550_779_258_9, 0.182_603_415_044_923_6),
    (0.458_016_777_657_227_4, 0.169_156_519_395_002_5),
    (0.617_876_244_402_643_7, 0.149_595_988_816_576_7),
    (0.755_404_408_355_003, 0.124_628_971_255_533_9),
    (0.865_631_202_387_831_7, 0.095_158_511_682_492_78),
    (0.944_575_023_073_232_6, 0.062_253_523_938_647_89),
    (0.989_400_934_991_649_9, 0.027_152_459_411_754_09),
];

/// Integral of `f` over [a, b] by 16-point Gauss-Legendre on `panels` equal
/// panels (exact for degree 31 per panel: checked by `quadrature_is_exact`).
fn integrate(f: &dyn Fn(f64) -> f64, a: f64, b: f64, panels: usize) -> f64 {
    let w = (b - a) / panels as f64;
    (0..panels)
        .map(|k| {
            let (c, r) = (a + (k as f64 + 0.5) * w, 0.5 * w);
            GL.iter()
                .map(|&(x, wt)| wt * (f(c - r * x) + f(c + r * x)))
                .sum::<f64>()
                * r
        })
        .sum()
}

/// The exact integral over [a, b] (entered with transmittance 1): the
/// intensity `int tau e^{-int_a^s sigma}` and the transmittance left.
fn exact(tau: &dyn Field, sigma: &dyn Field, a: f64, b: f64) -> (f64, f64) {
    let depth = |s: f64| integrate(&|u| sigma.at(u)[0], a, s, 4);
    let i = integrate(&|s| tau.at(s)[0] * (-depth(s)).exp(), a, b, 16);
    (i, (-depth(b)).exp())
}

/// precast's compositing of [a, b] with `n` equal subintervals: intensity,
/// transmittance, and the per-pixel model's bound summed over them (the
/// transmittance at each subinterval's entry times (h^3/24)(|tau''| + 2
/// |tau sigma' - sigma tau'| + s_max |sigma''|) at its midpoint).
fn composite(
    tau: &dyn Field,
    sigma: &dyn Field,
    a: f64,
    b: f64,
    n: usize,
    s_max: f64,
) -> (f64, f64, f64) {
    let h = (b - a) / n as f64;
    let mut acc = Accum::default();
    let mut bound = 0.0;
    for k in 0..n {
        let m = a + (k as f64 + 0.5) * h;
        let ([t, t1, t2], [s, s1, s2]) = (tau.at(m), sigma.at(m));
        bound += acc.transmittance * h.powi(3) / 24.0
            * (t2.abs() + 2.0 * (t * s1 - s * t1).abs() + s_max * s2.abs());
        composite_subinterval(&mut acc, t, s, h);
    }
    (acc.intensity, acc.transmittance, bound)
}

/// The predicted leading-order local errors on [-h/2, h/2] (midpoint 0):
/// (compositing, transmittance, idealised midpoint rule).
fn predicted(tau: &dyn Field, sigma: &dyn Field, h: f64) -> (f64, f64, f64) {
    let ([t, t1, t2], [s, s1, s2]) = (tau.at(0.0), sigma.at(0.0));
    let k = h.powi(3) / 24.0;
    (
        k * (t2 - 2.0 * s * t1 + 2.0 * t * s1),
        -k * s2 * (-s * h).exp(),
        k * (t2 - 2.0 * t1 * s + t * (s * s - s1)),
    )
}

/// A deterministic generator of test fields (SplitMix64).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
}

/// A random (tau, sigma) pair around x = 0: polynomials of the scale of a
/// shaded iso surface (tau up to a few hundred gray levels per unit length,
/// sigma up to about 1 per unit length) or exponentials, sigma >= 0 on
/// [-1, 1].
fn random_pair(rng: &mut Rng) -> (Box<dyn Field>, Box<dyn Field>) {
    if rng.next() < 0.5 {
        let tau = Poly([
            rng.range(0.0, 200.0),
            rng.range(-150.0, 150.0),
            rng.range(-150.0, 150.0),
            rng.range(-50.0, 50.0),
        ]);
        let s0 = rng.range(0.05, 1.0);
        let sigma = Poly([
            s0,
            rng.range(-0.5, 0.5) * s0,
            rng.range(-0.4, 0.4) * s0,
            0.0,
        ]);
        (Box::new(tau), Box::new(sigma))
    } else {
        let tau = Exp(rng.range(10.0, 200.0), rng.range(-2.0, 2.0));
        let sigma = Exp(rng.range(0.05, 1.0), rng.range(-1.5, 1.5));
        (Box::new(tau), Box::new(sigma))
    }
}

/// The three local errors of one subinterval of length h centred on 0:
/// (compositing, transmittance, idealised midpoint rule), actual.
fn local_errors(tau: &dyn Field, sigma: &dyn Field, h: f64) -> [f64; 3] {
    let (i_exact, t_exact) = exact(tau, sigma, -h / 2.0, h / 2.0);
    let (t0, s0) = (tau.at(0.0)[0], sigma.at(0.0)[0]);
    // precast's scheme on one subinterval.
    let i_scheme = t0 * -(-s0 * h).exp_m1() / s0;
    let t_scheme = (-s0 * h).exp();
    // The idealised midpoint rule h f(m), f = tau e^{-depth from entry}.
    let depth_mid = integrate(&|u| sigma.at(u)[0], -h / 2.0, 0.0, 4);
    let i_mid = h * t0 * (-depth_mid).exp();
    [i_exact - i_scheme, t_exact - t_scheme, i_exact - i_mid]
}

/// Guards the derivation: on every member of a random family, the local
/// errors of the compositing, of the transmittance and of the idealised
/// midpoint rule minus their predicted leading terms are of higher order:
/// halving h divides the intensity residuals by about 16 (h^4; more than 12
/// is asked), where a wrong coefficient in a prediction would leave an h^3
/// residual, divided by 8 (residuals at rounding level are not judged); the
/// transmittance error, one term, is within 0.1 % of its prediction.
#[test]
fn local_errors_approach_their_leading_terms() {
    let mut rng = Rng(7);
    // Small enough for h |tau'/tau| and h sigma to be below 0.1 on the
    // family (at 1/32 some members are still pre-asymptotic: 9.9x).
    let h = 1.0 / 128.0;
    let (mut checked, mut noise, mut trans) = (0, 0, 0);
    for _ in 0..300 {
        let (tau, sigma) = random_pair(&mut rng);
        let (tau, sigma) = (tau.as_ref(), sigma.as_ref());
        let coarse = local_errors(tau, sigma, h);
        let fine = local_errors(tau, sigma, h / 2.0);
        let (c0, c1, c2) = predicted(tau, sigma, h);
        let (f0, _, f2) = predicted(tau, sigma, h / 2.0);
        let scale = tau.at(0.0)[0].abs().max(1.0) * h;
        // The transmittance error is one term: its ratio to the prediction.
        let s2 = sigma.at(0.0)[2];
        if s2.abs() > 1e-6 {
            let ratio = coarse[1] / c1;
            assert!(
                (ratio - 1.0).abs() < 1e-3,
                "transmittance error {:e} vs predicted {c1:e}",
                coarse[1]
            );
            trans += 1;
        }
        for (k, ((ac, pc), (af, pf))) in [(coarse[0], c0), (coarse[2], c2)]
            .into_iter()
            .zip([(fine[0], f0), (fine[2], f2)])
            .enumerate()
        {
            let (rc, rf) = (ac - pc, af - pf);
            if rc.abs() < 1e-11 * scale {
                noise += 1;
                continue;
            }
            checked += 1;
            let shrink = rc.abs() / rf.abs();
            assert!(
                shrink > 12.0,
                "error {k}: residual shrinks {shrink}x when h halves (actual {ac:e}, predicted \
                 {pc:e}) for tau {:?} sigma {:?}",
                tau.at(0.0),
                sigma.at(0.0)
            );
        }
    }
    assert!(trans > 280, "{trans} transmittance errors checked");
    assert!(
        checked > 550 && noise < 50,
        "{checked} checked, {noise} at rounding level"
    );
}

/// Guards the claim the per-pixel mode rests on, in a closed-form case:
/// with tau = 100, sigma = 0.05 + 0.1 t over one unit segment, Eq. (6)'s
/// bound (the idealised rule's) is 0.46 gray levels where the compositing
/// precast does errs by 0.80 (1.74x), so Eq. (6) is no bound for it; the
/// compositing's own leading term is within 5 % of the error there (at
/// h = 1, outside the asymptotic regime), and its bound holds once the
/// segment is cut in four.
#[test]
fn eq6_does_not_bound_the_compositing_and_the_pixel_model_does() {
    // The segment [0, 1] in coordinates centred on its midpoint.
    let tau = Poly([100.0, 0.0, 0.0, 0.0]);
    let sigma = Poly([0.1, 0.1, 0.0, 0.0]);
    let (i_exact, _) = exact(&tau, &sigma, -0.5, 0.5);
    let (i_scheme, _, bound1) = composite(&tau, &sigma, -0.5, 0.5, 1, 0.0);
    let actual = (i_exact - i_scheme).abs();
    let (p_comp, _, p_mid) = predicted(&tau, &sigma, 1.0);
    // Eq. (6)'s bound with t_s = h = 1: |tau| (sigma^2 + |sigma'|) / 24,
    // which bounds the idealised rule's signed leading term.
    let eq6 = 100.0 * (0.1 * 0.1 + 0.1) / 24.0;
    assert!(p_mid.abs() <= eq6 * (1.0 + 1e-12));
    let over = actual / eq6;
    assert!(
        (1.6..1.9).contains(&over),
        "the compositing's error is {over} x Eq. 6's bound"
    );
    assert!(
        ((actual - p_comp) / actual).abs() < 0.05,
        "{actual} vs {p_comp}"
    );
    assert!((bound1 - p_comp).abs() < 1e-12);
    for n in [4, 8, 16] {
        let (i, _, bound) = composite(&tau, &sigma, -0.5, 0.5, n, 0.0);
        assert!(
            (i_exact - i).abs() <= bound,
            "{n} subintervals: error {} > bound {bound}",
            (i_exact - i).abs()
        );
    }
}

/// Guards the bound's use: along whole rays through random smooth fields
/// (tau = S(s) sigma(s) with a shade 0 <= S <= S_max, as classification and
/// shading give), precast's compositing with n equal subintervals stays
/// within the per-pixel bound summed along the ray (each subinterval's
/// entry transmittance times its local bound, the transmittance term
/// counted with S_max) once the subintervals are short (n >= 32 on rays of
/// length 4: h sigma <= 0.15). Along a whole ray the bound is looser than
/// on one subinterval (measured: median 4.8x, 90 % 19x; printed): it adds
/// the absolute values of errors whose signs differ between subintervals,
/// where the actual errors cancel, and counts the transmittance error
/// against S_max where the radiance behind is smaller. It is checked to
/// be not vacuous: some ray comes within 1.5x of it.
#[test]
fn the_pixel_bound_holds_along_whole_rays_and_is_tight() {
    #[derive(Debug)]
    struct Shaded<'a>(&'a Poly, &'a Exp);
    impl Field for Shaded<'_> {
        fn at(&self, x: f64) -> [f64; 3] {
            // tau = S sigma with S a polynomial shade and sigma exponential.
            let (s, g) = (self.0.at(x), self.1.at(x));
            [
                s[0] * g[0],
                s[1] * g[0] + s[0] * g[1],
                s[2] * g[0] + 2.0 * s[1] * g[1] + s[0] * g[2],
            ]
        }
    }
    let mut rng = Rng(11);
    let s_max = 255.0;
    let len = 4.0;
    let mut ratios = Vec::new();
    for _ in 0..200 {
        // A shade within [0, S_max] on [-2, 2]: 127.5 + amplitude x bump.
        let amp = rng.range(0.0, 60.0);
        let shade = Poly([
            127.5 + rng.range(-50.0, 50.0),
            rng.range(-amp, amp) / 2.0,
            rng.range(-amp, amp) / 4.0,
            rng.range(-amp, amp) / 8.0,
        ]);
        let sigma = Exp(rng.range(0.05, 0.6), rng.range(-0.8, 0.8));
        let tau = Shaded(&shade, &sigma);
        let (i_exact, _) = exact(&tau, &sigma, -len / 2.0, len / 2.0);
        for n in [32usize, 64] {
            let (i, _, bound) = composite(&tau, &sigma, -len / 2.0, len / 2.0, n, s_max);
            let err = (i_exact - i).abs();
            assert!(
                err <= bound,
                "n {n}: error {err:e} > bound {bound:e} ({shade:?}, {sigma:?})"
            );
            if n == 32 && err > 1e-9 {
                ratios.push(bound / err);
            }
        }
    }
    ratios.sort_by(f64::total_cmp);
    let q = |f: f64| ratios[((ratios.len() - 1) as f64 * f) as usize];
    eprintln!(
        "bound / error over {} rays: min {:.2}, median {:.2}, 90 % {:.2}",
        ratios.len(),
        q(0.0),
        q(0.5),
        q(0.9)
    );
    assert!(ratios.len() > 150);
    assert!(
        q(0.0) < 1.5,
        "the bound is never approached: min ratio {}",
        q(0.0)
    );
}

/// The same along one subinterval, with the ray direction's derivatives
/// (no slack from Eqs. 3-5): the bound (h^3/24)(|tau''| + 2|tau sigma' -
/// sigma tau'|) is at least the compositing's error on every member of
/// the random family at h = 1/16, and at most 4x it for most: the median
/// ratio is under 2 and three quarters are under 4 (measured: median 1.05,
/// 80 % under 2.9; the rest have terms of opposite signs that cancel in the actual
/// error, and the bound cannot know their signs, since a ray may cross the
/// region in either direction).
#[test]
fn the_local_bound_holds_and_is_tight_on_one_subinterval() {
    let mut rng = Rng(3);
    let h = 1.0 / 16.0;
    let mut ratios = Vec::new();
    for _ in 0..400 {
        let (tau, sigma) = random_pair(&mut rng);
        let (tau, sigma) = (tau.as_ref(), sigma.as_ref());
        let (i_exact, _) = exact(tau, sigma, -h / 2.0, h / 2.0);
        let (i, _, bound) = composite(tau, sigma, -h / 2.0, h / 2.0, 1, 0.0);
        let err = (i_exact - i).abs();
        // Allow the next-order term (relative h sigma, h |tau'/tau| <= 0.15).
        assert!(err <= bound * 1.15, "error {err:e} > bound {bound:e}");
        if err > 0.0 {
            ratios.push(bound / err);
        }
    }
    ratios.sort_by(f64::total_cmp);
    let q = |f: f64| ratios[((ratios.len() - 1) as f64 * f) as usize];
    eprintln!(
        "local bound / error: median {:.2}, 80 % {:.2}, 95 % {:.2}",
        q(0.5),
        q(0.8),
        q(0.95)
    );
    assert!(q(0.5) < 2.0, "median {}", q(0.5));
    assert!(q(0.75) < 4.0, "75th percentile {}", q(0.75));
}

/// The per-pixel measure the attribute pass stores is this bound with the
/// directional derivatives replaced by their largest magnitudes over unit
/// directions (`gradient_norm`, `hessian_norm`): for every direction it is
/// at least the directional form.
#[test]
fn the_stored_measure_bounds_every_direction() {
    use precast::attributes::{pixel_error_measure, Derivatives};
    let mut rng = Rng(5);
    for _ in 0..200 {
        let mut d = || Derivatives {
            first: [0; 3].map(|_| rng.range(-50.0, 50.0)),
            second: [0; 3].map(|_| rng.range(-80.0, 80.0)),
            mixed: [0; 3].map(|_| rng.range(-80.0, 80.0)),
        };
        let (dt, ds) = (d(), d());
        let (tau, sigma, s_max) = (rng.range(0.0, 200.0), rng.range(0.0, 1.0), 255.0);
        let stored = pixel_error_measure(tau, sigma, &dt, &ds, s_max);
        for _ in 0..50 {
            let v = [
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
                rng.range(-1.0, 1.0),
            ];
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            let u = v.map(|c| c / n);
            let first = |f: &Derivatives| (0..3).map(|a| f.first[a] * u[a]).sum::<f64>();
            let second = |f: &Derivatives| {
                (0..3).map(|a| f.second[a] * u[a] * u[a]).sum::<f64>()
                    + 2.0
                        * (f.mixed[0] * u[0] * u[1]
                            + f.mixed[1] * u[1] * u[2]
                            + f.mixed[2] * u[2] * u[0])
            };
            let directional = second(&dt).abs()
                + 2.0 * (tau * first(&ds) - sigma * first(&dt)).abs()
                + s_max * second(&ds).abs();
            assert!(
                directional <= stored * (1.0 + 1e-12),
                "{directional} > {stored}"
            );
        }
    }
}

/// The spectral norm of a symmetric 3x3 matrix (largest |eigenvalue|), by
/// power iteration in f64: the exact largest |u^T H u| over unit u.
fn spectral_norm(h: [[f64; 3]; 3]) -> f64 {
    let mul = |v: [f64; 3]| [0, 1, 2].map(|i| (0..3).map(|j| h[i][j] * v[j]).sum::<f64>());
    let norm = |v: [f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    // H^2 is positive semi-definite with top eigenvalue ||H||^2; a start
    // vector not orthogonal to its eigenvector converges (three tried).
    let mut best = 0.0f64;
    for start in [[1.0, 0.3, 0.1], [0.2, 1.0, -0.4], [-0.3, 0.5, 1.0]] {
        let mut v = start;
        for _ in 0..500 {
            let w = mul(mul(v));
            let n = norm(w);
            if n == 0.0 {
                break;
            }
            v = w.map(|c| c / n);
        }
        best = best.max(norm(mul(v)));
    }
    best
}

/// `hessian_norm` bounds every directional second derivative (it is at
/// least the spectral norm), is never above Eqs. (3)-(5)'s sums, which the
/// paper's Eq. (6) keeps, is within sqrt(3) of the spectral norm (the
/// Frobenius norm is, for any symmetric 3x3 matrix), and is exact on the
/// Hessian of a planar profile `f(n . x)` (rank 1: `f'' n n^T`), the shape
/// of an iso surface's opacity. `gradient_norm` is the exact largest
/// `|u . g|`.
#[test]
fn derivative_norms_are_sound_and_tight() {
    use precast::attributes::{gradient_norm, hessian_norm};
    let mut rng = Rng(11);
    let hessian =
        |s: [f64; 3], m: [f64; 3]| [[s[0], m[0], m[2]], [m[0], s[1], m[1]], [m[2], m[1], s[2]]];
    for k in 0..2000 {
        let (s, m) = if k % 2 == 0 {
            (
                [0; 3].map(|_| rng.range(-80.0, 80.0)),
                [0; 3].map(|_| rng.range(-80.0, 80.0)),
            )
        } else {
            // f'' n n^T for a random unit n.
            let v = [0; 3].map(|_| rng.range(-1.0, 1.0));
            let l = gradient_norm(v).max(1e-9);
            let n = v.map(|c| c / l);
            let f2 = rng.range(-100.0, 100.0);
            (
                [0, 1, 2].map(|a| f2 * n[a] * n[a]),
                [(0, 1), (1, 2), (2, 0)].map(|(a, b)| f2 * n[a] * n[b]),
            )
        };
        let spectral = spectral_norm(hessian(s, m));
        let bound = hessian_norm(s, m);
        let paper: f64 = s.iter().chain(&m).map(|v| v.abs()).sum();
        assert!(bound >= spectral * (1.0 - 1e-9), "{bound} < {spectral}");
        assert!(bound <= paper * (1.0 + 1e-12), "{bound} > {paper}");
        assert!(bound <= 3f64.sqrt() * spectral * (1.0 + 1e-9) + 1e-12);
        if k % 2 == 1 {
            assert!(
                (bound - spectral).abs() <= 1e-9 * spectral.max(1.0),
                "{bound} vs {spectral}"
            );
        }
        let g = [0; 3].map(|_| rng.range(-50.0, 50.0));
        let u = g.map(|c| c / gradient_norm(g));
        let along: f64 = (0..3).map(|a| g[a] * u[a]).sum();
        assert!((gradient_norm(g) - along).abs() <= 1e-12 * along);
    }
}

/// The integrator itself: exact on a degree-31 monomial and on e^x to
/// machine precision.
#[test]
fn quadrature_is_exact() {
    let got = integrate(&|x| x.powi(30), -1.0, 1.0, 1);
    assert!((got - 2.0 / 31.0).abs() < 1e-15, "{got}");
    let got = integrate(&|x| x.exp(), 0.0, 2.0, 4);
    assert!((got - (2f64.exp() - 1.0)).abs() < 1e-13, "{got}");
}

/// Composites [a, b] with `n` equal subintervals and feeds the samples to
/// the a posteriori estimate (`estimate::Estimate`, one run): the
/// intensity and the signed estimate of its error.
fn estimated(tau: &dyn Field, sigma: &dyn Field, a: f64, b: f64, n: usize) -> (f64, f64) {
    use precast::estimate::{Estimate, Taken};
    let h = (b - a) / n as f64;
    let mut acc = Accum::default();
    let mut est = Estimate::default();
    for k in 0..n {
        let m = a + (k as f64 + 0.5) * h;
        let (t, s) = (tau.at(m)[0], sigma.at(m)[0]);
        let before = acc.transmittance;
        let w = composite_subinterval(&mut acc, t, s, h);
        est.push(Taken {
            m,
            h,
            tau: t,
            sigma: s,
            w,
            t_in: before,
            i_out: acc.intensity,
            prior: 0.0,
        });
    }
    est.end_run();
    (acc.intensity, est.signed(acc.intensity))
}

/// A shell: sigma = a (1 - ((x - c) / w)^2)^2 inside |x - c| < w, 0
/// outside (C1), its emission tau = (s0 + s1 (x - c)) sigma: sigma'' and
/// tau'' change sign twice across it, so the local errors do too.
#[derive(Clone, Copy, Debug)]
struct Shell {
    a: f64,
    c: f64,
    w: f64,
    s0: f64,
    s1: f64,
}

impl Shell {
    fn density(&self, x: f64) -> [f64; 3] {
        let u = (x - self.c) / self.w;
        if u.abs() >= 1.0 {
            return [0.0; 3];
        }
        let q = 1.0 - u * u;
        let w = self.w;
        [
            self.a * q * q,
            self.a * 2.0 * q * (-2.0 * u / w),
            self.a * (8.0 * u * u - 4.0 * q) / (w * w),
        ]
    }

    /// The exact intensity of a ray through the whole shell entered with
    /// transmittance 1: the optical depth in closed form, `a w (F(u) -
    /// F(-1))` with `F(u) = u - 2u^3/3 + u^5/5`, and the smooth integrand
    /// inside the shell by Gauss-Legendre on 64 panels (exact to rounding,
    /// as `integrate` is checked to be).
    fn exact(&self) -> f64 {
        let f = |u: f64| u - 2.0 * u.powi(3) / 3.0 + u.powi(5) / 5.0;
        let depth = |x: f64| {
            let u = ((x - self.c) / self.w).clamp(-1.0, 1.0);
            self.a * self.w * (f(u) - f(-1.0))
        };
        let tau = ShellTau(*self);
        integrate(
            &|x| tau.at(x)[0] * (-depth(x)).exp(),
            self.c - self.w,
            self.c + self.w,
            64,
        )
    }
}

struct ShellSigma(Shell);
struct ShellTau(Shell);

impl Field for ShellSigma {
    fn at(&self, x: f64) -> [f64; 3] {
        self.0.density(x)
    }
}

impl Field for ShellTau {
    fn at(&self, x: f64) -> [f64; 3] {
        let s = self.0;
        let g = s.density(x);
        let (v, d) = (s.s0 + s.s1 * (x - s.c), s.s1);
        [v * g[0], d * g[0] + v * g[1], 2.0 * d * g[1] + v * g[2]]
    }
}

/// Guards the a posteriori estimate in the asymptotic regime: on every
/// member of the random family along a ray of length 2, cut into 32 or 64
/// subintervals (h = 1/16, 1/32), the signed estimate from the samples has
/// the actual error's sign and is within a factor 2 of it (errors at
/// rounding level are not judged); halving h brings it closer (median
/// |estimate / error - 1| falls). Why a factor 2: the estimate is the
/// leading term of an expansion whose next term is smaller by O(h) (here
/// h |tau'/tau|, h sigma <= 0.15), and its derivatives are quadratic
/// fits, exact to O(h^2).
#[test]
fn the_estimate_is_within_a_factor_2_on_the_family() {
    let mut rng = Rng(17);
    let mut off = [Vec::new(), Vec::new()];
    for _ in 0..300 {
        let (tau, sigma) = random_pair(&mut rng);
        let (tau, sigma) = (tau.as_ref(), sigma.as_ref());
        let (i_exact, _) = exact(tau, sigma, -1.0, 1.0);
        for (j, n) in [32usize, 64].into_iter().enumerate() {
            let (i, est) = estimated(tau, sigma, -1.0, 1.0, n);
            let actual = i_exact - i;
            if actual.abs() < 1e-9 * i_exact.abs().max(1.0) {
                continue;
            }
            let r = est / actual;
            assert!(
                (0.5..=2.0).contains(&r),
                "n {n}: estimate {est:e} vs error {actual:e} ({r})"
            );
            off[j].push((r - 1.0).abs());
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (m32, m64) = (med(&mut off[0]), med(&mut off[1]));
    eprintln!("median |estimate / error - 1|: h = 1/16 {m32:.4}, h = 1/32 {m64:.4}");
    assert!(off[1].len() > 250 && m64 < m32, "{m32} then {m64}");
}

/// Errors that change sign across a shell (the profile of an iso surface
/// along a ray): where the shade varies across it, the signed estimate is
/// within a factor 2 of the actual error once h is at most a quarter of
/// the shell's half-width w, and within 10 % at w / 16; the absolute sum of
/// the same local terms (what a bound must add) is several times larger,
/// which is the cancellation the estimate keeps.
///
/// Where it under-estimates: a shell of constant shade (tau = S sigma, S
/// constant) has no leading-order error at all. The compositing is then
/// exact but for the transmittance, `S (1 - T)`, and the midpoint rule's
/// leading error in the optical depth, `(h^2/24) (sigma'(b) - sigma'(a))`,
/// vanishes for a shell inside the ray; the estimate, a sum of those
/// leading terms, is then about 0, while the actual error is of the next
/// order, O(h^4) here: 0.011 gray levels of a shell of shade 200 at h = w
/// / 4, 16x less at each halving (under 0.02 checked below), far below any
/// budget.
#[test]
fn the_estimate_follows_sign_changes_across_a_shell() {
    for (a, w, s1) in [
        (0.5, 1.0, 40.0),
        (2.0, 1.0, -40.0),
        (1.0, 0.5, 60.0),
        (0.3, 2.0, 20.0),
    ] {
        let shell = Shell {
            a,
            c: 0.0,
            w,
            s0: 120.0,
            s1,
        };
        let (tau, sigma) = (ShellTau(shell), ShellSigma(shell));
        let (lo, hi) = (-2.0 * w, 2.0 * w);
        let i_exact = shell.exact();
        let mut last = f64::INFINITY;
        for per_w in [4usize, 8, 16] {
            let n = 4 * per_w;
            let (i, est) = estimated(&tau, &sigma, lo, hi, n);
            let actual = i_exact - i;
            let r = est / actual;
            assert!(
                (0.5..=2.0).contains(&r),
                "{shell:?}, h = w/{per_w}: estimate {est:e} vs error {actual:e}"
            );
            let off = (r - 1.0).abs();
            assert!(off < last, "{shell:?}: no closer at h = w/{per_w}");
            last = off;
            if per_w == 16 {
                assert!(off < 0.1, "{shell:?}: {r} at h = w/16");
            }
        }
        // The bound's absolute sum against the signed estimate, at w / 8.
        let (_, _, bound) = composite(&tau, &sigma, lo, hi, 32, 0.0);
        let (_, est) = estimated(&tau, &sigma, lo, hi, 32);
        eprintln!(
            "{shell:?}: bound / |estimate| at h = w/8: {:.1}",
            bound / est.abs()
        );
    }
    // Constant shade: the estimate is about 0, the error O(h^4) and small.
    let shell = Shell {
        a: 2.0,
        c: 0.0,
        w: 1.0,
        s0: 200.0,
        s1: 0.0,
    };
    let (tau, sigma) = (ShellTau(shell), ShellSigma(shell));
    let i_exact = shell.exact();
    for n in [16usize, 32, 64] {
        let (i, est) = estimated(&tau, &sigma, -2.0, 2.0, n);
        let actual = i_exact - i;
        eprintln!(
            "constant shade, h = {}: error {actual:e}, estimate {est:e}",
            4.0 / n as f64
        );
        assert!(
            actual.abs() < 0.02,
            "h = {}: error {actual}",
            4.0 / n as f64
        );
        assert!(est.abs() < 0.1 * actual.abs().max(1e-9), "estimate {est}");
    }
}
