//! Per-pixel refinement: a first pass at `refine` times the budget E, the
//! a posteriori estimate of every pixel from its own samples, and a
//! second pass, at E, over the list of pixels whose estimate exceeds E
//! (`RenderOptions::refine`, docs/design.md, "Refinement"). CPU and GPU
//! make the same decisions from the same estimates; the GPU renders the
//! list in its own dispatches.

mod common;

use common::{assert_validation_clean, ctx, shipped};
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};

fn pixel(e: f64, refine: f64, size: u32) -> RenderOptions {
    RenderOptions {
        method: Method::Adaptive,
        pixel_error: Some(e),
        refine,
        width: size,
        height: size,
        ..RenderOptions::default()
    }
}

/// Every refined pixel's estimate is within E, the stats say how many
/// pixels the second pass took, and the render takes fewer samples than
/// one pass at E (the point of it). Jaw and Marschner-Lobb, CPU and GPU.
#[test]
fn refinement_brings_every_estimate_within_the_budget() {
    let ctx = ctx();
    for name in ["jaw.toml", "marschner.toml"] {
        let s = shipped(name);
        for backend in [Backend::Cpu, Backend::Gpu] {
            let gpu = (backend == Backend::Gpu).then(|| ctx.clone());
            let mut r = Renderer::new(&s, backend, gpu).unwrap();
            let one = r.render(&s.camera, &pixel(1.0, 1.0, 40)).unwrap();
            let refined = r.render(&s.camera, &pixel(1.0, 4.0, 40)).unwrap();
            let st = &refined.stats;
            let est = st.error_estimate_max.unwrap();
            assert!(est <= 1.0 + 1e-5, "{name} {backend:?}: estimate {est}");
            let n = st.refined_pixels.unwrap();
            assert!(n > 0, "{name} {backend:?}: nothing refined at 4 E");
            assert_eq!(st.rounds, Some(2));
            assert_eq!(st.refine_factor, Some(4.0));
            assert!((st.refined_share.unwrap() - n as f64 / 1600.0).abs() < 1e-12);
            assert!(
                st.samples < one.stats.samples,
                "{name} {backend:?}: {} samples refined, {} in one pass",
                st.samples,
                one.stats.samples
            );
            // One pass reports no refinement; its bound is within E.
            assert_eq!(one.stats.rounds, None);
            assert!(one.stats.error_bound_max.unwrap() <= 1.0 + 1e-5);
            // The estimate never exceeds the bound (it takes the lower).
            let (b, e) = (
                refined.error_map.as_ref().unwrap(),
                refined.error_estimate.as_ref().unwrap(),
            );
            assert!(b.data.iter().zip(&e.data).all(|(b, e)| e <= b));
        }
    }
    assert_validation_clean(&ctx);
}

/// GPU == CPU for the refined render: the same pixels refined (the
/// estimates are computed in f32 and f64 from the same samples, so a pixel
/// whose estimate is within rounding of E may go either way: at most 1 %
/// of the refined count apart, and never more than 2 pixels), estimates
/// within 0.01 gray level where both backends made the same decision (f32
/// arithmetic on sums of terms of a few gray levels), and images within
/// 0.1 gray level (the GPU-vs-CPU tolerance of the per-pixel mode, here
/// allowing a pixel refined on one side only, whose two renders both hold
/// E but differ by up to their estimates). A refinement factor of 64 at E
/// = 0.25 makes a long list (several dispatches' worth at the minimum
/// tile), on a colour scene too (one walk for three components on the
/// GPU, three renders on the CPU: the CPU refines each component by its
/// own estimate, the GPU by the largest, so only the counts are compared
/// there).
#[test]
fn refined_renders_match_between_gpu_and_cpu() {
    let ctx = ctx();
    for (name, e, refine) in [
        ("jaw.toml", 1.0, 4.0),
        ("head_ct.toml", 0.25, 64.0),
        ("head_ct_colour.toml", 1.0, 4.0),
    ] {
        let s = shipped(name);
        let o = pixel(e, refine, 40);
        let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
        let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        let a = c.render(&s.camera, &o).unwrap();
        let b = g.render(&s.camera, &o).unwrap();
        let (na, nb) = (
            a.stats.refined_pixels.unwrap(),
            b.stats.refined_pixels.unwrap(),
        );
        eprintln!("{name} E {e} refine {refine}: refined CPU {na} GPU {nb}");
        let apart = na.abs_diff(nb);
        if name.contains("colour") {
            assert!(apart <= (na.max(nb) / 10).max(2), "{name}: {na} vs {nb}");
            continue;
        }
        assert!(apart <= (na.max(nb) / 100).max(2), "{name}: {na} vs {nb}");
        let (ea, eb) = (
            a.error_estimate.as_ref().unwrap(),
            b.error_estimate.as_ref().unwrap(),
        );
        let mut differ = 0;
        for i in 0..ea.data.len() {
            let d = (ea.data[i] - eb.data[i]).abs();
            let i_d = (a.image.data[i] - b.image.data[i]).abs();
            if d > 0.01 {
                // A pixel refined on one side only.
                differ += 1;
                assert!(ea.data[i].max(eb.data[i]) as f64 <= e * (1.0 + 1e-5));
            }
            assert!(
                i_d <= 0.1,
                "{name} pixel {i}: {} vs {}",
                a.image.data[i],
                b.image.data[i]
            );
        }
        assert!(
            differ as u64 <= apart.max(2),
            "{name}: {differ} estimates differ"
        );
    }
    assert_validation_clean(&ctx);
}

/// A refinement factor out of range is refused, naming the option and
/// the value, before anything renders.
#[test]
fn bad_refinement_factors_are_refused() {
    for bad in [0.5, 0.0, -2.0, 65.0, f64::NAN, f64::INFINITY] {
        let o = pixel(1.0, bad, 8);
        let msg = o.validate().unwrap_err();
        assert!(
            msg.contains("refinement factor") && msg.contains("1..=64"),
            "{bad}: {msg}"
        );
    }
    assert!(pixel(1.0, 1.0, 8).validate().is_ok());
    assert!(pixel(1.0, 64.0, 8).validate().is_ok());
}
