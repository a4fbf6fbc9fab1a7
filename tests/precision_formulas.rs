//! The precision formulas pinned to hand-derived numbers, through the
//! library's own functions, on the CPU and through a GPU attribute pass.
//!
//! The GPU-versus-CPU tests cannot see a formula made wrong the same way in
//! Rust and GLSL, and end-to-end precision tests see a wrong constant only
//! where it happens to push a pixel over its budget. These cases can: each
//! number below is worked out by hand from the formula as the paper or
//! docs/design.md states it, on fields whose derivatives are known exactly
//! (linear along one axis, so the Haar estimates of Sec. 3.2, exact for
//! quadratics, reproduce them), and compared with what the library computes.
//!
//! - Eq. (6)'s D(c) (`attributes::error_measure`) and the per-pixel measure
//!   (`attributes::pixel_error_measure`) on docs/design.md's case tau = 100,
//!   sigma = 0.05 + 0.1 t;
//! - the attribute pass (CPU and GPU) on a linear ramp with one Levoy
//!   surface, where tau and sigma are linear across two voxel regions;
//! - Eqs. (9)-(10)'s RRL for those regions at E_b = 0.1 and Eq. (12)'s
//!   sample count of a render through them (CPU and GPU);
//! - the per-pixel allocation (`subdivision::allocation_scale`,
//!   `pixel_subintervals`, `segment_error`) on segments of known measure.

mod common;

use glam::DVec3;
use precast::attributes::{
    decode_d, encode_d, error_measure, haar_coefficients, haar_derivatives, pixel_error_measure,
    sample_index, sample_offset,
};
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};
use precast::subdivision::{
    allocation_scale, allocation_weight, pixel_subintervals, rrl_table, segment_error,
};

/// The Haar derivative estimates of a field given at the 4^3 sub-samples
/// of a voxel region as a function of the offset from its centre (voxels).
fn estimated(f: impl Fn(DVec3) -> f64) -> precast::attributes::Derivatives {
    let mut c = [0.0; 64];
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                let p = DVec3::new(sample_offset(i), sample_offset(j), sample_offset(k));
                c[sample_index(i, j, k)] = f(p);
            }
        }
    }
    haar_derivatives(&haar_coefficients(&c), [0.25; 3])
}

fn close(got: f64, want: f64, rel: f64) -> bool {
    (got - want).abs() <= rel * want.abs()
}

/// docs/design.md's case: tau = 100, sigma = 0.05 + 0.1 t over a unit
/// segment, here along x and centred on the region (sigma = 0.1 + 0.1 x).
/// By hand, Eq. (6) with the x partials only: `sum |tau_aa| + sum |tau_ab|
/// + 2 sum |tau_a| |sigma| + |tau| (sigma^2 + sum |sigma_a|)` = 0 + 0 + 0 +
/// 100 (0.01 + 0.1) = 11, so its bound on the unit segment, D / 24, is the
/// 0.46 gray levels the design doc quotes. The per-pixel measure: `|tau''|
/// + 2 |tau sigma' - sigma tau'| + S_max |sigma''|` = 0 + 2 (100 x 0.1) + 0
/// = 20. Tolerance 1e-12: the estimates are exact on linear fields, up to
/// a few roundings of numbers near 1.
#[test]
fn eq6_and_the_pixel_measure_on_the_design_docs_case() {
    let dt = estimated(|_| 100.0);
    let ds = estimated(|p| 0.1 + 0.1 * p.x);
    for a in 0..3 {
        assert!(close(ds.first[a], [0.1, 0.0, 0.0][a], 1e-12) || ds.first[a].abs() < 1e-15);
        assert!(ds.second[a].abs() < 1e-12 && ds.mixed[a].abs() < 1e-12);
    }
    let d = error_measure(100.0, 0.1, &dt, &ds);
    assert!(close(d, 11.0, 1e-12), "Eq. 6 D = {d}, by hand 11");
    assert!(close(d / 24.0, 0.458_333, 1e-5));
    let dp = pixel_error_measure(100.0, 0.1, &dt, &ds, 1000.0);
    assert!(close(dp, 20.0, 1e-12), "per-pixel D = {dp}, by hand 20");
}

