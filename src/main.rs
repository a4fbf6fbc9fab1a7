//! The `precast` command line: render, compare, inspect, benchmark.
//! Library errors are wrapped with `anyhow` context here and printed as one
//! clear message with a non-zero exit.

mod bench;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context as _, Result};
use clap::{Parser, Subcommand};

use precast::gpu::{Context, ContextOptions};
use precast::params::{Method, RenderOptions, TexFormat};
use precast::picture::{load_gray_png, max_diff_u8, rms_u8, save_gray_png};
use precast::render::{Backend, Renderer};
use precast::scene::Scene;

#[derive(Parser)]
#[command(
    name = "precast",
    version,
    about = "Controlled-precision volume ray casting on Vulkan (Sano et al. 2000)"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

/// Options shared by commands that render.
#[derive(clap::Args, Clone)]
struct RenderArgs {
    /// Ray-casting method (default: the scene's [render] method).
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Constant step of R(SC) / (SC)R, in voxels.
    #[arg(long, allow_negative_numbers = true)]
    step: Option<f64>,
    /// Error bound E_b of the adaptive method (0..255 intensity units).
    #[arg(long, allow_negative_numbers = true)]
    eb: Option<f64>,
    /// RRL bits of the adaptive method (1..7).
    #[arg(long)]
    bits: Option<u32>,
    /// Image size WxH.
    #[arg(long)]
    size: Option<String>,
    /// Format of the voxel tau/sigma textures.
    #[arg(long, value_enum)]
    format: Option<TexFormat>,
    /// RMF tolerance: largest |Haar coefficient| counted as zero.
    #[arg(long, allow_negative_numbers = true)]
    rmf_tolerance: Option<f64>,
    /// (SC)R reads the plain R8 tau/sigma textures (2 B/voxel) instead of
    /// their cell-gathered copy (16 B/voxel more, about 4x faster here; the
    /// same image up to f32 rounding).
    #[arg(long)]
    scr_plain: bool,
    /// Vulkan device by index or name substring (see `precast info`).
    #[arg(long)]
    device: Option<String>,
    /// Turn on the Vulkan validation layer (also PRECAST_VALIDATE=1).
    #[arg(long)]
    validate: bool,
}

