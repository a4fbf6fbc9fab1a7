//! Bricked rendering on one device (`gpu::renderer::bricked`): a memory
//! budget that forces at least 8 bricks gives the unbricked render for
//! every method and the per-pixel mode (its error map too), orthographic,
//! perspective and from inside the volume, with early ray termination on;
//! the attribute pass over bricks gives the whole pass's bytes; a budget
//! too small for one brick is a clear error; rays the driver's loop limit
//! cuts short render again in bricks, and a cut no brick can mend is an
//! error, never a short image.
//!
//! Tolerances: 1/256 gray level at every pixel for intensity
//! (a 16-bit PNG resolves it); transmittance within 1e-6 and depth within
//! 1e-4 world units (f32 rounding of values of order 1 and 100). The
//! bricked passes do the whole render's arithmetic in its order, so the
//! differences measured are 0; sample counts must be equal exactly (no
//! sample moves at a brick face).

mod common;

use precast::gpu::{Context, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::scene::Scene;

/// A budget under which the plan has at least `min` bricks.
fn budget_for(ctx: &Context, r: &GpuRenderer, opts: &RenderOptions, min: usize) -> u64 {
    let b = r
        .budget_for_bricks(opts, min)
        .unwrap_or_else(|| panic!("no budget gives {min} bricks for {:?}", opts.method));
    ctx.limit_device_memory(b);
    assert!(r.plan_bricks(opts).unwrap().len() >= min);
    b
}

fn compare(scene: &Scene, opts: &RenderOptions, label: &str) {
    compare_at(scene, opts, label, 8, None);
}

fn compare_at(
    scene: &Scene,
    opts: &RenderOptions,
    label: &str,
    min_bricks: usize,
    tile: Option<u32>,
) {
    let ctx = common::own_ctx();
    let mut r = GpuRenderer::new(&ctx, &scene.volume).unwrap();
    r.knobs_mut().tile = tile;
    let whole = r.render(&scene.camera, &scene.transfer, opts).unwrap();
    assert_eq!(
        whole.stats.bricks, None,
        "{label}: the whole render is not bricked"
    );
    let budget = budget_for(&ctx, &r, opts, min_bricks);
    let bricked_opts = RenderOptions {
        memory_budget: Some(budget),
        ..opts.clone()
    };
    let bricked = r
        .render(&scene.camera, &scene.transfer, &bricked_opts)
        .unwrap_or_else(|e| panic!("{label}: {e}"));
    let n = bricked.stats.bricks.unwrap_or(0);
    assert!(n >= min_bricks as u32, "{label}: {n} bricks");
    let peak = bricked.stats.device_bytes_peak.unwrap_or(u64::MAX);
    assert!(peak <= budget, "{label}: peak {peak} > budget {budget}");
    let max = |a: &[f32], b: &[f32]| {
        a.iter()
            .zip(b)
            .map(|(&x, &y)| if x == y { 0.0 } else { (x - y).abs() })
            .fold(0.0f32, f32::max)
    };
    let di = max(&whole.image.data, &bricked.image.data);
    let dt = max(&whole.transmittance.data, &bricked.transmittance.data);
    let dd = max(&whole.depth.data, &bricked.depth.data);
    assert!(di <= 1.0 / 256.0, "{label}: intensity differs by {di}");
    assert!(dt <= 1e-6, "{label}: transmittance differs by {dt}");
    assert!(dd <= 1e-4, "{label}: depth differs by {dd}");
    assert_eq!(
        (
            whole.stats.samples,
            whole.stats.scr_samples,
            whole.stats.segments
        ),
        (
            bricked.stats.samples,
            bricked.stats.scr_samples,
            bricked.stats.segments
        ),
        "{label}: sample counts"
    );
    // Something to compare: samples, or (every ray stopping at once) the
    // bound of the residual.
    assert!(
        whole.stats.samples > 0 || whole.stats.error_bound_max.unwrap_or(0.0) > 0.0,
        "{label}: nothing rendered"
    );
    match (&whole.error_map, &bricked.error_map) {
        (None, None) => {}
        (Some(w), Some(b)) => {
            let de = max(&w.data, &b.data);
            assert!(de <= 1.0 / 256.0, "{label}: error map differs by {de}");
            assert_eq!(
                (whole.stats.error_bound_max, whole.stats.error_bound_over),
                (
                    bricked.stats.error_bound_max,
                    bricked.stats.error_bound_over
                ),
                "{label}: error bound summary"
            );
        }
        _ => panic!("{label}: an error map on one side only"),
    }
    common::assert_validation_clean(&ctx);
}

fn opts(method: Method, size: (u32, u32)) -> RenderOptions {
    RenderOptions {
        method,
        width: size.0,
        height: size.1,
        step: 0.5,
        ..RenderOptions::default()
    }
}

#[test]
fn bricked_renders_equal_whole_renders_orthographic() {
    let sc = common::shipped("jaw.toml");
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        compare(&sc, &opts(m, (40, 32)), &format!("jaw {m:?}"));
    }
    // (SC)R from the plain textures, and the adaptive caster at R16.
    let plain = RenderOptions {
        scr_cells: false,
        ..opts(Method::Scr, (40, 32))
    };
    compare(&sc, &plain, "jaw scr plain");
    let r16 = RenderOptions {
        tau_sigma_format: precast::params::TexFormat::R16,
        ..opts(Method::Adaptive, (40, 32))
    };
    compare(&sc, &r16, "jaw adaptive r16");
    // Tiles whose edge is no multiple of the workgroup (a test knob): no
    // pixel of a brick's pass may be composited twice.
    for m in [Method::Rsc, Method::Adaptive] {
        compare_at(
            &sc,
            &opts(m, (80, 64)),
            &format!("jaw {m:?} tile 36"),
            8,
            Some(36),
        );
    }
}

