//! Analytic "furnace" cases: renders compared with closed forms that no
//! shader helped write.
//!
//! The block: a linear ramp f = 20 + 12 x (8-bit, 16^3, spacing 1) with one
//! Levoy surface at 110.5, thickness 2, seen by an orthographic camera
//! looking down z whose pixel centres fall exactly on voxel columns. Along
//! each ray x is fixed, so f, the gradient (12, 0, 0) and therefore tau and
//! sigma are constant along the whole chord (16 voxels): the integral is
//! tau (1 - e^{-sigma L}) / sigma, for every step and every method.

mod common;

use glam::DVec3;
use precast::clip::{Clip, ClipPlane};
use precast::integral::constant_integral;
use precast::params::{Method, RenderOptions, TexFormat};
use precast::render::{Backend, Renderer};
use precast::transfer::tau_sigma;

const N: u32 = 16;

fn ramp_scene() -> precast::scene::Scene {
    common::ramp_block(0.0)
}

fn opts(method: Method, step: f64) -> RenderOptions {
    RenderOptions {
        method,
        step,
        eb: 0.5,
        bits: 3,
        width: N,
        height: N,
        tau_sigma_format: TexFormat::R32f,
        rmf_tolerance: 0.0,
        scr_cells: true,
        pixel_error: None,
        // The closed forms integrate the whole ray: no early termination.
        ert_residual: 0.0,
        clip: Clip::default(),
        brick: None,
        ..RenderOptions::default()
    }
}

/// The exact (tau, sigma) of column x from the formulas of Levoy 1988 and
/// Phong, written out here (f = 20 + 12x, gradient (12, 0, 0)).
fn column_tau_sigma(x: u32, tf: &precast::transfer::Transfer) -> (f64, f64) {
    let f = 20.0 + 12.0 * x as f64;
    let s = tf.surfaces[0];
    let d = (s.value - f).abs() / (s.thickness * 12.0);
    let sigma = if d <= 1.0 { s.opacity * (1.0 - d) } else { 0.0 };
    // N = +-x, L = (0.6, 0, 0.8), V = z: |N.L| = 0.6, H = norm(L + V).
    let h = (DVec3::new(0.6, 0.0, 0.8) + DVec3::Z).normalize();
    let shade = 255.0 * (0.1 + 0.6 * 0.6 + 0.3 * h.x.abs().powf(8.0));
    // Cross-check against the library's transfer function.
    let (t2, s2) = tau_sigma(f, DVec3::new(12.0, 0.0, 0.0), tf);
    assert!((t2 - shade * sigma).abs() < 1e-9 && (s2 - sigma).abs() < 1e-12);
    (shade * sigma, sigma)
}

/// Closed-form pixel values for a method, given per-column (tau, sigma).
fn expected(cols: &[(f64, f64)]) -> Vec<f64> {
    let mut out = Vec::new();
    for _py in 0..N {
        for px in 0..N {
            let (t, s) = cols[px as usize];
            out.push(constant_integral(t, s, N as f64));
        }
    }
    out
}

/// Per-column (tau, sigma) each method integrates: the exact values for
/// R(SC); the stored voxel values for (SC)R (trilinear at a voxel column is
/// that voxel); for the adaptive method whichever its RMF picks.
fn method_columns(scene: &precast::scene::Scene, m: Method) -> Vec<(f64, f64)> {
    let tf = &scene.transfer;
    let exact: Vec<_> = (0..N).map(|x| column_tau_sigma(x, tf)).collect();
    if m == Method::Rsc {
        return exact;
    }
    let o = opts(m, 0.1);
    let a = precast::cpu::attributes::compute(
        scene.volume.whole().unwrap(),
        tf,
        &o,
        m == Method::Adaptive,
    );
    (0..N)
        .map(|x| {
            let i = (x + N * (7 + N * 7)) as usize;
            let stored = (
                a.voxels.tau[i] * a.voxels.tau_scale,
                a.voxels.sigma[i] * a.voxels.sigma_scale,
            );
            // Stored voxel values equal the exact ones to f32 rounding.
            assert!((stored.0 - exact[x as usize].0).abs() <= 1e-6 * (1.0 + exact[x as usize].0));
            assert!((stored.1 - exact[x as usize].1).abs() <= 1e-6);
            if m == Method::Scr || precast::attributes::unpack_attribute(a.attr[i]).0 {
                stored
            } else {
                exact[x as usize]
            }
        })
        .collect()
}

