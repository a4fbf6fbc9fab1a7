//! The GPU path against the f64 CPU reference on the shipped scenes, at
//! 64x64, for every method, and the attribute images of the adaptive method.

mod common;

use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};

fn opts(base: &RenderOptions, method: Method, step: f64, eb: f64) -> RenderOptions {
    RenderOptions {
        method,
        step,
        eb,
        width: 64,
        height: 64,
        ..base.clone()
    }
}

/// Renders `scene` with `o` on both backends; returns (RMS, max) in 8-bit levels.
fn compare(scene: &precast::scene::Scene, o: &RenderOptions) -> (f64, u8) {
    let ctx = common::ctx();
    let mut g = Renderer::new(scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    let mut c = Renderer::new(scene, Backend::Cpu, None).unwrap();
    let gi = g.render(&scene.camera, o).unwrap();
    let ci = c.render(&scene.camera, o).unwrap();
    // Sample counts: ceil(L / step) (constant step) or Eq. 12 (adaptive) can
    // land on the other side of an integer when f32 and f64 chord or segment
    // lengths differ in the last digits: at most one subinterval per ray for
    // the constant-step methods, 0.5 % of all samples for the adaptive one.
    let (gs, cs) = (gi.stats.samples as f64, ci.stats.samples as f64);
    let allowed = if o.method == Method::Adaptive {
        5e-3 * cs
    } else {
        (o.width * o.height) as f64
    };
    assert!(
        (gs - cs).abs() <= allowed,
        "{:?}: {gs} vs {cs} samples",
        o.method
    );
    common::assert_validation_clean(&ctx);
    common::diff_u8(&gi.image, &ci.image)
}

// Bounds, the same for every method: the GPU runs the same arithmetic as
// the reference in f32 instead of f64 (trilinear included: the shaders
// filter with texelFetch and f32 weights, not the sampler's fixed-point
// weights). A pixel moves by ~1e-5 relative, so 8-bit values differ only
// where the f64 value sits that close to a rounding boundary: at most 1
// level anywhere, RMS below 0.1 (i.e. under 1 % of pixels off by one).

/// Prints and checks one comparison against the bound above.
fn assert_within_f32_bound(what: &str, (rms, max): (f64, u8)) {
    eprintln!("{what}: rms {rms:.4} max {max}");
    assert!(rms < 0.1 && max <= 1, "{what}: rms {rms} max {max}");
}

/// R(SC) on Marschner-Lobb and the jaw.
#[test]
fn rsc_gpu_matches_cpu() {
    for name in ["marschner.toml", "jaw.toml"] {
        let s = common::shipped(name);
        for step in [1.0, 0.25] {
            let d = compare(&s, &opts(&s.render, Method::Rsc, step, 0.0));
            assert_within_f32_bound(&format!("{name} R(SC) step {step}"), d);
        }
    }
}

/// (SC)R on Marschner-Lobb and the jaw, from the cell-gathered R8 tau/sigma
/// (the default), from the plain R8 textures, and at R16 (where there are
/// no cells); same bound. The GPU's two R8 layouts differ only in the order
/// of the f32 trilinear sums, so they must also agree with each other
/// within the same bound.
#[test]
fn scr_gpu_matches_cpu() {
    let ctx = common::ctx();
    for name in ["marschner.toml", "jaw.toml"] {
        let s = common::shipped(name);
        let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        for step in [1.0, 0.25] {
            let o = opts(&s.render, Method::Scr, step, 0.0);
            let d = compare(&s, &o);
            assert_within_f32_bound(&format!("{name} (SC)R step {step}"), d);
            let plain = RenderOptions {
                scr_cells: false,
                ..o.clone()
            };
            let d = compare(&s, &plain);
            assert_within_f32_bound(&format!("{name} (SC)R plain step {step}"), d);
            let r16 = RenderOptions {
                tau_sigma_format: precast::params::TexFormat::R16,
                ..o.clone()
            };
            let d = compare(&s, &r16);
            assert_within_f32_bound(&format!("{name} (SC)R R16 step {step}"), d);
            let a = g.render(&s.camera, &o).unwrap();
            let b = g.render(&s.camera, &plain).unwrap();
            let c = g.render(&s.camera, &r16).unwrap();
            assert_eq!(a.stats.scr_layout.as_deref(), Some("cells"));
            assert_eq!(b.stats.scr_layout.as_deref(), Some("plain"));
            assert_eq!(c.stats.scr_layout.as_deref(), Some("plain"));
            assert_within_f32_bound(
                &format!("{name} (SC)R cells vs plain step {step}"),
                common::diff_u8(&a.image, &b.image),
            );
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Runs change no pixel: constant-step (SC)R from either layout, with its
/// samples taken in runs per cell (RAYCAST_RUNS = 1) and one at a time, at
/// a step where the default is runs (0.25) and one where it is not (1), is
/// the same image bit for bit (the same samples, arithmetic and order).
/// (R(SC) and the adaptive caster always take runs; their GPU-vs-CPU tests
/// cover them.)
#[test]
fn scr_runs_equal_single_samples() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    let mut g = precast::gpu::GpuRenderer::new(&ctx, &s.volume).unwrap();
    for step in [0.25, 1.0] {
        for cells in [true, false] {
            let o = RenderOptions {
                width: 96,
                height: 80,
                scr_cells: cells,
                ..opts(&s.render, Method::Scr, step, 0.0)
            };
            let mut images = Vec::new();
            for runs in [true, false] {
                g.knobs_mut().runs = Some(runs);
                images.push(g.render(&s.camera, &s.transfer, &o).unwrap().image);
            }
            let what = format!("(SC)R step {step}, cells {cells}");
            assert!(
                images[0].data == images[1].data,
                "{what}: runs and single samples differ"
            );
            assert!(
                images[0].data.iter().any(|&v| v > 0.0),
                "{what}: an empty image proves nothing"
            );
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Tiling changes no pixel: every method rendered at 100 x 72 in tiles of
/// 32 and 40 pixels (partial tiles at the right and bottom, several tile
/// origins, each tile's own block order) equals the one-dispatch image bit
/// for bit, since every pixel is a function of its ray alone.
#[test]
fn tiled_renders_equal_one_dispatch() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    // A fresh renderer (and output image) per render, so that a pixel no
    // tile writes cannot keep an earlier render's value.
    let render = |o: &RenderOptions, edge: u32| {
        let mut g = precast::gpu::GpuRenderer::new(&ctx, &s.volume).unwrap();
        g.knobs_mut().tile = Some(edge);
        g.render(&s.camera, &s.transfer, o).unwrap()
    };
    for (m, step) in [
        (Method::Rsc, 0.5),
        (Method::Scr, 0.5),
        (Method::Adaptive, 0.1),
    ] {
        let o = RenderOptions {
            width: 100,
            height: 72,
            ..opts(&s.render, m, step, 1.0)
        };
        let whole = render(&o, precast::gpu::passes::raycast::MAX_TILE);
        for edge in [32, 40] {
            let tiled = render(&o, edge);
            assert_eq!(
                tiled.image.data, whole.image.data,
                "{m:?} in {edge}-pixel tiles"
            );
            assert_eq!(tiled.stats.samples, whole.stats.samples);
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The cell-gathered image holds, texel for texel, what
/// `cpu::scr_cells::gather` (whose layout test is written from the
/// documentation) makes of the GPU's own R8 tau/sigma: a re-layout of
/// bytes, exact. Odd dimensions, so the clamped far faces are covered, and
/// the gather split into z slabs.
#[test]
fn scr_cells_are_the_documented_gather() {
    let ctx = common::ctx();
    let s = small_marschner(8);
    let o = opts(&s.render, Method::Scr, 0.5, 0.0);
    let mut g = precast::gpu::GpuRenderer::new(&ctx, &s.volume).unwrap();
    // Slabs of one workgroup layer (4 slices): several submissions, each
    // offset in z, the last one alone making the image readable.
    g.knobs_mut().attribute_slab_voxels = 13 * 13 * 4;
    let cells = g.read_scr_cells(&s.camera, &s.transfer, &o).unwrap();
    let ga = g.read_attributes(&s.camera, &s.transfer, &o).unwrap();
    let byte = |v: &[f32]| -> Vec<u8> { v.iter().map(|&x| (x * 255.0).round() as u8).collect() };
    let (tau, sigma) = (byte(&ga.tau), byte(&ga.sigma));
    assert!(tau.iter().any(|&b| b > 0) && sigma.iter().any(|&b| b > 0));
    let want = precast::cpu::scr_cells::gather(&tau, &sigma, s.volume.dims());
    assert_eq!(cells.len(), want.len());
    let bad = cells.iter().zip(&want).filter(|(a, b)| a != b).count();
    assert_eq!(bad, 0, "{bad} of {} cells differ", want.len());
    common::assert_validation_clean(&ctx);
}

/// Adaptive method images, same bound. Sample counts can differ where f32
/// segment lengths put Eq. 12 on the other side of an integer.
#[test]
fn adaptive_gpu_matches_cpu() {
    let ctx = common::ctx();
    for name in ["marschner.toml", "jaw.toml"] {
        let s = common::shipped(name);
        for eb in [0.0, 1.0, 10.0] {
            let o = opts(&s.render, Method::Adaptive, 0.1, eb);
            let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
            let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
            let gi = g.render(&s.camera, &o).unwrap();
            let ci = c.render(&s.camera, &o).unwrap();
            let dsamples =
                (gi.stats.samples as f64 - ci.stats.samples as f64).abs() / ci.stats.samples as f64;
            assert_within_f32_bound(
                &format!("{name} adaptive E_b {eb} (samples differ by {dsamples:.2e})"),
                common::diff_u8(&gi.image, &ci.image),
            );
            // Eq. 12 on f32 vs f64 segment lengths and rare RRL boundary
            // cases change a few segments' counts: at most 0.5 % of samples.
            assert!(dsamples < 5e-3, "sample counts differ by {dsamples}");
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The per-pixel mode's early termination spends the budget a ray has
/// left: with and without it the allocation is the same up to where the
/// ray stops (both start from the whole budget E), so on both backends the
/// two images differ at each pixel by at most what the terminated ray's
/// error map counts (its residual is part of it; 1e-3 for f32 rounding),
/// the terminated render's bounds stay within E, and it takes fewer
/// samples on the jaw, whose rays meet opaque surfaces.
#[test]
fn pixel_mode_stops_on_the_budget_left() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    for e in [0.5, 2.0] {
        let mut o = opts(&s.render, Method::Adaptive, 0.1, 1.0);
        o.pixel_error = Some(e);
        // One pass: the termination on the a priori budget left.
        o.refine = 1.0;
        let none = RenderOptions {
            ert_residual: 0.0,
            ..o.clone()
        };
        let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
        for (r, what) in [(&mut g, "gpu"), (&mut c, "cpu")] {
            let t = r.render(&s.camera, &o).unwrap();
            let n = r.render(&s.camera, &none).unwrap();
            assert!(t.stats.ert_on_budget && !n.stats.ert_on_budget);
            assert!(
                t.stats.samples < n.stats.samples,
                "E {e} {what}: {} samples with termination, {} without",
                t.stats.samples,
                n.stats.samples
            );
            let map = t.error_map.as_ref().unwrap();
            for ((a, b), m) in t.image.data.iter().zip(&n.image.data).zip(&map.data) {
                let d = (f64::from(*a) - f64::from(*b)).abs();
                assert!(
                    d <= f64::from(*m) + 1e-3,
                    "E {e} {what}: {a} with termination, {b} without, bound {m}"
                );
            }
            assert_eq!(t.stats.error_bound_over, Some(0.0), "E {e} {what}");
            assert!(t.stats.error_bound_max.unwrap() <= e, "E {e} {what}");
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The per-pixel mode on both backends: images within the f32 bound, the
/// error maps close (the subdivision takes ceilings of f32 and f64 values
/// and the budget carried along a ray follows them, so a pixel's bound
/// moves by a small fraction of the budget: at most 5 % of it at any pixel,
/// a mean difference under 0.5 %), and every bound within the budget.
#[test]
fn pixel_mode_gpu_matches_cpu() {
    let ctx = common::ctx();
    for name in ["marschner.toml", "jaw.toml"] {
        let s = common::shipped(name);
        for e in [0.5, 2.0] {
            let mut o = opts(&s.render, Method::Adaptive, 0.1, 1.0);
            o.pixel_error = Some(e);
            // One pass: the a priori allocation on both (refined renders:
            // tests/refinement.rs).
            o.refine = 1.0;
            let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
            let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
            let gi = g.render(&s.camera, &o).unwrap();
            let ci = c.render(&s.camera, &o).unwrap();
            let dsamples =
                (gi.stats.samples as f64 - ci.stats.samples as f64).abs() / ci.stats.samples as f64;
            assert_within_f32_bound(
                &format!("{name} pixel budget {e} (samples differ by {dsamples:.2e})"),
                common::diff_u8(&gi.image, &ci.image),
            );
            assert!(dsamples < 5e-3, "sample counts differ by {dsamples}");
            let (gm, cm) = (gi.error_map.unwrap(), ci.error_map.unwrap());
            let mut mean = 0.0;
            for (a, b) in gm.data.iter().zip(&cm.data) {
                let d = (f64::from(*a) - f64::from(*b)).abs();
                assert!(d <= 0.05 * e, "{name} E {e}: error bounds {a} vs {b}");
                mean += d / gm.data.len() as f64;
            }
            assert!(
                mean <= 5e-3 * e,
                "{name} E {e}: mean bound difference {mean}"
            );
            for st in [&gi.stats, &ci.stats] {
                assert_eq!(st.error_bound_over, Some(0.0), "{name} E {e}: {st:?}");
                assert!(st.error_bound_max.unwrap() <= e);
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Early ray termination on both backends and every method: the images
/// within the f32 bound of each other, each within its proven residual of
/// the same render without termination (plus the f32 noise of the GPU),
/// with fewer samples where rays meet opaque surfaces. A residual of 0 is
/// no termination: the image is the same bit for bit.
#[test]
fn early_termination_is_within_its_residual() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    for method in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let mut o = opts(&s.render, method, 0.25, 1.0);
        // A residual large enough to end rays early on this scene.
        o.ert_residual = 2.0;
        let none = RenderOptions {
            ert_residual: 0.0,
            ..o.clone()
        };
        let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
        let (gt, gn) = (
            g.render(&s.camera, &o).unwrap(),
            g.render(&s.camera, &none).unwrap(),
        );
        let (ct, cn) = (
            c.render(&s.camera, &o).unwrap(),
            c.render(&s.camera, &none).unwrap(),
        );
        assert_within_f32_bound(
            &format!("{method:?} with termination"),
            common::diff_u8(&gt.image, &ct.image),
        );
        for (t, n, what) in [(&gt, &gn, "gpu"), (&ct, &cn, "cpu")] {
            assert!(
                t.stats.samples < n.stats.samples,
                "{method:?} {what}: {} samples with termination, {} without",
                t.stats.samples,
                n.stats.samples
            );
            for (a, b) in t.image.data.iter().zip(&n.image.data) {
                let d = (f64::from(*a) - f64::from(*b)).abs();
                assert!(d <= o.ert_residual + 1e-3, "{method:?} {what}: {a} vs {b}");
            }
        }
        // Residual 0 on the GPU: no ray ends early (T > 0 throughout here).
        let zero = g.render(&s.camera, &none).unwrap();
        assert_eq!(zero.image.data, gn.image.data);
    }
    common::assert_validation_clean(&ctx);
}

/// Marschner-Lobb at 13^3 with `bits` bits (odd edges: the GPU's 4 x 4
/// volume tiles, 4 x 2 at 16 bits, are padded in x and y), one iso surface
/// at the mid value, one light.
fn small_marschner(bits: u8) -> precast::scene::Scene {
    common::parse(&format!(
        r#"
[volume]
kind = "marschner-lobb"
size = 13
bits = {bits}

[camera]
projection = "orthographic"
eye = [30.0, -55.0, 75.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, 1.0]
height = 22.0

[[iso]]
value = {iso}
opacity = 1.0
thickness = 1.0

[[light]]
direction = [0.4, -0.6, 0.7]
intensity = 1.0
"#,
        iso = if bits == 8 { 127.5 } else { 32767.5 },
    ))
}

/// Volume edges that are not tile edges: Marschner-Lobb at 13^3 (the GPU's
/// 4 x 4 tiles at 8 bits, 4 x 2 at 16, are padded in x and y, and the clamped
/// neighbourhoods at the faces repeat voxels) at both bit depths, every
/// method, same bound as above.
#[test]
fn odd_sized_volumes_gpu_match_cpu() {
    for bits in [8, 16] {
        let s = small_marschner(bits);
        for (m, step, eb) in [
            (Method::Rsc, 0.25, 0.0),
            (Method::Scr, 0.25, 0.0),
            (Method::Adaptive, 0.1, 0.0),
        ] {
            let d = compare(&s, &opts(&s.render, m, step, eb));
            assert_within_f32_bound(&format!("13^3 {bits}-bit {m:?}"), d);
        }
    }
}

/// The shading shaders are specialised per transfer-function shape (iso
/// surface and light counts are specialization constants): other shapes than
/// the shipped scenes' 1 x 1, including no light and the most surfaces and
/// lights allowed, and a change of shape on one GPU renderer (which rebuilds
/// its pipelines), match the reference under the same bound.
#[test]
fn transfer_shapes_gpu_match_cpu() {
    use precast::transfer::{IsoSurface, Light};
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    let iso = |value, opacity| IsoSurface {
        value,
        opacity,
        thickness: 1.5,
    };
    let light = |x, y, z, intensity| Light {
        direction: glam::DVec3::new(x, y, z).normalize(),
        intensity,
    };
    let base = s.transfer.clone();
    let mut shapes = Vec::new();
    let mut t = base.clone();
    t.shading.lights.clear();
    shapes.push(("1 surface, no light", t));
    let mut t = base.clone();
    t.surfaces = vec![
        iso(60.5, 0.3),
        iso(140.5, 0.6),
        iso(190.5, 0.8),
        iso(230.5, 1.0),
    ];
    t.shading.lights = vec![
        light(0.4, -0.6, 0.7, 0.5),
        light(-0.5, 0.2, 0.8, 0.3),
        light(0.0, 1.0, 0.1, 0.2),
        light(0.3, 0.3, -0.9, 0.1),
    ];
    shapes.push(("4 surfaces, 4 lights", t));
    let mut t = base.clone();
    t.surfaces.push(iso(200.5, 0.5));
    t.shading.lights.push(light(-0.5, 0.2, 0.8, 0.4));
    shapes.push(("2 surfaces, 2 lights", t));
    let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    for (what, tf) in shapes {
        let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
        g.set_transfer(tf.clone());
        c.set_transfer(tf);
        for o in [
            opts(&s.render, Method::Rsc, 0.5, 0.0),
            opts(&s.render, Method::Adaptive, 0.1, 1.0),
        ] {
            let gi = g.render(&s.camera, &o).unwrap();
            let ci = c.render(&s.camera, &o).unwrap();
            assert_within_f32_bound(
                &format!("{what} {:?}", o.method),
                common::diff_u8(&gi.image, &ci.image),
            );
            assert!(gi.stats.samples > 0 && gi.image.data.iter().any(|&v| v > 1.0));
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The attribute pass: RMF identical; the D code equal except where D(c)
/// sits within float rounding of a code boundary (counted, at most 0.5 % of
/// voxels and never more than one code apart); voxel tau/sigma within one
/// texel step. Both error models; small slabs and short work-list rows too.
#[test]
fn attribute_images_match_cpu() {
    let ctx = common::ctx();
    for name in ["marschner.toml", "jaw.toml"] {
        let s = common::shipped(name);
        for (model, knob) in [("paper", 0), ("paper", 1), ("pixel", 2)] {
            let mut o = opts(&s.render, Method::Adaptive, 0.1, 1.0);
            if model == "pixel" {
                o.pixel_error = Some(1.0);
            }
            let mut g = precast::gpu::GpuRenderer::new(&ctx, &s.volume).unwrap();
            if knob == 1 {
                // Small slabs: many submissions whose boundaries the RMF
                // support check must read across.
                g.knobs_mut().attribute_slab_voxels = 3 * 4096;
            }
            if knob == 2 {
                // Work-list rows of 3 groups (192 regions): the list takes
                // many rows, the last one part-filled.
                g.knobs_mut().attribute_list_row = 3;
            }
            let ga = g.read_attributes(&s.camera, &s.transfer, &o).unwrap();
            let ca =
                precast::cpu::attributes::compute(s.volume.whole().unwrap(), &s.transfer, &o, true);
            let mut code_diff = 0usize;
            let mut rmf_diff = 0usize;
            let mut explained = 0usize;
            for i in 0..ca.attr.len() {
                let (cs, _) = precast::attributes::unpack_attribute(ca.attr[i]);
                let (gs, _) = precast::attributes::unpack_attribute(ga.attr[i]);
                rmf_diff += (cs != gs) as usize;
                let (cc, gc) = (ca.attr[i], ga.attr[i]);
                if cc != gc {
                    code_diff += 1;
                    assert!(cc.abs_diff(gc) == 1, "voxel {i}: code {cc} vs {gc}");
                    // D within 1e-3 relative of the value that separates
                    // the two codes (the lower code's D: codes round up).
                    let boundary = precast::attributes::decode_d(cc.min(gc));
                    let d = ca.d[i] as f64;
                    // Demoted regions (own D = 0) take the largest D of
                    // their 3^3 neighbourhood, and in the per-pixel mode
                    // every R(SC) region that of itself and its face
                    // neighbours; check those instead (which of the two a
                    // region took the final bytes do not say).
                    let dims = s.volume.dims();
                    let near = |d: f64| (d - boundary).abs() <= 1e-3 * boundary.max(1e-30);
                    let is_near = if model == "pixel" {
                        near(neighbourhood_max(&ca.d, dims, i, false))
                            || near(neighbourhood_max(&ca.d, dims, i, true))
                    } else if d == 0.0 {
                        near(neighbourhood_max(&ca.d, dims, i, false))
                    } else {
                        near(d)
                    };
                    if is_near {
                        explained += 1;
                    }
                }
            }
            let n = ca.attr.len();
            eprintln!("{name} {model}: RMF differs at {rmf_diff}, D code at {code_diff} ({explained} within rounding of a boundary) of {n}");
            assert_eq!(
                explained, code_diff,
                "{name} {model}: a D code differs away from a code boundary"
            );
            assert_eq!(rmf_diff, 0, "{name} {model}: RMF must be identical");
            // The support pass's largest byte (which sizes the ray-casting
            // tiles) is the largest in the image it wrote.
            let largest = ga.attr.iter().copied().max();
            assert_eq!(g.max_code(), largest, "{name} {model}: largest byte");
            assert!(
                code_diff * 200 <= n,
                "{name} {model}: {code_diff} code differences"
            );
            let step = match o.tau_sigma_format {
                precast::params::TexFormat::R8 => 1.0 / 255.0,
                precast::params::TexFormat::R16 => 1.0 / 65535.0,
                precast::params::TexFormat::R32f => 1e-6,
            };
            for i in 0..n {
                assert!(
                    (ga.tau[i] as f64 - ca.voxels.tau[i]).abs() <= step * 1.01,
                    "tau at {i}"
                );
                assert!(
                    (ga.sigma[i] as f64 - ca.voxels.sigma[i]).abs() <= step * 1.01,
                    "sigma at {i}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The 16-bit, anisotropic, perspective path (the whole head CT) on both
/// backends, every method, same bound as above.
#[test]
fn head_ct_16_bit_perspective_gpu_matches_cpu() {
    let s = common::shipped("head_ct.toml");
    assert_eq!(s.volume.bits(), 16);
    for (m, step) in [
        (Method::Rsc, 0.5),
        (Method::Scr, 0.5),
        (Method::Adaptive, 0.5),
    ] {
        let o = RenderOptions {
            width: 48,
            height: 48,
            ..opts(&s.render, m, step, 1.0)
        };
        assert_within_f32_bound(&format!("head_ct {m:?}"), compare(&s, &o));
    }
}

/// Determinism: the same render twice on the same device is bit-identical.
#[test]
fn renders_are_deterministic() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    let mut r = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let o = opts(&s.render, Method::Adaptive, 0.1, 1.0);
    let a = r.render(&s.camera, &o).unwrap().image;
    let mut r2 = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let b = r2.render(&s.camera, &o).unwrap().image;
    assert!(
        a.data
            .iter()
            .zip(&b.data)
            .all(|(x, y)| x.to_bits() == y.to_bits()),
        "renders differ"
    );
    common::assert_validation_clean(&ctx);
}

/// Largest value of `d` over the 3^3 voxels around voxel `i` (clamped), or
/// with `faces` over voxel `i` and its six face neighbours.
fn neighbourhood_max(d: &[f32], dims: [u32; 3], i: usize, faces: bool) -> f64 {
    let [nx, ny, nz] = dims.map(|v| v as i64);
    let (x, y, z) = (i as i64 % nx, (i as i64 / nx) % ny, i as i64 / (nx * ny));
    let mut m = 0.0f64;
    for dz in -1i64..=1 {
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if faces && dx.abs() + dy.abs() + dz.abs() > 1 {
                    continue;
                }
                let j = (x + dx).clamp(0, nx - 1)
                    + nx * ((y + dy).clamp(0, ny - 1) + ny * (z + dz).clamp(0, nz - 1));
                m = m.max(d[j as usize] as f64);
            }
        }
    }
    m
}