#[derive(Subcommand)]
enum Cmd {
    /// Render a scene to an 8-bit gray PNG.
    Render {
        scene: PathBuf,
        #[arg(short, long)]
        out: PathBuf,
        #[command(flatten)]
        args: RenderArgs,
        #[arg(long, value_enum, default_value = "gpu")]
        backend: Backend,
        /// Print a one-line JSON summary.
        #[arg(long)]
        json: bool,
    },
    /// RMS of pixel differences between two PNGs (Sano et al. 5.1).
    Rms { a: PathBuf, b: PathBuf },
    /// Volume statistics of a scene and the Vulkan devices.
    Info { scene: Option<PathBuf> },
    /// Run the attribute pass; print the RRL histogram and RMF fraction and
    /// write PNG slices of RRL, RMF and D(c).
    Attributes {
        scene: PathBuf,
        #[command(flatten)]
        args: RenderArgs,
        /// Folder for the slice PNGs.
        #[arg(long, default_value = "attributes")]
        out: PathBuf,
        /// Slice (z index) to write; default the middle.
        #[arg(long)]
        slice: Option<u32>,
        #[arg(long, value_enum, default_value = "gpu")]
        backend: Backend,
    },
    /// Reproduce the paper's evaluation for one scene (Figs. 3-6, Tables 1-2).
    Experiment {
        scene: PathBuf,
        /// Output folder (results.csv/json, images/, rms_vs_time.png, grid.png).
        #[arg(long, default_value = "experiment")]
        out: PathBuf,
        /// Image edge in pixels (the paper: 256).
        #[arg(long, default_value_t = 256)]
        size: u32,
        /// Steps of R(SC) and (SC)R.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1.0, 0.5, 0.25, 0.1])]
        steps: Vec<f64>,
        /// Error bounds of the adaptive method.
        #[arg(long, value_delimiter = ',', default_values_t = vec![0.0, 0.5, 1.0, 2.0, 5.0, 10.0])]
        ebs: Vec<f64>,
        /// RRL bit counts of the adaptive method.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1, 2, 3])]
        bits: Vec<u32>,
        /// Timed repeats after a warm-up (median reported).
        #[arg(long, default_value_t = 3)]
        reps: usize,
        /// Backend of the step-0.01 reference.
        #[arg(long, value_enum, default_value = "gpu")]
        reference_backend: Backend,
        #[arg(long)]
        device: Option<String>,
        #[arg(long)]
        validate: bool,
    },
    /// Read a volume file (or DICOM series folder) and print its type,
    /// size, spacing, rescale and value range: what a scene's `window`
    /// needs.
    Inspect { volume: PathBuf },
    /// Convert a volume between formats (.mhd/.mha/.nrrd/.nhdr/.nii/.nii.gz,
    /// or a DICOM series folder for OUT ending in '/'). Without --window the
    /// stored values are written as they are; with it, the renderer's
    /// unsigned 8/16-bit values.
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// Value window LO,HI (physical units), as a scene's `window`.
        #[arg(long, allow_hyphen_values = true, value_name = "LO,HI")]
        window: Option<String>,
        /// Bits (8 or 16) of the converted values (with --window).
        #[arg(long)]
        bits: Option<u8>,
        /// Compress (zlib MetaImage, gzip NRRD).
        #[arg(long)]
        compress: bool,
    },
    /// Walk through a scene in a window (X11 or Wayland). Keys: press H in
    /// the window, or see README.md.
    View {
        scene: PathBuf,
        #[command(flatten)]
        args: RenderArgs,
        /// Scripted: render this many frames of the scene's camera path, then exit.
        #[arg(long)]
        frames: Option<u32>,
        /// Scripted: save the last frame (without the overlay) as PNG.
        #[arg(long)]
        screenshot: Option<PathBuf>,
        /// Scripted: orbit this many degrees over the frames, ending at the
        /// scene's camera.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        orbit: f64,
        /// Scripted: after frame K, resize the window to WxH (K:WxH).
        #[arg(long)]
        resize: Option<String>,
        /// Present without waiting for vertical blank (MAILBOX/IMMEDIATE).
        #[arg(long)]
        no_vsync: bool,
        /// Render every frame at full resolution, also while moving.
        #[arg(long)]
        no_progressive: bool,
        /// Print a JSON report at exit.
        #[arg(long)]
        json: bool,
    },
    /// Shader benchmarks (GPU times, samples/s, ratios).
    Bench {
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
        /// Smaller sizes, for a quick check.
        #[arg(long)]
        quick: bool,
        #[arg(long)]
        device: Option<String>,
    },
}

fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .with_context(|| format!("--size must look like 256x256, got '{s}'"))?;
    let w: u32 = w
        .trim()
        .parse()
        .with_context(|| format!("--size width '{w}' is not a whole number"))?;
    let h: u32 = h
        .trim()
        .parse()
        .with_context(|| format!("--size height '{h}' is not a whole number"))?;
    Ok((w, h))
}

fn options(scene: &Scene, a: &RenderArgs) -> Result<RenderOptions> {
    let mut o = scene.render.clone();
    if let Some(m) = a.method {
        o.method = m;
    }
    if let Some(v) = a.step {
        o.step = v;
    }
    if let Some(v) = a.eb {
        o.eb = v;
    }
    if let Some(v) = a.bits {
        o.bits = v;
    }
    if let Some(s) = &a.size {
        (o.width, o.height) = parse_size(s)?;
    }
    if let Some(f) = a.format {
        o.tau_sigma_format = f;
    }
    if let Some(t) = a.rmf_tolerance {
        o.rmf_tolerance = t;
    }
    if a.scr_plain {
        o.scr_cells = false;
    }
    o.validate()
        .map_err(|m| anyhow::anyhow!("invalid option: {m}"))?;
    Ok(o)
}

fn context(device: Option<String>, validate: bool) -> Result<Arc<Context>> {
    let mut opts = ContextOptions::from_env(device);
    opts.validation |= validate;
    Ok(Context::new(&opts)?)
}