/// CPU f64: every method equals the closed form to 1e-9 relative, at any step.
#[test]
fn constant_block_cpu_matches_closed_form() {
    let scene = ramp_scene();
    let mut r = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let want = expected(&method_columns(&scene, m));
        let peak = want.iter().cloned().fold(0.0, f64::max);
        assert!(peak > 50.0, "the block must be visible (peak {peak})");
        for step in [1.0, 0.3, 0.1] {
            let img = r.render(&scene.camera, &opts(m, step)).unwrap().image;
            for (i, (&got, &w)) in img.data.iter().zip(&want).enumerate() {
                // The image is stored as f32: compare within f32 rounding of
                // the value, and the f64 integral itself to 1e-9 relative
                // via `constant_block_cpu_integrator_is_exact` below.
                assert!(
                    ((got as f64) - w).abs() <= 1e-6 * w.max(1.0),
                    "{m:?} step {step} pixel {i}: {got} vs {w}"
                );
            }
        }
    }
}

/// The f64 integrator on the block's rays, before the f32 image store:
/// 1e-9 relative to the closed form.
#[test]
fn constant_block_cpu_integrator_is_exact() {
    let scene = ramp_scene();
    let tf = &scene.transfer;
    let grid = precast::grid::Grid::new(scene.volume.dims(), scene.volume.spacing());
    for px in [6u32, 7, 8, 9] {
        let (t, s) = column_tau_sigma(px, tf);
        let want = constant_integral(t, s, N as f64);
        let (o, d) = precast::camera::pixel_ray(&scene.camera, &grid, px, 3, N, N);
        let precision = precast::cpu::adaptive::Precision::new(&opts(Method::Rsc, 1.0), tf);
        for step in [1.0, 0.37, 0.05] {
            let ray = precast::cpu::raycast::march(
                o,
                d,
                &precast::clip::Bounds::volume(grid.dims_f()),
                step,
                false,
                &precision,
                |p| precast::cpu::sample::sample_rsc(scene.volume.whole().unwrap(), &grid, tf, p),
            );
            let got = ray.intensity;
            // And the f64 transmittance and depth to 1e-12 (the ray starts
            // on the eye's plane, 42 world units before the block).
            assert!((ray.transmittance - (-s * N as f64).exp()).abs() < 1e-12);
            if s * N as f64 > std::f64::consts::LN_2 {
                let depth = 42.0 + std::f64::consts::LN_2 / s;
                assert!(
                    (ray.depth - depth).abs() < 1e-12 * depth,
                    "{} {depth}",
                    ray.depth
                );
            }
            assert!(
                ((got - want) / want).abs() < 1e-9,
                "px {px} step {step}: {got} vs {want}"
            );
        }
    }
}