#[test]
fn bricked_renders_equal_whole_renders_perspective_and_inside() {
    let sc = common::shipped("head_ct.toml");
    for m in [Method::Rsc, Method::Adaptive] {
        compare(&sc, &opts(m, (32, 32)), &format!("head_ct {m:?}"));
    }
    // A walk-through: the eye inside the volume, rays leaving it in every
    // direction, so the bricks' view order matters.
    let mut inside = common::shipped("head_ct.toml");
    let c = inside.camera.target;
    inside.camera.eye = c + (inside.camera.eye - c) * 0.05;
    inside.camera.projection = precast::camera::Projection::Perspective { fov_y: 100.0 };
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        compare(
            &inside,
            &opts(m, (32, 32)),
            &format!("head_ct inside {m:?}"),
        );
    }
    // The view that showed the casters' early termination depending on
    // the neighbouring pixels of a SIMD group (llvmpipe): a brick's tiles
    // start at other pixels, so the groups differ; its results must not.
    let mut small = common::shipped("marschner.toml");
    let c = small.camera.target;
    small.camera.eye = c + (small.camera.eye - c) * 0.05;
    small.camera.projection = precast::camera::Projection::Perspective { fov_y: 100.0 };
    compare(
        &small,
        &opts(Method::Adaptive, (32, 32)),
        "marschner inside adaptive",
    );
}

#[test]
fn bricked_per_pixel_renders_equal_whole_renders() {
    // (E = 20000: the termination threshold is above 1, so rays stop
    // before their first sample and the bound is their residual: counted
    // once, in the brick where the ray begins.)
    for (name, e) in [
        ("jaw.toml", 1.0),
        ("head_ct.toml", 0.5),
        ("jaw.toml", 20000.0),
    ] {
        let sc = common::shipped(name);
        // One pass (refine = 1): a bricked render makes one pass at E (the
        // estimate behind refinement does not travel from brick to brick),
        // so this is the whole render it equals.
        let o = RenderOptions {
            pixel_error: Some(e),
            refine: 1.0,
            ..opts(Method::Adaptive, (32, 32))
        };
        compare(&sc, &o, &format!("{name} per-pixel E = {e}"));
    }
}

#[test]
fn bricked_attribute_pass_gives_the_whole_pass_bytes() {
    for (name, pixel) in [("jaw.toml", None), ("marschner.toml", Some(1.0))] {
        let sc = common::shipped(name);
        let ctx = common::own_ctx();
        let o = RenderOptions {
            pixel_error: pixel,
            ..opts(Method::Adaptive, (16, 16))
        };
        let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
        let whole = r.read_attributes(&sc.camera, &sc.transfer, &o).unwrap();
        let budget = budget_for(&ctx, &r, &o, 8);
        let bricked_opts = RenderOptions {
            memory_budget: Some(budget),
            ..o.clone()
        };
        let bricked = r
            .read_attributes(&sc.camera, &sc.transfer, &bricked_opts)
            .unwrap();
        assert!(r.plan_bricks(&bricked_opts).unwrap().len() >= 8);
        assert_eq!(whole.attr, bricked.attr, "{name}: attribute bytes");
        assert_eq!(whole.tau, bricked.tau, "{name}: voxel tau");
        assert_eq!(whole.sigma, bricked.sigma, "{name}: voxel sigma");
        assert_eq!(whole.d, bricked.d, "{name}: D(c)");
        assert!(
            whole.attr.iter().any(|&a| a != whole.attr[0]),
            "{name}: uniform attributes"
        );
        common::assert_validation_clean(&ctx);
    }
}

