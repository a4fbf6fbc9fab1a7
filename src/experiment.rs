//! `precast experiment`: the paper's evaluation (Sec. 5) regenerated for one
//! scene: the step-0.01 R(SC) reference, R(SC) and (SC)R over a list of
//! steps, the adaptive method over lists of E_b and RRL bits; GPU time
//! (median of `reps` after a warm-up), wall time, samples and RMS for each;
//! `results.csv` / `results.json`, every image, the RMS-vs-time plot (Figs.
//! 5-6), an image grid (Figs. 3-4), Table 1 (bytes per voxel from the actual
//! allocations) and Table 2 (attribute pass split by timestamps). Every
//! render is the paper's: no early ray termination, E_b and RRL bits.
//!
//! The reference is cached in the output folder under a key hashed from
//! everything that determines it (volume data, transfer function, camera,
//! size, step, backend, and the build of precast that renders it), so
//! re-runs of one build reuse it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use crate::error::{Error, Result};
use crate::gpu::renderer::AttributeTiming;
use crate::gpu::{Context, GpuRenderer};
use crate::params::{Method, RenderOptions};
use crate::picture::{rms_u8, FloatImage};
use crate::plot;
use crate::render::{Backend, Memory, Renderer};
use crate::scene::Scene;

/// What to run.
#[derive(Clone, Debug)]
pub struct ExperimentConfig {
    pub out: PathBuf,
    /// Image size in pixels (the paper: 256 x 256).
    pub width: u32,
    pub height: u32,
    /// Steps of R(SC) and (SC)R.
    pub steps: Vec<f64>,
    /// Error bounds of the adaptive method.
    pub ebs: Vec<f64>,
    /// RRL bit counts of the adaptive method.
    pub bits: Vec<u32>,
    /// Timed repeats after one warm-up (the median is reported).
    pub reps: usize,
    /// Backend of the reference render.
    pub reference_backend: Backend,
    /// Step of the reference (the paper: 0.01).
    pub reference_step: f64,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        ExperimentConfig {
            out: PathBuf::from("experiment"),
            width: 256,
            height: 256,
            steps: vec![1.0, 0.5, 0.25, 0.1],
            ebs: vec![0.0, 0.5, 1.0, 2.0, 5.0, 10.0],
            bits: vec![1, 2, 3],
            reps: 3,
            reference_backend: Backend::Gpu,
            reference_step: 0.01,
        }
    }
}

/// One render of the experiment.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Row {
    pub method: String,
    pub step: Option<f64>,
    pub eb: Option<f64>,
    pub bits: Option<u32>,
    /// Median GPU ray-casting time.
    pub gpu_ms: f64,
    /// Median wall time of the render call.
    pub wall_ms: f64,
    pub samples: u64,
    pub samples_per_ray: f64,
    pub scr_fraction: f64,
    /// RMS of 8-bit differences to the reference.
    pub rms: f64,
    /// Image file, relative to the output folder.
    pub image: String,
}

/// Table 1 row: bytes per voxel of what a method reads.
#[derive(Clone, Debug, serde::Serialize)]
pub struct MemoryRow {
    pub method: String,
    pub memory: Memory,
    pub bytes_per_voxel: f64,
    /// The paper's Table 1 figure for the same method.
    pub paper_bytes_per_voxel: f64,
}

/// Everything an experiment produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Report {
    /// What made these numbers (build, device, date).
    pub provenance: crate::provenance::Provenance,
    pub scene: String,
    pub device: String,
    pub width: u32,
    pub height: u32,
    pub reference_reused: bool,
    pub reference_ms: Option<f64>,
    pub rows: Vec<Row>,
    pub table1: Vec<MemoryRow>,
    pub table2: AttributeTiming,
}

/// A 64-bit FNV-1a hash (stable across builds, unlike `DefaultHasher`).
pub fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