const N: u32 = 16;

/// A ramp f = 20 + 12 x (8-bit, 16^3) with one Levoy surface at 110.5,
/// opacity 0.6, thickness 2 (tests/analytic.rs's block), seen along -z
/// through the voxel columns x = 6 and 7 only (a 2 x 16 image whose pixel
/// centres fall on them).
fn ramp_scene() -> precast::scene::Scene {
    common::ramp_block(-1.0)
}

/// Eq. (6) by hand for column x of the ramp, x = 6 or 7. The surface's
/// tent spans |f - 110.5| <= 2 x 12, i.e. x within 2 voxels of 7.54; the
/// sub-samples of regions 6 and 7 (x +- 0.375) lie on its rising side,
/// where sigma = 0.6 (1 - (110.5 - f) / 24) rises by 0.6 x 12 / 24 = 0.3
/// per voxel. The gradient (12, 0, 0) is the same everywhere, so the Phong
/// shade S is constant: with N = x, L = (0.6, 0, 0.8), V = z, S = 255 (0.1
/// + 0.6 x 0.6 + 0.3 |H_x|^8), H = (L + V) / |L + V|. tau = S sigma, tau'
/// = 0.3 S, second derivatives 0: D = 2 |tau'| sigma + tau (sigma^2 +
/// |sigma'|).
fn ramp_d(x: u32) -> f64 {
    let f = 20.0 + 12.0 * f64::from(x);
    let sigma = 0.6 * (1.0 - (110.5 - f) / 24.0);
    let h = (DVec3::new(0.6, 0.0, 0.8) + DVec3::Z).normalize();
    let shade = 255.0 * (0.1 + 0.36 + 0.3 * h.x.powi(8));
    2.0 * 0.3 * shade * sigma + shade * sigma * (sigma * sigma + 0.3)
}

fn paper_opts(eb: f64, width: u32) -> RenderOptions {
    RenderOptions {
        method: Method::Adaptive,
        eb,
        bits: 3,
        width,
        height: N,
        rmf_tolerance: 0.0,
        pixel_error: None,
        // Every ray integrates its whole chord, so its samples are Eq. 12's.
        ert_residual: 0.0,
        ..RenderOptions::default()
    }
}

