//! Time to first image: what a process that renders one image and exits
//! (headless CI) spends beyond the passes it reports, cold and warm; and
//! what a transfer-function shape change costs the viewer's next frame.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use anyhow::{bail, Context as _, Result};
use serde::Serialize;

use precast::gpu::{Context, GpuRenderer};
use precast::params::Method;
use precast::scene::Scene;
use precast::stats::{median, PipelineBuild};

/// One shipped scene's README render (`precast render SCENE -o OUT`) as a
/// separate process.
#[derive(Serialize)]
pub struct StartupRow {
    pub scene: String,
    /// Empty driver shader cache and pipeline cache.
    pub cold_process_ms: f64,
    pub cold_passes_ms: f64,
    pub cold_pipeline_ms: f64,
    /// The ray casting part of the passes (GPU timestamps): with an empty
    /// driver cache it holds llvmpipe's compile of the caster, which a
    /// device does at a pipeline's first dispatch.
    pub cold_raycast_ms: f64,
    /// The same command again (caches filled), median of the runs.
    pub warm_process_ms: f64,
    /// Attribute pass + ray casting as the render reports them (GPU).
    pub warm_passes_ms: f64,
    pub warm_pipeline_ms: f64,
    /// The ray casting part of the warm passes, median.
    pub warm_raycast_ms: f64,
    /// Ray casting in a process that renders again (`--steady 3`: the
    /// median of three renders after the first): what a frame of the
    /// viewer or a batch costs. Beside `warm_raycast_ms` it shows what a
    /// process's first render pays on top.
    pub steady_raycast_ms: f64,
    /// Everything else: process start, Vulkan instance and device, scene
    /// and volume loading, upload, read-back, PNG.
    pub warm_other_ms: f64,
    pub warm_pipelines: Vec<PipelineBuild>,
}

/// The next frame after a change of the transfer function's shape, as the
/// viewer renders it: new specialised pipelines, the attribute pass, ray
/// casting (one renderer, warm otherwise).
#[derive(Serialize)]
pub struct ShapeChangeRow {
    pub scene: String,
    pub change: String,
    /// The viewer's first frame after the change: a quarter-size R(SC)
    /// preview at step 1 (see `viewer::input`), wall time.
    pub preview_ms: f64,
    /// The full frame that follows, wall time.
    pub frame_ms: f64,
    pub pipeline_ms: f64,
    pub attribute_ms: Option<f64>,
    pub raycast_ms: Option<f64>,
}

/// What one child render reported.
struct Child {
    process_ms: f64,
    passes_ms: f64,
    raycast_ms: f64,
    /// `steady.raycast_ms` of a render with `--steady` (NaN without).
    steady_raycast_ms: f64,
    pipeline_ms: f64,
    pipelines: Vec<PipelineBuild>,
}

fn child_render(
    scene: &Path,
    out: &Path,
    mesa_cache: &Path,
    pipeline_cache: &Path,
    extra: &[&str],
) -> Result<Child> {
    let exe = std::env::current_exe().context("cannot find the precast executable")?;
    let start = Instant::now();
    let o = Command::new(exe)
        .args([
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            out.as_os_str(),
        ])
        .arg("--json")
        .args(extra)
        .env("MESA_SHADER_CACHE_DIR", mesa_cache)
        .env("PRECAST_PIPELINE_CACHE", pipeline_cache)
        .env_remove("PRECAST_VALIDATE")
        .output()
        .context("cannot run precast render")?;
    let process_ms = start.elapsed().as_secs_f64() * 1e3;
    if !o.status.success() {
        bail!(
            "precast render {} failed: {}",
            scene.display(),
            String::from_utf8_lossy(&o.stderr)
        );
    }
    let v: serde_json::Value =
        serde_json::from_slice(&o.stdout).context("precast render --json printed no JSON")?;
    let ms = |k: &str| v[k].as_f64().unwrap_or(0.0);
    let pipelines = v["pipelines"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|p| PipelineBuild {
                    name: p["name"].as_str().unwrap_or_default().to_string(),
                    ms: p["ms"].as_f64().unwrap_or(0.0),
                })
                .collect()
        })
        .unwrap_or_default();
    Ok(Child {
        process_ms,
        passes_ms: ms("attribute_ms") + ms("raycast_ms"),
        raycast_ms: ms("raycast_ms"),
        steady_raycast_ms: v["steady"]["raycast_ms"].as_f64().unwrap_or(f64::NAN),
        pipeline_ms: ms("pipeline_ms"),
        pipelines,
    })
}