fn reference_key(
    scene: &Scene,
    cfg: &ExperimentConfig,
) -> std::result::Result<String, crate::volume::VolumeError> {
    let mut h = scene.volume.content_hash(0xcbf29ce484222325u64, fnv1a)?;
    let meta = format!(
        "{:?} {:?} {} {:?} {:?} {:?} {} {:?}",
        scene.volume.dims(),
        scene.volume.spacing(),
        scene.volume.bits(),
        scene.transfer,
        scene.camera,
        (cfg.width, cfg.height),
        cfg.reference_step,
        cfg.reference_backend
    );
    h = fnv1a(meta.as_bytes(), h);
    // The renderer that made it: a reference from another build of precast
    // (another shader, another f64 reference) is not reused.
    let renderer = format!(
        "{} {:016x} {:016x}",
        env!("CARGO_PKG_VERSION"),
        crate::gpu::vulkan::pipeline_cache::shader_hash(),
        executable_hash()
    );
    h = fnv1a(renderer.as_bytes(), h);
    Ok(format!("{h:016x}"))
}

/// Hash of the running executable (which holds the CPU reference and the
/// parameter-block code beside the shaders); 0 if it cannot be read.
fn executable_hash() -> u64 {
    static HASH: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *HASH.get_or_init(|| {
        std::env::current_exe()
            .and_then(std::fs::read)
            .map(|b| fnv1a(&b, 0xcbf29ce484222325))
            .unwrap_or(0)
    })
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> Error + '_ {
    move |cause| Error::Io {
        path: path.to_path_buf(),
        cause,
    }
}

/// Loads a cached reference (raw little-endian f32 pixels), if present and whole.
fn load_reference(path: &Path, (width, height): (u32, u32)) -> Option<FloatImage> {
    let bytes = std::fs::read(path).ok()?;
    if bytes.len() != width as usize * height as usize * 4 {
        return None;
    }
    let data = bytes
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    Some(FloatImage {
        width,
        height,
        data,
    })
}

