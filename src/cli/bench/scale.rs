//! `precast bench --scale`: the benchmark volume (the Shepp-Logan phantom,
//! 16 bits, seeded noise) from 64^3 up to `--scale-max` (512^3 by
//! default), adaptive (the paper's mode, E_b = 1) at 256^2: the attribute
//! pass (its dispatches timed after a first render), ray casting whole, and ray casting as 4 parts (`render
//! --brick`, rendered one after another on the device and composited),
//! with the growth exponents in the voxel count; and the same render
//! bricked on the device under a memory budget that forces at least 8
//! bricks (pre-pass and ray casting of every brick, against the whole
//! render's), streamed from a raw file under a host memory budget of a
//! quarter of the volume (`source`), with the peak device memory it
//! allocated, the peak host memory its bricks held, and the process's peak
//! resident memory. Separate from the default run: the 512^3 attribute
//! pass alone takes minutes on llvmpipe.

use std::path::Path;

use anyhow::Result;
use serde::Serialize;

use precast::batch::Shard;
use precast::brick::Brick;
use precast::gpu::{Context, GpuRenderer};
use precast::params::{Method, RenderOptions};
use precast::scene::Scene;

use super::{loglog_slope, timed};
use crate::cli::progress::Bar;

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
    /// The bricked render: its budget (bytes), bricks, GPU times of its
    /// attribute passes and ray casting, the most device memory it held at
    /// once, and its largest difference from the whole render (gray
    /// levels).
    pub budget_bytes: u64,
    pub bricks: u32,
    pub bricked_attribute_ms: Option<f64>,
    pub bricked_raycast_ms: Option<f64>,
    pub bricked_device_bytes_peak: Option<u64>,
    /// The streamed volume's host memory budget, and the most host memory
    /// a brick's read, conversion and upload held at once.
    pub host_budget_bytes: u64,
    pub bricked_host_bytes_peak: Option<u64>,
    pub bricked_max_diff: f64,
    /// The whole render's device memory (volume, tau/sigma, attributes).
    pub whole_device_bytes: Option<u64>,
}

#[derive(Serialize)]
pub struct ScaleReport {
    pub provenance: precast::provenance::Provenance,
    pub rows: Vec<ScaleRow>,
    /// (what, exponent k of time ~ voxels^k).
    pub exponents: Vec<(String, f64)>,
    /// Peak resident host memory of the process (bytes, Linux VmHWM).
    pub host_peak_bytes: Option<u64>,
}