/// Cold and warm time to first image of each of `scenes` (`warm_runs`
/// warm runs each, median).
pub fn startup(root: &Path, scenes: &[&str], warm_runs: usize) -> Result<Vec<StartupRow>> {
    let tmp = std::env::temp_dir().join(format!("precast-bench-startup-{}", std::process::id()));
    let mut rows = Vec::new();
    for name in scenes {
        let dir = tmp.join(name);
        let (mesa, pipes) = (dir.join("mesa-cache"), dir.join("pipeline-cache"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&mesa)
            .with_context(|| format!("cannot create {}", mesa.display()))?;
        let scene = root.join(format!("{name}.toml"));
        let out = dir.join("image.png");
        let cold = child_render(&scene, &out, &mesa, &pipes, &[])?;
        let warm: Vec<Child> = (0..warm_runs.max(1))
            .map(|_| child_render(&scene, &out, &mesa, &pipes, &[]))
            .collect::<Result<_>>()?;
        let steady = child_render(&scene, &out, &mesa, &pipes, &["--steady", "3"])?;
        let m = |f: fn(&Child) -> f64| median(warm.iter().map(f).collect()).unwrap_or(f64::NAN);
        let (process, passes, pipeline, raycast) = (
            m(|c| c.process_ms),
            m(|c| c.passes_ms),
            m(|c| c.pipeline_ms),
            m(|c| c.raycast_ms),
        );
        rows.push(StartupRow {
            scene: name.to_string(),
            cold_process_ms: cold.process_ms,
            cold_passes_ms: cold.passes_ms,
            cold_pipeline_ms: cold.pipeline_ms,
            cold_raycast_ms: cold.raycast_ms,
            warm_process_ms: process,
            warm_passes_ms: passes,
            warm_pipeline_ms: pipeline,
            warm_raycast_ms: raycast,
            steady_raycast_ms: steady.steady_raycast_ms,
            warm_other_ms: process - passes - pipeline,
            warm_pipelines: warm.last().map(|c| c.pipelines.clone()).unwrap_or_default(),
        });
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(rows)
}

/// The viewer's next frame after adding an iso surface, and after adding
/// a light, to `sc` rendered with the adaptive method.
pub fn shape_changes(
    ctx: &std::sync::Arc<Context>,
    name: &str,
    sc: &Scene,
) -> Result<Vec<ShapeChangeRow>> {
    let mut g = GpuRenderer::new(ctx, &sc.volume)?;
    let o = precast::params::RenderOptions {
        method: Method::Adaptive,
        ..sc.render.clone()
    };
    g.render(&sc.camera, &sc.transfer, &o)?;
    let mut more_iso = sc.transfer.clone();
    if let Some(&last) = more_iso.surfaces.last() {
        let mut s = last;
        s.value *= 0.9;
        more_iso.surfaces.push(s);
    }
    let mut more_light = sc.transfer.clone();
    if let Some(&l) = more_light.shading.lights.first() {
        let mut l2 = l;
        l2.direction = -l2.direction;
        more_light.shading.lights.push(l2);
    }
    let changes = [
        (
            format!(
                "iso surfaces {} -> {}",
                sc.transfer.surfaces.len(),
                more_iso.surfaces.len()
            ),
            more_iso,
        ),
        (
            format!(
                "lights {} -> {}",
                sc.transfer.shading.lights.len(),
                more_light.shading.lights.len()
            ),
            more_light,
        ),
    ];
    let mut rows = Vec::new();
    for (change, tf) in changes {
        let preview = precast::params::RenderOptions {
            method: Method::Rsc,
            step: o.step.max(1.0),
            width: (o.width / 4).max(1),
            height: (o.height / 4).max(1),
            ..o.clone()
        };
        let start = Instant::now();
        g.render(&sc.camera, &tf, &preview)?;
        let preview_ms = start.elapsed().as_secs_f64() * 1e3;
        let start = Instant::now();
        let r = g.render(&sc.camera, &tf, &o)?;
        rows.push(ShapeChangeRow {
            scene: name.to_string(),
            change,
            preview_ms,
            frame_ms: start.elapsed().as_secs_f64() * 1e3,
            pipeline_ms: r.stats.pipeline_ms,
            attribute_ms: r.stats.attribute_ms,
            raycast_ms: r.stats.raycast_ms,
        });
    }
    Ok(rows)
}

pub fn print(startup: &[StartupRow], shapes: &[ShapeChangeRow]) {
    println!(
        "\nTime to first image: `precast render SCENE -o OUT` as a process (ms; warm: median):"
    );
    println!(
        "{:<10} {:>9} {:>9} {:>9} | {:>9} {:>9} {:>9} {:>9}",
        "scene", "cold", "passes", "pipelines", "warm", "passes", "pipelines", "other"
    );
    for r in startup {
        println!(
            "{:<10} {:>9.0} {:>9.0} {:>9.0} | {:>9.0} {:>9.0} {:>9.0} {:>9.0}",
            r.scene,
            r.cold_process_ms,
            r.cold_passes_ms,
            r.cold_pipeline_ms,
            r.warm_process_ms,
            r.warm_passes_ms,
            r.warm_pipeline_ms,
            r.warm_other_ms
        );
        let list: Vec<String> = r
            .warm_pipelines
            .iter()
            .map(|p| format!("{} {:.0}", p.name, p.ms))
            .collect();
        println!("{:<10} pipelines built (warm, ms): {}", "", list.join(", "));
        println!(
            "{:<10} ray casting (ms): cold {:.1}, warm {:.1}, steady {:.1} (median of 3 renders after a process's first)",
            "", r.cold_raycast_ms, r.warm_raycast_ms, r.steady_raycast_ms
        );
    }
    println!("\nViewer: frames after a transfer-function shape change (adaptive; wall ms; a shape never compiled before pays llvmpipe's compile in the attribute pass):");
    for r in shapes {
        println!(
            "  {:<10} {:<22} preview {:>5.0}  then frame {:>6.0}: pipelines {:>5.0}, attributes {:>5.0}, ray casting {:>5.0}",
            r.scene,
            r.change,
            r.preview_ms,
            r.frame_ms,
            r.pipeline_ms,
            r.attribute_ms.unwrap_or(f64::NAN),
            r.raycast_ms.unwrap_or(f64::NAN)
        );
    }
}