/// Runs the experiment; `progress` (if any) advances once per render.
pub fn run(
    scene: &Scene,
    cfg: &ExperimentConfig,
    ctx: Arc<Context>,
    progress: Option<&indicatif::ProgressBar>,
) -> Result<Report> {
    let check = |ok: bool, msg: String| if ok { Ok(()) } else { Err(Error::Options(msg)) };
    check(
        !scene.transfer.is_colour(),
        format!(
            "the experiment is the paper's gray evaluation; {} renders in colour (compare \
             its channels with `render` and `rms` instead)",
            scene.path.display()
        ),
    )?;
    check(
        (8..=4096).contains(&cfg.width) && (8..=4096).contains(&cfg.height),
        format!(
            "experiment size must be 8..=4096 per side, got {}x{}",
            cfg.width, cfg.height
        ),
    )?;
    check(
        cfg.reps >= 1,
        "experiment repeats must be at least 1".into(),
    )?;
    check(
        !cfg.steps.is_empty(),
        "experiment needs at least one step".into(),
    )?;
    let images = cfg.out.join("images");
    std::fs::create_dir_all(&images).map_err(io(&images))?;
    // The paper's figures as the paper rendered them: its mode of the
    // adaptive method, and no early ray termination.
    let base = RenderOptions {
        width: cfg.width,
        height: cfg.height,
        pixel_error: None,
        ert_residual: 0.0,
        ..scene.render.clone()
    };
    let mut gpu = GpuRenderer::new(&ctx, &scene.volume)?;
    let tf = &scene.transfer;
    let cam = &scene.camera;
    let tick = |label: &str| {
        if let Some(p) = progress {
            p.set_message(label.to_string());
        }
    };

    // Reference, cached by content.
    let key = reference_key(scene, cfg)?;
    let ref_path = cfg.out.join(format!("reference-{key}.f32"));
    tick(&format!("reference: R(SC) step {}", cfg.reference_step));
    let ref_opts = RenderOptions {
        method: Method::Rsc,
        step: cfg.reference_step,
        ..base.clone()
    };
    let (reference, reused, reference_ms) = match load_reference(&ref_path, (cfg.width, cfg.height))
    {
        Some(img) => (img, true, None),
        None => {
            let out = match cfg.reference_backend {
                Backend::Gpu => gpu.render(cam, tf, &ref_opts)?,
                Backend::Cpu => Renderer::new(scene, Backend::Cpu, None)?.render(cam, &ref_opts)?,
            };
            let bytes: Vec<u8> = out
                .image
                .data
                .iter()
                .flat_map(|v| v.to_le_bytes())
                .collect();
            std::fs::write(&ref_path, bytes).map_err(io(&ref_path))?;
            (out.image, false, out.stats.raycast_ms)
        }
    };
    if let Some(p) = progress {
        p.inc(1);
    }
    reference.save_png(&images.join("reference.png"))?;
    let ref_u8 = reference.to_u8();

    // The renders.
    let mut jobs: Vec<RenderOptions> = Vec::new();
    for m in [Method::Rsc, Method::Scr] {
        for &step in &cfg.steps {
            jobs.push(RenderOptions {
                method: m,
                step,
                ..base.clone()
            });
        }
    }
    for &bits in &cfg.bits {
        for &eb in &cfg.ebs {
            jobs.push(RenderOptions {
                method: Method::Adaptive,
                eb,
                bits,
                ..base.clone()
            });
        }
    }
    let mut rows = Vec::new();
    for o in &jobs {
        o.validate().map_err(Error::Options)?;
        let (label, file) = match o.method {
            Method::Adaptive => (
                format!("adaptive E_b {} {} bits", o.eb, o.bits),
                format!("adaptive_eb{}_bits{}.png", o.eb, o.bits),
            ),
            m => (
                format!("{} step {}", m.name(), o.step),
                format!("{}_step{}.png", m.name(), o.step),
            ),
        };
        tick(&label);
        // Warm-up (also computes the attributes, so timed runs are frames).
        let mut out = gpu.render(cam, tf, o)?;
        let (mut g, mut w) = (Vec::new(), Vec::new());
        for _ in 0..cfg.reps {
            let t = Instant::now();
            out = gpu.render(cam, tf, o)?;
            w.push(t.elapsed().as_secs_f64() * 1e3);
            g.push(out.stats.raycast_ms.unwrap_or(f64::NAN));
        }
        let median = |v: Vec<f64>| crate::stats::median(v).unwrap_or(f64::NAN);
        out.image.save_png(&images.join(&file))?;
        let rms = rms_u8(&ref_u8, &out.image.to_u8()).unwrap_or(f64::NAN);
        rows.push(Row {
            method: o.method.name().into(),
            step: (o.method != Method::Adaptive).then_some(o.step),
            eb: (o.method == Method::Adaptive).then_some(o.eb),
            bits: (o.method == Method::Adaptive).then_some(o.bits),
            gpu_ms: median(g),
            wall_ms: median(w),
            samples: out.stats.samples,
            samples_per_ray: out.stats.mean_samples_per_ray,
            scr_fraction: out.stats.scr_fraction,
            rms,
            image: format!("images/{file}"),
        });
        if let Some(p) = progress {
            p.inc(1);
        }
    }

    // Table 1: after an adaptive render every image is allocated.
    let top_bits = cfg.bits.iter().copied().max().unwrap_or(3);
    let o = RenderOptions {
        method: Method::Adaptive,
        eb: 0.0,
        bits: top_bits,
        ..base.clone()
    };
    gpu.render(
        cam,
        tf,
        &RenderOptions {
            width: 8,
            height: 8,
            ..o.clone()
        },
    )?;
    // And a constant-step (SC)R render, which adds its cell-gathered copy
    // (unless the scene turns it off or its format has none: then no row).
    let scr = gpu.render(
        cam,
        tf,
        &RenderOptions {
            method: Method::Scr,
            width: 8,
            height: 8,
            ..o.clone()
        },
    )?;
    let cells = scr.stats.scr_layout.as_deref() == Some("cells");
    let table1 = [
        (Method::Rsc, false, 1.0),
        (Method::Scr, false, 2.0),
        (Method::Scr, true, 2.0),
        (Method::Adaptive, false, 3.5),
    ]
    .into_iter()
    .filter(|&(m, c, _)| !(m == Method::Scr && c) || cells)
    .map(|(m, cells, paper)| {
        let memory = gpu.memory(m, cells);
        MemoryRow {
            method: if cells {
                "scr (cell-gathered)".into()
            } else {
                m.name().into()
            },
            memory,
            bytes_per_voxel: memory.bytes_per_voxel(),
            paper_bytes_per_voxel: paper,
        }
    })
    .collect();
    tick("attribute pass parts (Table 2)");
    let table2 = gpu.time_attribute_parts(cam, tf, &o, cfg.reps)?;

    let report = Report {
        provenance: crate::provenance::Provenance::new(ctx.device_name(), ctx.driver_info()),
        scene: scene.path.display().to_string(),
        device: ctx.device_name().into(),
        width: cfg.width,
        height: cfg.height,
        reference_reused: reused,
        reference_ms,
        rows,
        table1,
        table2,
    };
    write_outputs(&report, cfg, &images)?;
    Ok(report)
}