/// Peak resident memory of this process (Linux `VmHWM`), if known.
fn host_peak_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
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
    let first = 64u32.min(max / 2).max(8);
    let sizes = std::iter::successors(Some(first), |n| n.checked_mul(2)).take_while(|&n| n <= max);
    let bar = Bar::new(sizes.clone().count() as u64, "volumes");
    for n in sizes {
        bar.set_message(format!("[scale] {n}^3"));
        if !json {
            bar.note(format_args!("[scale] {n}^3 ..."));
        }
        let mut sc = base.clone();
        sc.volume = precast::volume::shepp_logan(n, 16, 0.01, 1)?.into();
        let k = f64::from(n) / f64::from(base.volume.dims()[0]);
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
        let worst = precast::render::Rendered::composite_parts(&images)
            .iter()
            .zip(&whole.image.data)
            .map(|(&v, &w)| (v - f64::from(w)).abs())
            .fold(0.0f64, f64::max);
        // Bricked under the largest budget that cuts at least 8 bricks
        // (`GpuRenderer::budget_for_bricks`), streamed from a raw file
        // under a host budget of a quarter of what reading it whole takes.
        let whole_bytes = whole.stats.memory.as_ref().map(|m| m.total());
        // The device budget is found on the volume in memory, so that it
        // alone forces the bricks (the host budget may cut more).
        // (A volume only a few ghost layers deep may not cut into 8: then
        // into as many as it does.)
        let budget = [8, 4, 2]
            .into_iter()
            .find_map(|m| r.budget_for_bricks(&o, m))
            .ok_or_else(|| anyhow::anyhow!("{n}^3: no budget cuts the volume into bricks"))?;
        drop(r);
        let vol = sc.volume.whole()?;
        let raw =
            std::env::temp_dir().join(format!("precast-scale-{}-{n}.raw", std::process::id()));
        precast::formats::raw::write(&raw, vol, precast::formats::Endian::Little)?;
        let spec = precast::formats::raw::RawSpec {
            dims: vol.dims,
            scalar: precast::formats::ScalarType::U16,
            endian: precast::formats::Endian::Little,
            spacing: vol.spacing,
            header_bytes: 0,
        };
        let host_budget = precast::source::host_bytes(vol.data.len() as u64, 2) / 4;
        let streamed = precast::source::VolumeSource::stream(
            precast::formats::raw::probe(&raw, &spec),
            None,
            None,
            None,
            host_budget,
        );
        let streamed = match streamed {
            Ok(Some(s)) => s,
            other => {
                let _ = std::fs::remove_file(&raw);
                anyhow::bail!("{n}^3: the raw file does not stream: {:?}", other.err());
            }
        };
        let mut r = GpuRenderer::new(ctx, streamed)?;
        let bricks = {
            let saved = ctx.device_memory_budget();
            ctx.limit_device_memory(budget);
            let p = r.plan_bricks(&o).map_or(0, |p| p.len());
            ctx.limit_device_memory(saved);
            p
        };
        let bo = RenderOptions {
            memory_budget: Some(budget),
            ..o.clone()
        };
        let bricked = r.render(&sc.camera, &sc.transfer, &bo);
        let _ = std::fs::remove_file(&raw);
        let bricked = bricked?;
        ctx.limit_device_memory(u64::MAX);
        let bricked_max_diff = whole
            .image
            .data
            .iter()
            .zip(&bricked.image.data)
            .map(|(&a, &b)| f64::from((a - b).abs()))
            .fold(0.0, f64::max);
        if !json {
            bar.note(format_args!(
                "[scale] {n}^3 bricked: {} bricks under {:.1} MiB (asked for >= 8, got {bricks} planned)",
                bricked.stats.bricks.unwrap_or(1),
                budget as f64 / (1u64 << 20) as f64
            ));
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
            budget_bytes: budget,
            bricks: bricked.stats.bricks.unwrap_or(1),
            bricked_attribute_ms: bricked.stats.attribute_ms,
            bricked_raycast_ms: bricked.stats.raycast_ms,
            bricked_device_bytes_peak: bricked.stats.device_bytes_peak,
            host_budget_bytes: host_budget,
            bricked_host_bytes_peak: bricked.stats.host_bytes_peak,
            bricked_max_diff,
            whole_device_bytes: whole_bytes,
        });
        bar.inc();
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
        (
            "bricked attribute pass".to_string(),
            fit(&|r| r.bricked_attribute_ms),
        ),
        (
            "bricked ray casting".to_string(),
            fit(&|r| r.bricked_raycast_ms),
        ),
    ];
    Ok(ScaleReport {
        provenance: precast::provenance::Provenance::new(ctx.device_name(), ctx.driver_info()),
        rows,
        exponents,
        host_peak_bytes: host_peak_bytes(),
    })
}

pub fn print(rep: &ScaleReport) {
    use super::table::{f, num, opt, Table};
    println!("Scale (Shepp-Logan 16-bit, adaptive E_b = 1, no early termination, 256^2):");
    let t = Table::new(&[
        num("N", 5),
        num("voxels", 12),
        num("attr ms", 10),
        num("cast ms", 10),
        num("4 parts ms", 14),
        num("max diff", 12),
        num("smp/ray", 8),
    ]);
    for r in &rep.rows {
        t.row(&[
            r.n.to_string(),
            r.voxels.to_string(),
            opt(r.attribute_ms, 1),
            f(r.raycast_ms, 1),
            f(r.parts_raycast_ms, 1),
            format!("{:.2e}", r.parts_max_diff),
            f(r.samples_per_ray, 1),
        ]);
    }
    println!(
        "Bricked on the device, streamed from a raw file (attribute pass and ray casting of \
         every brick, GPU ms):"
    );
    let t = Table::new(&[
        num("N", 5),
        num("bricks", 8),
        num("budget MiB", 12),
        num("attr ms", 10),
        num("cast ms", 10),
        num("peak MiB", 12),
        num("whole MiB", 12),
        num("host MiB", 10),
        num("host peak", 10),
        num("max diff", 10),
    ]);
    let mib = |b: u64| b as f64 / (1u64 << 20) as f64;
    for r in &rep.rows {
        t.row(&[
            r.n.to_string(),
            r.bricks.to_string(),
            f(mib(r.budget_bytes), 1),
            opt(r.bricked_attribute_ms, 1),
            opt(r.bricked_raycast_ms, 1),
            opt(r.bricked_device_bytes_peak.map(mib), 1),
            opt(r.whole_device_bytes.map(mib), 1),
            f(mib(r.host_budget_bytes), 1),
            opt(r.bricked_host_bytes_peak.map(mib), 1),
            format!("{:.2e}", r.bricked_max_diff),
        ]);
    }
    if let Some(b) = rep.host_peak_bytes {
        println!("Host peak resident memory: {:.0} MiB", mib(b));
    }
    println!("Fitted exponents, time ~ voxels^k:");
    for (w, k) in &rep.exponents {
        println!("  {w:<22} k = {k:.2}");
    }
}