#[test]
fn budgets_too_small_for_one_brick_are_clear_errors() {
    let sc = common::shipped("jaw.toml");
    let ctx = common::own_ctx();
    let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let tiny = RenderOptions {
        memory_budget: Some(8 << 10),
        ..opts(Method::Adaptive, (16, 16))
    };
    let e = r
        .render(&sc.camera, &sc.transfer, &tiny)
        .unwrap_err()
        .to_string();
    for want in [
        "memory budget of 0.01 MiB is too small",
        "ghost layers",
        "7x7x7 voxels",
    ] {
        assert!(e.contains(want), "{e}");
    }
    // The renderer is still usable: a render that fits runs whole again.
    let fits = RenderOptions {
        memory_budget: Some(1 << 30),
        ..opts(Method::Adaptive, (16, 16))
    };
    let ok = r.render(&sc.camera, &sc.transfer, &fits).unwrap();
    assert_eq!(ok.stats.bricks, None);
    common::assert_validation_clean(&ctx);
}

/// A `--brick` part of a volume that does not fit the device is itself
/// rendered in bricks, within its slab: the 4 parts, each in at least 2
/// bricks, composite (front to back by entry) to the single render
/// without early termination within 1/256 gray level at every pixel.
#[test]
fn parts_of_a_bricked_volume_composite_to_the_whole() {
    use precast::batch::Shard;
    use precast::brick::Brick;
    let sc = common::shipped("head_ct.toml");
    let ctx = common::own_ctx();
    let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    for m in [Method::Rsc, Method::Adaptive] {
        let o = RenderOptions {
            ert_residual: 0.0,
            ..opts(m, (32, 32))
        };
        let whole = r.render(&sc.camera, &sc.transfer, &o).unwrap();
        let mut parts = Vec::new();
        for index in 0..4 {
            let part = Brick::for_view(&sc.volume, &sc.camera, Shard { index, count: 4 }).unwrap();
            let po = RenderOptions {
                brick: Some(part),
                ..o.clone()
            };
            let budget = budget_for(&ctx, &r, &po, 2);
            let p = r
                .render(
                    &sc.camera,
                    &sc.transfer,
                    &RenderOptions {
                        memory_budget: Some(budget),
                        ..po
                    },
                )
                .unwrap();
            assert!(p.stats.bricks.unwrap_or(0) >= 2, "{m:?} part {index}");
            ctx.limit_device_memory(u64::MAX);
            parts.push(p);
        }
        let worst = precast::render::Rendered::composite_parts(&parts)
            .iter()
            .zip(&whole.image.data)
            .map(|(&v, &w)| (v - f64::from(w)).abs())
            .fold(0.0f64, f64::max);
        assert!(worst <= 1.0 / 256.0, "{m:?}: parts differ by {worst}");
    }
    common::assert_validation_clean(&ctx);
}