/// Fails if the validation layer reported errors during the run.
fn check_validation(ctx: &Context) -> Result<()> {
    if ctx.validation_enabled() && ctx.validation_errors() > 0 {
        bail!(
            "{} Vulkan validation error(s):\n{}",
            ctx.validation_errors(),
            ctx.validation_messages().join("\n")
        );
    }
    Ok(())
}

/// Loads a scene; errors from reading its volume also name the scene.
fn load_scene(path: &Path) -> Result<Scene> {
    Scene::load(path).map_err(|e| match e {
        precast::error::Error::Scene { .. } => anyhow::Error::new(e),
        other => anyhow::Error::new(other).context(format!("scene {}", path.display())),
    })
}

fn main() {
    // Rust ignores SIGPIPE, so a print to a closed pipe (`precast attributes
    // ... | head`) would panic; with the default action the process ends
    // quietly, as Unix tools do.
    #[cfg(unix)]
    // SAFETY: first thing in main, before any other thread exists; SIG_DFL
    // is a valid disposition for SIGPIPE and no handler is replaced.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// Writes `v` to `out`, the format chosen by the name (see `Cmd::Convert`).
fn write_volume(out: &Path, v: &precast::formats::FileVolume, compress: bool) -> Result<()> {
    use precast::formats::{dicom, mhd, nifti, nrrd};
    let text = out.to_string_lossy();
    let lower = text.to_ascii_lowercase();
    if text.ends_with('/') || out.is_dir() {
        dicom::write_series(out, v)?;
    } else if lower.ends_with(".mhd") || lower.ends_with(".mha") {
        mhd::write_samples(out, v, compress)?;
    } else if lower.ends_with(".nrrd") || lower.ends_with(".nhdr") {
        nrrd::write_samples(out, v, compress)?;
    } else if lower.ends_with(".nii") || lower.ends_with(".nii.gz") {
        nifti::write_samples(out, v)?;
    } else {
        bail!(
            "{}: unrecognised output format (use .mhd, .mha, .nrrd, .nhdr, .nii, .nii.gz, \
             or a folder name ending in '/' for a DICOM series)",
            out.display()
        );
    }
    Ok(())
}

fn run(cli: Cli) -> Result<()> {
    match cli.cmd {
        Cmd::View {
            scene,
            args,
            frames,
            screenshot,
            orbit,
            resize,
            no_vsync,
            no_progressive,
            json,
        } => {
            let sc = load_scene(&scene)?;
            let opts = options(&sc, &args)?;
            if !orbit.is_finite() {
                bail!("--orbit must be a finite number of degrees, got {orbit}");
            }
            if frames == Some(0) {
                bail!("--frames must be at least 1");
            }
            if screenshot.is_some() && frames.is_none() {
                bail!("--screenshot needs --frames (interactively, press P)");
            }
            let resize = match resize {
                None => None,
                Some(r) => {
                    let (k, s) = r
                        .split_once(':')
                        .with_context(|| format!("--resize must look like 3:320x200, got '{r}'"))?;
                    let k: u32 = k
                        .trim()
                        .parse()
                        .with_context(|| format!("--resize frame '{k}' is not a whole number"))?;
                    let (w, h) = parse_size(s)?;
                    Some((k, [w, h]))
                }
            };
            let report = precast::viewer::run(precast::viewer::ViewerOptions {
                scene,
                size: [opts.width, opts.height],
                frames,
                screenshot,
                orbit,
                resize,
                vsync: !no_vsync,
                progressive: !no_progressive,
                device: args.device.clone(),
                validate: args.validate,
                render: opts,
            })?;
            if json {
                println!("{}", serde_json::to_string(&report)?);
            }
            if report.validation_errors > 0 {
                bail!(
                    "{} Vulkan validation error(s):\n{}",
                    report.validation_errors,
                    report.validation_messages.join("\n")
                );
            }
        }
        Cmd::Inspect { volume } => {
            let v = precast::formats::load_path(&volume)
                .with_context(|| format!("reading {}", volume.display()))?;
            let [nx, ny, nz] = v.dims;
            println!("{}", volume.display());
            println!("  type      {}", v.samples.scalar().name());
            println!("  dims      {nx} x {ny} x {nz}");
            println!(
                "  spacing   {} x {} x {}",
                v.spacing[0], v.spacing[1], v.spacing[2]
            );
            println!(
                "  rescale   slope {} intercept {}",
                v.rescale.0, v.rescale.1
            );
            match v.range() {
                Some((lo, hi)) => println!("  range     {lo} ..= {hi}"),
                None => println!("  range     (no finite value)"),
            }
            if v.is_direct() {
                println!(
                    "  renders   as stored ({}-bit); a window is optional",
                    v.samples.scalar().bits()
                );
            } else {
                println!("  renders   only with `window = [lo, hi]` in the scene's [volume] table");
            }
        }
        Cmd::Convert {
            input,
            output,
            window,
            bits,
            compress,
        } => {
            let v = precast::formats::load_path(&input)
                .with_context(|| format!("reading {}", input.display()))?;
            let v = match window {
                Some(w) => {
                    let pair = w
                        .split_once(',')
                        .and_then(|(a, b)| Some([a.trim().parse().ok()?, b.trim().parse().ok()?]))
                        .with_context(|| {
                            format!("--window must be LO,HI (two numbers), got '{w}'")
                        })?;
                    let vol = v.to_volume(Some(pair), bits)?;
                    precast::formats::FileVolume::from_volume(&output, &vol)
                }
                None if bits.is_some() => bail!("--bits needs --window"),
                None => v,
            };
            write_volume(&output, &v, compress)?;
            println!("{} -> {}", input.display(), output.display());
        }
        Cmd::Render {
            scene,
            out,
            args,
            backend,
            json,
        } => {
            let sc = load_scene(&scene)?;
            let opts = options(&sc, &args)?;
            let ctx = match backend {
                Backend::Gpu => Some(context(args.device.clone(), args.validate)?),
                Backend::Cpu => None,
            };
            let mut r = Renderer::new(&sc, backend, ctx.clone())?;
            let bar = (backend == Backend::Cpu && !json).then(|| {
                let b = indicatif::ProgressBar::new(opts.height as u64);
                b.set_style(
                    indicatif::ProgressStyle::with_template(
                        "{msg} [{bar:40}] {pos}/{len} rows, {eta} left",
                    )
                    .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
                );
                b.set_message(format!("rendering {} on the CPU", opts.method.name()));
                b
            });
            let res = r.render_with_progress(&sc.camera, &opts, bar.as_ref())?;
            if let Some(b) = bar {
                b.finish_and_clear();
            }
            // A render the validation layer objected to writes no image.
            if let Some(c) = &ctx {
                check_validation(c)?;
            }
            res.image.save_png(&out)?;
            if json {
                println!("{}", serde_json::to_string(&res.stats)?);
            } else {
                let s = &res.stats;
                println!(
                    "{}: {} {}x{} on {} — {} samples ({:.1}/ray, {:.0}% (SC)R), ray casting {}, attributes {}, wall {:.1} ms",
                    out.display(),
                    s.method,
                    s.width,
                    s.height,
                    s.device,
                    s.samples,
                    s.mean_samples_per_ray,
                    100.0 * s.scr_fraction,
                    fmt_ms(s.raycast_ms),
                    if s.attributes_reused { "reused".into() } else { fmt_ms(s.attribute_ms) },
                    s.wall_ms
                );
            }
        }
        Cmd::Rms { a, b } => {
            let (wa, ha, pa) = load_gray_png(&a)?;
            let (wb, hb, pb) = load_gray_png(&b)?;
            if (wa, ha) != (wb, hb) {
                bail!(
                    "images differ in size: {} is {wa}x{ha}, {} is {wb}x{hb}",
                    a.display(),
                    b.display()
                );
            }
            let rms = rms_u8(&pa, &pb).context("empty images")?;
            println!(
                "rms {rms:.6} max {} ({} pixels)",
                max_diff_u8(&pa, &pb),
                pa.len()
            );
        }
        Cmd::Info { scene } => {
            if let Some(path) = scene {
                let sc = load_scene(&path)?;
                let v = &sc.volume;
                let (lo, hi) = v.min_max();
                println!("scene {}", path.display());
                println!(
                    "  volume {}x{}x{} voxels, {}-bit, spacing {:?}, values {lo}..{hi}",
                    v.dims[0], v.dims[1], v.dims[2], v.bits, v.spacing
                );
                println!("  iso surfaces {:?}", sc.transfer.surfaces);
                println!("  render defaults {:?}", sc.render);
            }
            match Context::list_devices() {
                Ok(devs) => {
                    println!("Vulkan devices:");
                    for d in devs {
                        println!(
                            "  [{}] {} ({}, Vulkan {}, {}){}",
                            d.index,
                            d.name,
                            d.kind,
                            d.api_version,
                            d.driver,
                            d.reason
                                .map(|r| format!(": not usable: {r}"))
                                .unwrap_or_default()
                        );
                    }
                }
                Err(e) => println!("Vulkan: {e}"),
            }
        }
        Cmd::Attributes {
            scene,
            args,
            out,
            slice,
            backend,
        } => attributes_cmd(&scene, &args, &out, slice, backend)?,
        Cmd::Bench {
            json,
            quick,
            device,
        } => bench::run(json, quick, device)?,
        Cmd::Experiment {
            scene,
            out,
            size,
            steps,
            ebs,
            bits,
            reps,
            reference_backend,
            device,
            validate,
        } => {
            let cfg = precast::experiment::ExperimentConfig {
                out,
                size,
                steps,
                ebs,
                bits,
                reps,
                reference_backend,
                reference_step: 0.01,
            };
            experiment_cmd(&scene, &cfg, device, validate)?
        }
    }
    Ok(())
}

fn fmt_ms(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.2} ms"))
        .unwrap_or_else(|| "n/a".into())
}

