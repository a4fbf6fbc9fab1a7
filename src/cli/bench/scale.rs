//! `precast bench --scale`: the benchmark volume (the Shepp-Logan phantom,
//! 16 bits, seeded noise) from 64^3 up to `--scale-max` (512^3 by
//! default), adaptive (the paper's mode, E_b = 1) at 256^2: the attribute
//! pass (its dispatches timed after a first render), ray casting whole, and ray casting as 4 parts (`render
//! --brick`, rendered one after another on the device and composited),
//! with the growth exponents in the voxel count. Separate from the default
//! run: the 512^3 attribute pass alone takes minutes on llvmpipe.

use std::path::Path;

use anyhow::Result;
use serde::Serialize;

use precast::batch::Shard;
use precast::brick::{composite, Brick, PartPixel};
use precast::gpu::{Context, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::scene::Scene;

use super::{loglog_slope, timed};

#[derive(Serialize)]
pub struct ScaleRow {
    pub n: u32,
    pub voxels: u64,
    pub attribute_ms: Option<f64>,
    pub raycast_ms: f64,
    pub parts: u32,
    pub parts_raycast_ms: f64,
    /// Largest difference between the composited parts and the whole render
    /// without early termination (gray levels; f32 rounding).
    pub parts_max_diff: f64,
    pub samples_per_ray: f64,
}

#[derive(Serialize)]
pub struct ScaleReport {
    pub provenance: precast::provenance::Provenance,
    pub rows: Vec<ScaleRow>,
    /// (what, exponent k of time ~ voxels^k).
    pub exponents: Vec<(String, f64)>,
}

pub fn run(
    ctx: &std::sync::Arc<Context>,
    root: &Path,
    max: u32,
    json: bool,
) -> Result<ScaleReport> {
    let base = Scene::load(&root.join("shepp_logan.toml"))?;
    let mut rows = Vec::new();
    // From 64^3 (or max / 2, so a small sweep still has two sizes).
    let mut n = 64u32.min(max / 2).max(8);
    while n <= max {
        if !json {
            eprintln!("[scale] {n}^3 ...");
        }
        let mut sc = base.clone();
        sc.volume = precast::volume::shepp_logan(n, 16, 0.01, 1)?;
        let k = f64::from(n) / f64::from(base.volume.dims[0]);
        sc.camera.eye *= k;
        sc.camera.target *= k;
        if let precast::camera::Projection::Orthographic { height } = &mut sc.camera.projection {
            *height *= k;
        }
        let o = RenderOptions {
            method: Method::Adaptive,
            eb: 1.0,
            pixel_error: None,
            ert_residual: 0.0,
            width: 256,
            height: 256,
            ..sc.render.clone()
        };
        let mut r = GpuRenderer::new(ctx, &sc.volume)?;
        r.render(&sc.camera, &sc.transfer, &o)?;
        // Timed again as a frame is (the first pass includes llvmpipe's
        // compile at a pipeline's first dispatch).
        let attribute_ms = r
            .time_attribute_parts(&sc.camera, &sc.transfer, &o, 1)?
            .total_ms();
        let (whole, ms) = timed(&mut r, &sc, &o, 1)?;
        let parts = 4u32.min(n);
        let mut part_ms = 0.0;
        let mut images = Vec::new();
        for index in 0..parts {
            let b = Brick::for_view(
                &sc.volume,
                &sc.camera,
                Shard {
                    index,
                    count: parts,
                },
            )
            .map_err(anyhow::Error::msg)?;
            let po = RenderOptions {
                brick: Some(b),
                ..o.clone()
            };
            let (p, pms) = timed(&mut r, &sc, &po, 1)?;
            part_ms += pms;
            images.push(p);
        }
        let mut worst = 0.0f64;
        for i in 0..whole.image.data.len() {
            let mut px: Vec<PartPixel> = images
                .iter()
                .map(|p| PartPixel {
                    intensity: f64::from(p.image.data[i]),
                    transmittance: f64::from(p.transmittance.data[i]),
                    entry: f64::from(p.entry.data[i]),
                })
                .collect();
            let (v, _) = composite(&mut px);
            worst = worst.max((v - f64::from(whole.image.data[i])).abs());
        }
        rows.push(ScaleRow {
            n,
            voxels: u64::from(n).pow(3),
            attribute_ms,
            raycast_ms: ms,
            parts,
            parts_raycast_ms: part_ms,
            parts_max_diff: worst,
            samples_per_ray: whole.stats.mean_samples_per_ray,
        });
        n *= 2;
    }
    let fit = |f: &dyn Fn(&ScaleRow) -> Option<f64>| {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .filter_map(|r| f(r).map(|v| (r.voxels as f64, v)))
            .collect();
        loglog_slope(&pts)
    };
    let exponents = vec![
        ("attribute pass".to_string(), fit(&|r| r.attribute_ms)),
        ("ray casting".to_string(), fit(&|r| Some(r.raycast_ms))),
        (
            "ray casting, 4 parts".to_string(),
            fit(&|r| Some(r.parts_raycast_ms)),
        ),
    ];
    Ok(ScaleReport {
        provenance: precast::provenance::Provenance::new(ctx.device_name(), ctx.driver_info()),
        rows,
        exponents,
    })
}

pub fn print(rep: &ScaleReport) {
    println!("Scale (Shepp-Logan 16-bit, adaptive E_b = 1, no early termination, 256^2):");
    println!(
        "{:>5} {:>12} {:>10} {:>10} {:>14} {:>12} {:>8}",
        "N", "voxels", "attr ms", "cast ms", "4 parts ms", "max diff", "smp/ray"
    );
    for r in &rep.rows {
        println!(
            "{:>5} {:>12} {:>10} {:>10.1} {:>14.1} {:>12.2e} {:>8.1}",
            r.n,
            r.voxels,
            r.attribute_ms
                .map(|v| format!("{v:.1}"))
                .unwrap_or_default(),
            r.raycast_ms,
            r.parts_raycast_ms,
            r.parts_max_diff,
            r.samples_per_ray
        );
    }
    println!("Fitted exponents, time ~ voxels^k:");
    for (w, k) in &rep.exponents {
        println!("  {w:<22} k = {k:.2}");
    }
}