/// llvmpipe ends every loop of an invocation after 65535 iterations in
/// all. A render whose rays it cut short where more than 1/256 gray level
/// was left renders again in bricks of half the edge, each dispatch taking
/// only the samples inside one box, so a fine step still gives the whole
/// image: R(SC) of the head CT at 16x16 and step 0.0025 (~20000 samples a
/// ray; step 0.01, ~5000, renders whole) equals the f64 CPU render within
/// the GPU-vs-CPU bound (tests/gpu_vs_cpu.rs: f32 against f64, at most one
/// 8-bit level, RMS below 0.1). With the retries turned off (the test
/// knob) it is an error naming the rays, and so is every plan of 2 to 8
/// bricks that still cuts a ray where what it left could show, judged
/// where it was cut (the bricks behind lower the transmittance a ray ends
/// with): each such render is refused or equals the CPU's, never short. A
/// driver without the limit renders all of them whole.
#[test]
fn rays_the_driver_cuts_short_render_in_bricks() {
    use precast::render::{Backend, Renderer};
    let ctx = common::own_ctx();
    let llvmpipe = ctx.device_name().contains("llvmpipe");
    let scene = common::shipped("head_ct.toml");
    let mut g = GpuRenderer::new(&ctx, &scene.volume).unwrap();
    let mut c = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    let o = |step: f64| RenderOptions {
        method: Method::Rsc,
        step,
        width: 16,
        height: 16,
        ert_residual: 0.0,
        pixel_error: None,
        ..scene.render.clone()
    };
    let coarse = g.render(&scene.camera, &scene.transfer, &o(0.01)).unwrap();
    assert_eq!(coarse.stats.bricks, None, "step 0.01 renders whole");
    let cpu = c.render(&scene.camera, &o(0.0025)).unwrap();
    let matches_cpu = |r: &precast::render::Rendered, label: &str| {
        let (rms, max) = common::diff_u8(&r.image, &cpu.image);
        assert!(
            rms < 0.1 && max <= 1,
            "{label} against CPU: rms {rms} max {max}"
        );
        // ceil(L / step) per ray, L in f32 against f64: at most one apart.
        let (gs, cs) = (r.stats.samples as f64, cpu.stats.samples as f64);
        assert!((gs - cs).abs() <= 256.0, "{label}: {gs} vs {cs} samples");
    };
    let fine = g
        .render(&scene.camera, &scene.transfer, &o(0.0025))
        .unwrap();
    if llvmpipe {
        assert!(
            fine.stats.bricks.is_some_and(|n| n > 1),
            "{:?}",
            fine.stats.bricks
        );
    }
    matches_cpu(&fine, "retried in bricks");
    // Each retry's bricks are shorter than the attempt's before (never the
    // same plan again), the first cut attempt being the whole volume.
    let ghosts = 2 * precast::layout::GHOST;
    let whole = scene.volume.dims().into_iter().max().unwrap() + ghosts;
    let strictly_shorter = |cuts: &[u32], label: &str| {
        assert!(
            cuts.windows(2).all(|w| w[1] < w[0]),
            "{label}: every retry halves the brick just cut: {cuts:?}"
        );
    };
    if llvmpipe {
        assert_eq!(fine.stats.loop_limit_cuts.first(), Some(&whole));
        strictly_shorter(&fine.stats.loop_limit_cuts, "whole");
    }
    // The renderer renders whole again afterwards.
    let again = g.render(&scene.camera, &scene.transfer, &o(0.01)).unwrap();
    assert_eq!(again.stats.bricks, None);
    assert_eq!(again.image.data, coarse.image.data);

    g.knobs_mut().min_loop_brick_edge = u32::MAX;
    let refused = g.render(&scene.camera, &scene.transfer, &o(0.0025));
    if llvmpipe {
        let e = refused.expect_err("cut short on llvmpipe").to_string();
        assert!(e.contains("65535") && e.contains("of 256 rays"), "{e}");
    } else {
        assert!(refused.is_ok());
    }
    let mut outcomes = Vec::new();
    for min in [2, 4, 8] {
        let budget = g
            .budget_for_bricks(&o(0.0025), min)
            .expect("a budget for the bricks");
        let bricked = RenderOptions {
            memory_budget: Some(budget),
            ..o(0.0025)
        };
        match g.render(&scene.camera, &scene.transfer, &bricked) {
            Ok(r) => {
                matches_cpu(&r, &format!("{min} bricks"));
                outcomes.push(format!("{min}: rendered"));
            }
            Err(e) => {
                let e = e.to_string();
                assert!(e.contains("65535"), "{min} bricks: {e}");
                outcomes.push(format!("{min}: refused"));
            }
        }
    }
    eprintln!("forced bricks without retries: {outcomes:?}");
    // With retries, a render already in bricks renders too, and each retry
    // halves the bricks just cut, not the whole volume's edge (which plans
    // the same bricks again where they are already shorter than half of
    // it: the 8 bricks here).
    g.knobs_mut().min_loop_brick_edge = precast::gpu::MIN_LOOP_BRICK_EDGE;
    for min in [2, 4, 8] {
        let bricked = RenderOptions {
            memory_budget: g.budget_for_bricks(&o(0.0025), min),
            ..o(0.0025)
        };
        let r = g.render(&scene.camera, &scene.transfer, &bricked).unwrap();
        matches_cpu(&r, &format!("{min} bricks, retried"));
        let cuts = &r.stats.loop_limit_cuts;
        if llvmpipe {
            // Refused above without retries: cut first in its own bricks.
            assert!(
                cuts.first().is_some_and(|&c| c < whole),
                "{min} bricks: cut at {cuts:?}"
            );
        }
        strictly_shorter(cuts, &format!("{min} bricks"));
        eprintln!("{min} bricks: cut at {cuts:?}");
    }
    common::assert_validation_clean(&ctx);
}

