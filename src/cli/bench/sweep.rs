//! `precast bench`'s scaling rows: R(SC) and the adaptive method on
//! Marschner-Lobb volumes as the image grows (a 32^3 volume at N^2 pixels)
//! and as the volume grows (N^3 at 256^2), with the fitted exponent of time
//! in N per axis and method.

use anyhow::Result;
use serde::Serialize;

use precast::gpu::{Context, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::scene::Scene;

use super::{loglog_slope, timed, Report};

/// How one pass scales with image size or volume size.
#[derive(Serialize)]
pub struct ScalingRow {
    /// "image" (Marschner 32^3, N x N pixels) or "volume" (Marschner N^3, 256^2 pixels).
    axis: String,
    n: u32,
    method: String,
    gpu_ms: f64,
    samples_per_s: f64,
    samples_per_ray: f64,
    attribute_ms: Option<f64>,
}

/// Image-size and volume-size sweeps of R(SC) (step 0.5) and the adaptive
/// method (E_b = 1) on Marschner-Lobb volumes.
pub fn run(
    ctx: &std::sync::Arc<Context>,
    base: &Scene,
    quick: bool,
    rep: &mut Report,
) -> Result<()> {
    let images: &[u32] = if quick {
        &[128, 256]
    } else {
        &[128, 256, 512, 1024]
    };
    let volumes: &[u32] = if quick {
        &[32, 64]
    } else {
        &[32, 64, 128, 256]
    };
    let methods = [(Method::Rsc, 0.5, 0.0), (Method::Adaptive, 0.1, 1.0)];
    let run_one = |axis: &str, n: u32, sc: &Scene, size: u32, rep: &mut Report| -> Result<()> {
        let mut r = GpuRenderer::new(ctx, &sc.volume)?;
        for (m, step, eb) in methods {
            let o = RenderOptions {
                method: m,
                step,
                eb,
                width: size,
                height: size,
                ..sc.render.clone()
            };
            let first = r.render(&sc.camera, &sc.transfer, &o)?;
            let (out, ms) = timed(&mut r, sc, &o, 1)?;
            rep.scaling.push(ScalingRow {
                axis: axis.into(),
                n,
                method: m.name().into(),
                gpu_ms: ms,
                samples_per_s: out.stats.samples as f64 / (ms * 1e-3),
                samples_per_ray: out.stats.mean_samples_per_ray,
                attribute_ms: first.stats.attribute_ms,
            });
        }
        Ok(())
    };
    for &n in images {
        run_one("image", n, base, n, rep)?;
    }
    for &n in volumes {
        let mut sc = base.clone();
        sc.volume = precast::volume::marschner_lobb(n, 8)?.into();
        let k = n as f64 / base.volume.dims()[0] as f64;
        sc.camera.eye *= k;
        sc.camera.target *= k;
        if let precast::camera::Projection::Orthographic { height } = &mut sc.camera.projection {
            *height *= k;
        }
        run_one("volume", n, &sc, 256, rep)?;
    }
    for axis in ["image", "volume"] {
        for (m, _, _) in methods {
            let pts: Vec<(f64, f64)> = rep
                .scaling
                .iter()
                .filter(|s| s.axis == axis && s.method == m.name())
                .map(|s| (s.n as f64, s.gpu_ms))
                .collect();
            rep.exponents
                .push((axis.into(), m.name().into(), loglog_slope(&pts)));
        }
    }
    Ok(())
}

/// The scaling table of the text report.
pub fn print(rep: &Report) {
    use super::table::{f, label, num, opt, Table};
    println!("\nScaling (Marschner-Lobb; image axis: 32^3 volume at N^2 pixels; volume axis: N^3 at 256^2):");
    let t = Table::new(&[
        label("axis", 7),
        num("N", 5),
        label("method", 9),
        num("GPU ms", 10),
        num("samples/s", 12),
        num("smp/ray", 9),
        num("attr ms", 9),
    ]);
    for s in &rep.scaling {
        t.row(&[
            s.axis.to_string(),
            s.n.to_string(),
            s.method.to_string(),
            f(s.gpu_ms, 1),
            format!("{:.3e}", s.samples_per_s),
            f(s.samples_per_ray, 1),
            opt(s.attribute_ms, 1),
        ]);
    }
    println!("Fitted exponents, time ~ N^k:");
    for (a, m, k) in &rep.exponents {
        println!("  {a:<7} {m:<9} k = {k:.2}");
    }
}