fn opt<T: std::fmt::Display>(v: Option<T>) -> String {
    v.map(|v| v.to_string()).unwrap_or_default()
}

/// results.csv, results.json, the plot and the grid.
fn write_outputs(report: &Report, cfg: &ExperimentConfig, images: &Path) -> Result<()> {
    // The provenance stamp heads the CSV as a comment line.
    let mut csv = format!(
        "# {}\nmethod,step,eb,bits,gpu_ms,wall_ms,samples,samples_per_ray,scr_fraction,rms,image\n",
        report.provenance.line()
    );
    for r in &report.rows {
        let _ = writeln!(
            csv,
            "{},{},{},{},{:.4},{:.4},{},{:.3},{:.4},{:.6},{}",
            r.method,
            opt(r.step),
            opt(r.eb),
            opt(r.bits),
            r.gpu_ms,
            r.wall_ms,
            r.samples,
            r.samples_per_ray,
            r.scr_fraction,
            r.rms,
            r.image
        );
    }
    let p = cfg.out.join("results.csv");
    std::fs::write(&p, csv).map_err(io(&p))?;
    let p = cfg.out.join("results.json");
    let json = serde_json::to_string_pretty(report).map_err(|e| Error::Image {
        path: p.clone(),
        msg: format!("cannot encode JSON: {e}"),
    })?;
    std::fs::write(&p, json).map_err(io(&p))?;

    // Figs. 5-6: RMS against rendering time, one curve per method / RRL bits.
    let mut series = Vec::new();
    for m in ["rsc", "scr"] {
        let pts = report
            .rows
            .iter()
            .filter(|r| r.method == m)
            .map(|r| (r.gpu_ms, r.rms))
            .collect();
        series.push(plot::Series {
            name: if m == "rsc" {
                "R(SC)".into()
            } else {
                "(SC)R".into()
            },
            points: pts,
        });
    }
    for &b in &cfg.bits {
        let pts: Vec<(f64, f64)> = report
            .rows
            .iter()
            .filter(|r| r.bits == Some(b))
            .map(|r| (r.gpu_ms, r.rms))
            .collect();
        // In E_b order, as the paper's figures connect them.
        series.push(plot::Series {
            name: format!("adaptive {b} bits"),
            points: pts,
        });
    }
    let title = format!(
        "RMS vs rendering time: {}",
        Path::new(&report.scene)
            .file_stem()
            .map(|s| s.to_string_lossy())
            .unwrap_or_default()
    );
    let fig = plot::loglog(640, 480, &title, "GPU time (ms)", "RMS", &series);
    let p = cfg.out.join("rms_vs_time.png");
    fig.save(&p).map_err(|e| Error::Image {
        path: p.clone(),
        msg: e.to_string(),
    })?;

    // Figs. 3-4: reference, R(SC) 0.1 and 1.0, (SC)R 0.1, adaptive E_b 0 and 10.
    let load = |f: &str| image::open(images.join(f)).ok().map(|i| i.to_luma8());
    let top = cfg.bits.iter().copied().max().unwrap_or(3);
    let wanted = [
        ("reference".to_string(), "reference.png".to_string()),
        ("R(SC) 0.1".into(), "rsc_step0.1.png".into()),
        ("R(SC) 1.0".into(), "rsc_step1.png".into()),
        ("(SC)R 0.1".into(), "scr_step0.1.png".into()),
        (
            format!("E_b 0, {top} bits"),
            format!("adaptive_eb0_bits{top}.png"),
        ),
        (
            format!("E_b 10, {top} bits"),
            format!("adaptive_eb10_bits{top}.png"),
        ),
    ];
    let loaded: Vec<(String, image::GrayImage)> = wanted
        .iter()
        .filter_map(|(l, f)| load(f).map(|i| (l.clone(), i)))
        .collect();
    let refs: Vec<(String, &image::GrayImage)> =
        loaded.iter().map(|(l, i)| (l.clone(), i)).collect();
    let g = plot::grid(&refs, 3);
    let p = cfg.out.join("grid.png");
    g.save(&p).map_err(|e| Error::Image {
        path: p.clone(),
        msg: e.to_string(),
    })?;
    Ok(())
}