/// Per voxel: is its stored tau or sigma non-zero?
fn holds_something<T: Copy + Default + PartialEq>(tau: &[T], sigma: &[T]) -> Vec<bool> {
    let zero = T::default();
    tau.iter()
        .zip(sigma)
        .map(|(&t, &s)| t != zero || s != zero)
        .collect()
}

fn attributes_cmd(
    scene: &Path,
    args: &RenderArgs,
    out: &Path,
    slice: Option<u32>,
    backend: Backend,
) -> Result<()> {
    let sc = load_scene(scene)?;
    let mut opts = options(&sc, args)?;
    opts.method = Method::Adaptive;
    let [nx, ny, nz] = sc.volume.dims;
    let z = slice.unwrap_or(nz / 2);
    if z >= nz {
        bail!("--slice {z} is outside the volume (0..{nz})");
    }
    let (attr, d, ms, filled) = match backend {
        Backend::Gpu => {
            let ctx = context(args.device.clone(), args.validate)?;
            let mut g = precast::gpu::GpuRenderer::new(&ctx, &sc.volume)?;
            let a = g.read_attributes(&sc.camera, &sc.transfer, &opts)?;
            check_validation(&ctx)?;
            let filled = holds_something(&a.tau, &a.sigma);
            (a.attr, a.d, a.gpu_ms, filled)
        }
        Backend::Cpu => {
            let t = std::time::Instant::now();
            let a = precast::cpu::attributes::compute(&sc.volume, &sc.transfer, &opts, true);
            let filled = holds_something(&a.voxels.tau, &a.voxels.sigma);
            (a.attr, a.d, Some(t.elapsed().as_secs_f64() * 1e3), filled)
        }
    };
    let levels = 1usize << opts.bits;
    let mut hist = vec![0u64; levels];
    let (mut scr, mut scr_filled) = (0u64, 0u64);
    for (&a, &f) in attr.iter().zip(&filled) {
        let (s, r) = precast::attributes::unpack(a);
        hist[(r as usize).min(levels - 1)] += 1;
        scr += s as u64;
        scr_filled += (s && f) as u64;
    }
    let n = attr.len() as f64;
    println!(
        "attributes of {} (E_b = {}, {} bits): pass {}",
        scene.display(),
        opts.eb,
        opts.bits,
        fmt_ms(ms)
    );
    println!(
        "RMF: {:.2}% of voxel regions use (SC)R; {scr_filled} of them hold a non-zero voxel tau or sigma (the others are skipped by the ray caster)",
        100.0 * scr as f64 / n
    );
    println!("RRL histogram:");
    for (l, c) in hist.iter().enumerate() {
        println!("  {l:3}: {c:8} ({:5.2}%)", 100.0 * *c as f64 / n);
    }
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let plane = (nx * ny) as usize;
    let off = z as usize * plane;
    let top = (levels - 1).max(1) as f64;
    let rrl: Vec<u8> = attr[off..off + plane]
        .iter()
        .map(|&a| (precast::attributes::unpack(a).1 as f64 / top * 255.0).round() as u8)
        .collect();
    let rmf: Vec<u8> = attr[off..off + plane]
        .iter()
        .map(|&a| {
            if precast::attributes::unpack(a).0 {
                255
            } else {
                0
            }
        })
        .collect();
    let dmax = d
        .iter()
        .cloned()
        .fold(0.0f32, f32::max)
        .max(f32::MIN_POSITIVE);
    // D(c) spans decades: log scale from dmax/1e4 to dmax.
    let dimg: Vec<u8> = d[off..off + plane]
        .iter()
        .map(|&v| {
            if v <= 0.0 {
                0
            } else {
                ((1.0 + (v / dmax).log10() / 4.0).clamp(0.0, 1.0) * 255.0).round() as u8
            }
        })
        .collect();
    for (name, px) in [("rrl", &rrl), ("rmf", &rmf), ("d", &dimg)] {
        let p = out.join(format!("{name}_z{z}.png"));
        save_gray_png(&p, nx, ny, px)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}

fn experiment_cmd(
    scene: &Path,
    cfg: &precast::experiment::ExperimentConfig,
    device: Option<String>,
    validate: bool,
) -> Result<()> {
    let sc = load_scene(scene)?;
    let ctx = context(device, validate)?;
    let total = 1 + 2 * cfg.steps.len() + cfg.ebs.len() * cfg.bits.len();
    let bar = indicatif::ProgressBar::new(total as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "[{bar:30}] {pos}/{len} {msg} ({elapsed} elapsed, ~{eta} left)",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let report = precast::experiment::run(&sc, cfg, ctx.clone(), Some(&bar))?;
    bar.finish_and_clear();
    check_validation(&ctx)?;
    let reference = if report.reference_reused {
        "reused from cache".to_string()
    } else {
        format!("rendered ({})", fmt_ms(report.reference_ms))
    };
    println!(
        "{} on {} at {}x{}; reference {reference}",
        report.scene, report.device, cfg.size, cfg.size
    );
    println!(
        "{:<9} {:>6} {:>5} {:>4} {:>10} {:>10} {:>9} {:>8}",
        "method", "step", "E_b", "bits", "GPU ms", "wall ms", "smp/ray", "RMS"
    );
    let o = |v: Option<String>| v.unwrap_or_default();
    for r in &report.rows {
        println!(
            "{:<9} {:>6} {:>5} {:>4} {:>10.1} {:>10.1} {:>9.1} {:>8.3}",
            r.method,
            o(r.step.map(|v| v.to_string())),
            o(r.eb.map(|v| v.to_string())),
            o(r.bits.map(|v| v.to_string())),
            r.gpu_ms,
            r.wall_ms,
            r.samples_per_ray,
            r.rms
        );
    }
    println!("Table 1, bytes per voxel (allocated images/buffers; texel formats; the paper):");
    for t in &report.table1 {
        println!(
            "  {:<20} {:>6.3}  {:>6.3}  (paper {:.1})",
            t.method, t.bytes_per_voxel, t.memory.texel_bytes_per_voxel, t.paper_bytes_per_voxel
        );
    }
    let t2 = &report.table2;
    println!(
        "Table 2, attribute pass: tau/sigma evaluation {}, wavelets + attributes {}, RMF support check {}",
        fmt_ms(t2.evaluation_ms),
        fmt_ms(t2.wavelet_ms),
        fmt_ms(t2.support_ms)
    );
    println!("wrote {}", cfg.out.display());
    Ok(())
}