/// A bar given to the renderer steps once per brick pass of a bricked
/// render (what `precast render` shows on a terminal) and is left alone by
/// a whole render: its length is the passes, and it ends full.
#[test]
fn bricked_render_steps_its_progress_bar_per_brick_pass() {
    let sc = common::shipped("jaw.toml");
    let ctx = common::own_ctx();
    let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let o = opts(Method::Adaptive, (24, 24));
    let bar = indicatif::ProgressBar::hidden();
    r.set_progress(Some(bar.clone()));
    r.render(&sc.camera, &sc.transfer, &o).unwrap();
    assert_eq!((bar.length(), bar.position()), (None, 0), "whole render");
    let budget = budget_for(&ctx, &r, &o, 8);
    let bricked = RenderOptions {
        memory_budget: Some(budget),
        ..o
    };
    let out = r.render(&sc.camera, &sc.transfer, &bricked).unwrap();
    let bricks = u64::from(out.stats.bricks.unwrap_or(0));
    // Bricks no ray meets are skipped, so 1 ..= bricks passes (one sweep
    // outside the per-pixel mode).
    let passes = bar.length().unwrap_or(0);
    assert!(
        (1..=bricks).contains(&passes),
        "{passes} passes, {bricks} bricks"
    );
    assert_eq!(bar.position(), passes, "the bar ends full");
    common::assert_validation_clean(&ctx);
}

/// A whole render's attribute pass of many slabs (`attributes::PROGRESS_SLABS`
/// or more; slabs made small here, as a 256^3 volume's are at the default
/// size) steps the bar once per submission: the voxel dispatch and the
/// RMF support check of every slab. The image is the one of default slabs.
#[test]
fn large_attribute_pass_steps_its_progress_bar_per_slab() {
    let sc = common::shipped("jaw.toml");
    let ctx = common::own_ctx();
    let o = opts(Method::Adaptive, (24, 24));
    let mut plain = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let expected = plain.render(&sc.camera, &sc.transfer, &o).unwrap();
    let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let d = sc.volume.dims();
    // One slab per 4-slice workgroup layer.
    r.knobs_mut().attribute_slab_voxels = u64::from(d[0]) * u64::from(d[1]) * 4;
    let slabs = u64::from(d[2].div_ceil(4));
    assert!(slabs >= precast::gpu::passes::attributes::PROGRESS_SLABS as u64);
    let bar = indicatif::ProgressBar::hidden();
    r.set_progress(Some(bar.clone()));
    let out = r.render(&sc.camera, &sc.transfer, &o).unwrap();
    assert_eq!(
        bar.length(),
        Some(2 * slabs),
        "voxel and support submissions"
    );
    assert_eq!(bar.position(), 2 * slabs, "the bar ends full");
    assert_eq!(out.image.data, expected.image.data);
    common::assert_validation_clean(&ctx);
}

/// A projection's bricks carry its running value (the extreme so far, or
/// the mean's partial sum) from brick to brick: every blend, R(SC) and
/// (SC)R values, equals the whole render. A projection under a pixel
/// budget renders whole only, and says so under a budget that would
/// brick it.
#[test]
fn bricked_projections_equal_whole_renders() {
    use precast::blend::Blend;
    let sc = common::shipped("jaw.toml");
    for blend in [Blend::Mip, Blend::Minip, Blend::Average] {
        for m in [Method::Rsc, Method::Scr] {
            let o = RenderOptions {
                blend,
                ..opts(m, (40, 32))
            };
            compare(&sc, &o, &format!("jaw {m:?} {blend:?}"));
        }
    }
    let ctx = common::own_ctx();
    let mut r = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let pixel = RenderOptions {
        blend: Blend::Mip,
        pixel_error: Some(1.0),
        ..opts(Method::Adaptive, (16, 16))
    };
    let small = RenderOptions {
        memory_budget: Some(budget_for(&ctx, &r, &opts(Method::Rsc, (16, 16)), 8)),
        ..pixel
    };
    let e = r
        .render(&sc.camera, &sc.transfer, &small)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("a mip under a pixel budget renders the volume whole"),
        "{e}"
    );
    common::assert_validation_clean(&ctx);
}