/// The attribute pass on the ramp, CPU and GPU, gives Eq. (6)'s D by hand
/// in regions 6 and 7 (about 14.8 and 56.0), the same in every y and z.
/// Tolerances: the CPU's stored D (f32) within 1e-6 of the hand value (the
/// f32 rounding, 6e-8, and the Catmull-Rom and C1-2EF arithmetic on exact
/// integers); the GPU's within 1e-4 (f32 reconstruction and shading, ~1e-6
/// per operation, a few hundred operations); the attribute byte is the
/// code of that D, which is at most 12.5 % above it (`encode_d`). Halving D
/// moves the byte by eight codes.
#[test]
fn attribute_pass_on_a_ramp_gives_eq6_by_hand() {
    let ctx = common::ctx();
    let scene = ramp_scene();
    let o = paper_opts(0.1, 2);
    let cpu =
        precast::cpu::attributes::compute(scene.volume.whole().unwrap(), &scene.transfer, &o, true);
    let mut g = precast::gpu::GpuRenderer::new(&ctx, &scene.volume).unwrap();
    let gpu = g
        .read_attributes(&scene.camera, &scene.transfer, &o)
        .unwrap();
    for x in [6u32, 7] {
        let want = ramp_d(x);
        let code = encode_d(want);
        assert!(decode_d(code) >= want && decode_d(code) <= 1.125 * want);
        for z in 0..N {
            for y in 0..N {
                let i = (x + N * (y + N * z)) as usize;
                let (dc, dg) = (f64::from(cpu.d[i]), f64::from(gpu.d[i]));
                assert!(
                    close(dc, want, 1e-6),
                    "CPU D({x},{y},{z}) = {dc}, by hand {want}"
                );
                assert!(
                    close(dg, want, 1e-4),
                    "GPU D({x},{y},{z}) = {dg}, by hand {want}"
                );
                assert_eq!(cpu.attr[i], code, "CPU byte at ({x},{y},{z})");
                assert_eq!(gpu.attr[i], code, "GPU byte at ({x},{y},{z})");
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The paper's mode at E_b = 0.1, 3 bits, on the ramp. By hand (Eqs. 9-10:
/// the smallest L with D / (24 2^L) <= E_b): region 6, D / 24 = 0.618, takes
/// L = 3 (0.077; L = 2 gives 0.154); region 7, D / 24 = 2.33, L = 5 (0.073;
/// 0.146 at L = 4). The byte's D is at most 12.5 % above D, which keeps
/// both levels (0.087 and 0.082). Eq. (12) cuts each unit segment into
/// ceil(sqrt(2^L)) = 3 and 6 subintervals, and each of the image's 16 x 2
/// rays crosses 16 regions of its column: 16 x 16 x (3 + 6) = 2304 samples,
/// CPU and GPU, exactly (halving D gives L = 2 and 4, 1536 samples).
#[test]
fn paper_mode_levels_and_samples_follow_eqs_9_10_and_12() {
    let scene = ramp_scene();
    let table = rrl_table(0.1, 3);
    assert_eq!(table[encode_d(ramp_d(6)) as usize], 3);
    assert_eq!(table[encode_d(ramp_d(7)) as usize], 5);
    let o = paper_opts(0.1, 2);
    let ctx = common::ctx();
    for backend in [Backend::Cpu, Backend::Gpu] {
        let gpu = (backend == Backend::Gpu).then(|| ctx.clone());
        let mut r = Renderer::new(&scene, backend, gpu).unwrap();
        let out = r.render(&scene.camera, &o).unwrap();
        assert_eq!(out.stats.samples, 16 * 16 * (3 + 6), "{backend:?}");
        assert_eq!(out.stats.scr_samples, 0, "{backend:?}");
    }
    common::assert_validation_clean(&ctx);
}

/// The per-pixel allocation on one segment of length 2 and D = 8 (on the
/// code grid: decoded exactly), with a budget of 0.15 gray levels and no
/// other weight on the ray. By hand, at T = 1: weight t_s (T D)^(1/3) = 4,
/// scale c = sqrt(24 x 0.15 / 4) = 0.949, n = ceil(4 / c) = 5 subintervals,
/// error T t_s h^2 D / 24 = 2 x 0.4^2 x 8 / 24 = 0.1067 (<= 0.15, where 4
/// subintervals would give 0.167). At T = 1/8: weight 2, c = 1.342, n = 2,
/// error 1/12 (1 subinterval: 1/3). Tolerance 1e-12: a few roundings.
#[test]
fn allocation_by_hand() {
    let code = encode_d(8.0);
    assert_eq!(decode_d(code), 8.0);
    for (t, weight, scale, n, err) in [
        (1.0, 4.0, 0.9_f64.sqrt(), 5u32, 0.32 / 3.0),
        (0.125, 2.0, 1.8_f64.sqrt(), 2, 1.0 / 12.0),
    ] {
        let w = allocation_weight(2.0, t, code);
        assert!(close(w, weight, 1e-12), "weight at T = {t}: {w}");
        let c = allocation_scale(0.15, w, w);
        assert!(close(c, scale, 1e-12), "scale at T = {t}: {c}");
        assert_eq!(pixel_subintervals(2.0, t, code, c), n, "at T = {t}");
        let e = segment_error(2.0, n, t, 8.0);
        assert!(close(e, err, 1e-12), "error at T = {t}: {e}");
        assert!(e <= 0.15 && segment_error(2.0, n - 1, t, 8.0) > 0.15);
    }
    // A segment's share: with twice its own weight left on the ray it is
    // given half the budget, so the scale falls by sqrt(2).
    let c = allocation_scale(0.15, 8.0, 4.0);
    assert!(close(c, (0.45_f64).sqrt(), 1e-12), "{c}");
}