/// GPU f32: every method within 1e-4 of the block's peak. Why 1e-4: f32
/// carries ~6e-8 relative error per operation and a ray composites up to
/// 160 subintervals, giving ~1e-5 relative; 10x margin. The series used for
/// (1 - e^-x)/x below x = 0.1 truncates at 1.4e-8 relative.
#[test]
fn constant_block_gpu_matches_closed_form() {
    let ctx = common::ctx();
    let scene = ramp_scene();
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let want = expected(&method_columns(&scene, m));
        let peak = want.iter().cloned().fold(0.0, f64::max);
        for step in [1.0, 0.1] {
            let img = r.render(&scene.camera, &opts(m, step)).unwrap().image;
            for (i, (&got, &w)) in img.data.iter().zip(&want).enumerate() {
                assert!(
                    ((got as f64) - w).abs() <= 1e-4 * peak,
                    "{m:?} step {step} pixel {i}: {got} vs {w}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Clipping cuts the chord and nothing else. The block's rays run down z
/// from z = 8 to z = -8 (world); the clip keeps z in [-3, 5] and the side
/// x + z >= 0 of an oblique plane, so column x (world x = px - 7.5) keeps
/// the length L = 5 - max(-3, -x) (none where that is <= 0: 3.5 to 6.5 on
/// the visible columns). With tau and sigma constant along each ray the
/// integral is tau (1 - e^{-sigma L}) / sigma for every method and step.
fn clip_case() -> (Clip, Vec<f64>) {
    let clip = Clip {
        min: Some([-100.0, -100.0, -3.0]),
        max: Some([100.0, 100.0, 5.0]),
        plane: vec![ClipPlane {
            normal: [1.0, 0.0, 1.0],
            point: [0.0, 0.0, 0.0],
        }],
    };
    let lengths = (0..N)
        .map(|px| {
            let x = px as f64 - 7.5;
            (5.0 - f64::max(-3.0, -x)).max(0.0)
        })
        .collect();
    (clip, lengths)
}

fn expected_clipped(cols: &[(f64, f64)], lengths: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for _py in 0..N {
        for px in 0..N as usize {
            let (t, s) = cols[px];
            out.push(if lengths[px] > 0.0 {
                constant_integral(t, s, lengths[px])
            } else {
                0.0
            });
        }
    }
    out
}

/// CPU f64 and GPU f32, every method, clipped: the closed form over the
/// clipped length, within the same tolerances (and for the same reasons) as
/// the unclipped cases above. The clipped image differs from the unclipped
/// one by far more than that, so the case cannot pass with the clip
/// ignored.
#[test]
fn clipped_block_matches_closed_form() {
    let ctx = common::ctx();
    let scene = ramp_scene();
    let (clip, lengths) = clip_case();
    let mut cpu = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    let mut gpu = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let cols = method_columns(&scene, m);
        let want = expected_clipped(&cols, &lengths);
        let whole = expected(&cols);
        let peak = whole.iter().cloned().fold(0.0, f64::max);
        let gap = want
            .iter()
            .zip(&whole)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            gap > 0.1 * peak,
            "the clip must change the image ({gap} of {peak})"
        );
        for step in [1.0, 0.3, 0.1] {
            let o = RenderOptions {
                clip: clip.clone(),
                ..opts(m, step)
            };
            let c = cpu.render(&scene.camera, &o).unwrap().image;
            let g = gpu.render(&scene.camera, &o).unwrap().image;
            for (i, ((&cv, &gv), &w)) in c.data.iter().zip(&g.data).zip(&want).enumerate() {
                assert!(
                    ((cv as f64) - w).abs() <= 1e-6 * w.max(1.0),
                    "cpu {m:?} step {step} pixel {i}: {cv} vs {w}"
                );
                assert!(
                    ((gv as f64) - w).abs() <= 1e-4 * peak,
                    "gpu {m:?} step {step} pixel {i}: {gv} vs {w}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Transmittance and depth of the block's rays, CPU and GPU, every method,
/// whole and clipped: T = e^{-sigma L}, and the accumulated opacity passes
/// 1/2 at ln 2 / sigma past the entry where sigma L > ln 2 (never
/// elsewhere). The orthographic rays start on the eye's plane z = 50 and
/// enter at z = 8 (whole) or z = 5 (clipped), so the depth is 42 or 45 +
/// ln 2 / sigma world units. Tolerances: the images' f32 rounding on the
/// CPU (1e-6 relative); on the GPU, as the intensity test above, 1e-4 of
/// the scale (1 for T; the depth, for depths).
#[test]
fn block_transmittance_and_depth_match_closed_form() {
    let ctx = common::ctx();
    let scene = ramp_scene();
    let (clip, clipped_len) = clip_case();
    let mut cpu = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    let mut gpu = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let cols = method_columns(&scene, m);
        let mut seen = (0, 0);
        for (clip, entry, lens) in [
            (Clip::default(), 42.0, vec![N as f64; N as usize]),
            (clip.clone(), 45.0, clipped_len.clone()),
        ] {
            let o = RenderOptions {
                clip,
                ..opts(m, 0.3)
            };
            let c = cpu.render(&scene.camera, &o).unwrap();
            let g = gpu.render(&scene.camera, &o).unwrap();
            for i in 0..(N * N) as usize {
                let (_, s) = cols[i % N as usize];
                let len = lens[i % N as usize];
                let t = (-s * len).exp();
                let depth = if s * len > std::f64::consts::LN_2 {
                    seen.0 += 1;
                    entry + std::f64::consts::LN_2 / s
                } else {
                    seen.1 += 1;
                    f64::INFINITY
                };
                let (ct, gt) = (
                    c.transmittance.data[i] as f64,
                    g.transmittance.data[i] as f64,
                );
                assert!((ct - t).abs() <= 1e-6, "cpu {m:?} T {i}: {ct} vs {t}");
                assert!((gt - t).abs() <= 1e-4, "gpu {m:?} T {i}: {gt} vs {t}");
                let (cd, gd) = (c.depth.data[i] as f64, g.depth.data[i] as f64);
                if depth.is_finite() {
                    assert!(
                        (cd - depth).abs() <= 1e-6 * depth,
                        "cpu {m:?} depth {i}: {cd} vs {depth}"
                    );
                    assert!(
                        (gd - depth).abs() <= 1e-4 * depth,
                        "gpu {m:?} depth {i}: {gd} vs {depth}"
                    );
                } else {
                    assert!(
                        cd.is_infinite() && gd.is_infinite(),
                        "{m:?} depth {i}: {cd} {gd}"
                    );
                }
            }
        }
        // Both kinds of pixel occur, so neither branch passes vacuously.
        assert!(seen.0 > 0 && seen.1 > 0, "{m:?}: {seen:?}");
    }
    common::assert_validation_clean(&ctx);
}

/// (SC)R from R8 voxel tau/sigma, the format its cell-gathered copy exists
/// for, read both ways (cells, plain textures): the closed form of the
/// integral of the stored (8-bit) values, which trilinear interpolation
/// reproduces exactly on a ray along a voxel column. Same 1e-4 bound and
/// reason as above; the R8 values themselves are within half a level of the
/// exact ones (checked, so the case stays the analytic one).
#[test]
fn constant_block_gpu_scr_r8_matches_closed_form() {
    let ctx = common::ctx();
    let scene = ramp_scene();
    let tf = &scene.transfer;
    let r8 = |cells: bool, step: f64| RenderOptions {
        tau_sigma_format: TexFormat::R8,
        scr_cells: cells,
        ..opts(Method::Scr, step)
    };
    let a =
        precast::cpu::attributes::compute(scene.volume.whole().unwrap(), tf, &r8(true, 1.0), false);
    let cols: Vec<(f64, f64)> = (0..N)
        .map(|x| {
            let i = (x + N * (7 + N * 7)) as usize;
            let (t, s) = column_tau_sigma(x, tf);
            let stored = (
                a.voxels.tau[i] * a.voxels.tau_scale,
                a.voxels.sigma[i] * a.voxels.sigma_scale,
            );
            assert!((stored.0 - t).abs() <= 0.5 / 255.0 * a.voxels.tau_scale * 1.0001);
            assert!((stored.1 - s).abs() <= 0.5 / 255.0 * a.voxels.sigma_scale * 1.0001);
            stored
        })
        .collect();
    let want = expected(&cols);
    let peak = want.iter().cloned().fold(0.0, f64::max);
    assert!(peak > 50.0, "the block must be visible (peak {peak})");
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    for cells in [true, false] {
        for step in [1.0, 0.1] {
            let out = r.render(&scene.camera, &r8(cells, step)).unwrap();
            let layout = if cells { "cells" } else { "plain" };
            assert_eq!(out.stats.scr_layout.as_deref(), Some(layout));
            for (i, (&got, &w)) in out.image.data.iter().zip(&want).enumerate() {
                assert!(
                    ((got as f64) - w).abs() <= 1e-4 * peak,
                    "{layout} step {step} pixel {i}: {got} vs {w}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Convergence (midpoint rule, Eq. 1): on Marschner-Lobb the R(SC) error
/// against a much finer step falls about 4x per halving of the step. CPU
/// f64, 24x24 pixels, so the only error left is the quadrature's.
#[test]
fn rsc_quadrature_converges_at_second_order() {
    let mut scene = common::shipped("marschner.toml");
    scene.camera.projection = precast::camera::Projection::Orthographic { height: 40.0 };
    let mut r = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    let o = |step| RenderOptions {
        method: Method::Rsc,
        step,
        width: 24,
        height: 24,
        ..RenderOptions::default()
    };
    let reference = r.render(&scene.camera, &o(0.0125)).unwrap().image;
    let err: Vec<f64> = [0.2, 0.1, 0.05]
        .iter()
        .map(|&s| common::rms_f(&r.render(&scene.camera, &o(s)).unwrap().image, &reference))
        .collect();
    for w in err.windows(2) {
        let ratio = w[0] / w[1];
        // The reference's own error (step 0.0125) is 1/16 of the 0.05 error,
        // which bends the last ratio towards 4 * 16/17 * ... : accept 3.3..4.7.
        assert!(
            (3.3..4.7).contains(&ratio),
            "error ratio {ratio} (errors {err:?})"
        );
    }
}
