//! The per-pixel mode keeps its promise on the shipped scenes: against
//! R(SC) at step 0.01 without early termination (the paper's reference,
//! whose own quadrature error is far below these budgets), at least 99.9 %
//! of the pixels are within the budget E, and the error map is at least the
//! actual error at 99.9 % of the pixels, for E = 0.5, 1 and 2 gray levels
//! (float images, GPU, small images; Marschner-Lobb, the jaw, the head CT
//! and the Shepp-Logan benchmark volume; `precast bench` reports 256^2).
//! This holds for the default render, one pass at E, whose every bound is
//! within E, and for a refined one (`refine` = 4: a first pass at 4 E
//! whose estimate picks the pixels rendered again at E), whose every
//! pixel has its estimate within E and its a priori bound within 4 E.
//!
//! Why 99.9 % and not every pixel: the error model is the leading term of
//! the quadrature error with derivatives estimated from Haar coefficients
//! at four samples per voxel, and the constant regions are the paper's
//! (all Haar coefficients zero at those samples): a surface thinner than
//! the sub-sample spacing can fall between them, a miss no bound on the
//! quadrature sees (measured at 256^2: 0.02-0.05 % of pixels outside E, up
//! to 0.1 % where the map is below the error; docs/design.md, "Error
//! model").

mod common;

use common::{assert_validation_clean, ctx, shipped};
use precast::gpu::GpuRenderer;
use precast::params::{Method, RenderOptions};

/// (fraction of pixels within `e` of `reference`, fraction where the
/// error map is at least the actual error).
fn coverage(reference: &[f32], image: &[f32], map: &[f32], e: f64) -> (f64, f64) {
    let n = reference.len() as f64;
    let within = reference
        .iter()
        .zip(image)
        .filter(|(r, a)| (f64::from(**r) - f64::from(**a)).abs() <= e)
        .count() as f64
        / n;
    // f32 images: allow the f32 rounding of values up to 255.
    let covered = reference
        .iter()
        .zip(image)
        .zip(map)
        .filter(|((r, a), m)| (f64::from(**r) - f64::from(**a)).abs() <= f64::from(**m) + 1e-4)
        .count() as f64
        / n;
    (within, covered)
}

#[test]
fn pixels_stay_within_the_budget_of_the_reference() {
    let ctx = ctx();
    // The benchmark volume too, whole (256^3: its attribute pass and the
    // step-0.01 reference are the costly part, hence the smaller image).
    for (name, size) in [
        ("marschner.toml", 80),
        ("jaw.toml", 80),
        ("head_ct.toml", 64),
        ("shepp_logan.toml", 48),
    ] {
        let s = shipped(name);
        let mut g = GpuRenderer::new(&ctx, &s.volume).unwrap();
        let base = RenderOptions {
            width: size,
            height: size,
            ..s.render.clone()
        };
        let reference = g
            .render(
                &s.camera,
                &s.transfer,
                &RenderOptions {
                    method: Method::Rsc,
                    step: 0.01,
                    ert_residual: 0.0,
                    ..base.clone()
                },
            )
            .unwrap();
        for (e, refine) in [(0.5, 1.0), (1.0, 1.0), (2.0, 1.0), (1.0, 4.0)] {
            let o = RenderOptions {
                method: Method::Adaptive,
                pixel_error: Some(e),
                refine,
                ..base.clone()
            };
            let r = g.render(&s.camera, &s.transfer, &o).unwrap();
            let map = r
                .error_map
                .as_ref()
                .expect("the per-pixel mode returns its error map");
            let (within, covered) = coverage(&reference.image.data, &r.image.data, &map.data, e);
            eprintln!(
                "{name} E {e} refine {refine}: {:.3} % within, map covers {:.3} %, {:.1} samples/ray",
                100.0 * within,
                100.0 * covered,
                r.stats.mean_samples_per_ray
            );
            assert!(
                within >= 0.999,
                "{name} E {e}: only {:.3} % within",
                100.0 * within
            );
            assert!(
                covered >= 0.999,
                "{name} E {e}: the map covers only {:.3} %",
                100.0 * covered
            );
            if refine == 1.0 {
                // Each pixel's bound stays within its budget (no segment
                // hit the cap on these scenes).
                assert_eq!(r.stats.error_bound_over, Some(0.0));
            } else {
                // Every pixel's estimate within E (f32), every bound within
                // the first pass's budget.
                let est = r.stats.error_estimate_max.unwrap();
                assert!(est <= e * (1.0 + 1e-5), "{name} E {e}: estimate {est}");
                let bound = r.stats.error_bound_max.unwrap();
                assert!(
                    bound <= refine * e * (1.0 + 1e-5),
                    "{name} E {e}: bound {bound}"
                );
            }
        }
    }
    assert_validation_clean(&ctx);
}

/// A larger budget takes fewer samples, and the bound follows the budget:
/// the samples fall monotonically from E = 0.25 to 4 on the jaw, and the
/// largest bound of a pixel is between a quarter of the budget and the
/// budget (the subdivision spends nearly all of it on the rays that use
/// most). One pass (`refine` = 1): the a priori allocation alone.
#[test]
fn the_budget_buys_samples() {
    let ctx = ctx();
    let s = shipped("jaw.toml");
    let mut g = GpuRenderer::new(&ctx, &s.volume).unwrap();
    let mut last = u64::MAX;
    for e in [0.25, 0.5, 1.0, 2.0, 4.0] {
        let o = RenderOptions {
            method: Method::Adaptive,
            pixel_error: Some(e),
            refine: 1.0,
            width: 48,
            height: 48,
            ..s.render.clone()
        };
        let r = g.render(&s.camera, &s.transfer, &o).unwrap();
        assert!(r.stats.samples < last, "E {e}: {} samples", r.stats.samples);
        last = r.stats.samples;
        let max = r.stats.error_bound_max.unwrap();
        assert!(max <= e && max >= 0.25 * e, "E {e}: largest bound {max}");
    }
    // One attribute pass served all five budgets.
    assert_eq!(g.attribute_passes, 1);
    assert_validation_clean(&ctx);
}
