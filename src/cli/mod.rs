//! The `precast` command line: one module per command, each with its clap
//! arguments and a `run`; here the command enum and what several commands
//! share (the render flags and the one function that applies them to a
//! scene's options, context creation, the validation check).
//!
//! Conventions every command keeps: files are written under `-o/--out`, an
//! image size is `--size WxH` (or N for NxN, [`parse_size`]), `--orbit`
//! defaults to a full turn ([`ORBIT_DEGREES`]), long work shows one style
//! of progress bar on stderr ([`progress`], off with `--quiet`), and every
//! argument has help text (a test walks the tree).
//!
//! Library errors are wrapped with `anyhow` context here and printed as one
//! clear message with exit status 1 (`main.rs`); no library logic lives in
//! this tree.

pub mod attributes;
pub mod batch;
pub mod bench;
pub mod composite;
pub mod experiment;
pub mod info;
pub mod progress;
pub mod render;
pub mod rms;
pub mod view;
pub mod volume;

use std::path::Path;
use std::sync::Arc;

use anyhow::{bail, Context as _, Result};
use clap::{Parser, Subcommand};

use precast::clip::{Clip, ClipPlane};
use precast::gpu::{Context, ContextOptions};
use precast::params::{Method, RenderOptions, TexFormat};
use precast::scene::{LoadOptions, Scene};

#[derive(Parser)]
#[command(
    name = "precast",
    version,
    about = "Controlled-precision volume ray casting on Vulkan (Sano et al. 2000)"
)]
pub struct Cli {
    /// No progress bars or progress notes on stderr (errors still print;
    /// bars are also hidden whenever stderr is not a terminal).
    #[arg(short, long, global = true)]
    quiet: bool,
    #[command(subcommand)]
    cmd: Cmd,
}

// Each command's help is its `Args` struct's doc comment.
#[derive(Subcommand)]
enum Cmd {
    Render(render::Args),
    Rms(rms::Args),
    Info(info::Args),
    Attributes(attributes::Args),
    Experiment(experiment::Args),
    Inspect(volume::InspectArgs),
    Convert(volume::ConvertArgs),
    View(view::Args),
    Bench(bench::Args),
    Batch(batch::Args),
    Composite(composite::Args),
}

/// The default `--orbit` of `view` and `batch`: with `--frames`, a full
/// turn about the camera's up axis over the frames (a turntable).
pub const ORBIT_DEGREES: f64 = 360.0;

/// Runs one parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    progress::set_quiet(cli.quiet);
    match cli.cmd {
        Cmd::Render(a) => render::run(a),
        Cmd::Rms(a) => rms::run(a),
        Cmd::Info(a) => info::run(a),
        Cmd::Attributes(a) => attributes::run(a),
        Cmd::Experiment(a) => experiment::run(a),
        Cmd::Inspect(a) => volume::inspect(a),
        Cmd::Convert(a) => volume::convert(a),
        Cmd::View(a) => view::run(a),
        Cmd::Bench(a) => bench::run(a),
        Cmd::Batch(a) => batch::run(a),
        Cmd::Composite(a) => composite::run(a),
    }
}

/// Options shared by commands that render: each overrides the field of
/// the scene's `[render]` table ([`RenderOptions`]) it names.
#[derive(clap::Args, Clone, Default)]
pub struct RenderArgs {
    /// Ray-casting method (default: the scene's [render] method).
    #[arg(long, value_enum)]
    pub method: Option<Method>,
    /// What the rays do with their samples: composite them, or project the
    /// value along the ray: its largest (mip), smallest (minip) or mean
    /// (average), with R(SC) or (SC)R values at the constant --step, or
    /// with --method adaptive --pixel-error E within E (default: the
    /// scene's [render] blend). Without --method on a scene whose method is
    /// the adaptive one and no pixel budget, a projection uses R(SC).
    #[arg(long, value_enum)]
    pub blend: Option<precast::blend::Blend>,
    /// Constant step of R(SC) / (SC)R, in voxels.
    #[arg(long, allow_negative_numbers = true)]
    pub step: Option<f64>,
    /// The adaptive method's E_b (0..255 gray levels): the paper's bound on
    /// the midpoint-rule error of one voxel segment's integral, counted from
    /// full transmittance (Eqs. 6 and 9-12). It is not a bound on a pixel.
    #[arg(long, allow_negative_numbers = true)]
    pub eb: Option<f64>,
    /// RRL bits of the adaptive method (1..7).
    #[arg(long)]
    pub bits: Option<u32>,
    /// Image size WxH (or N for NxN).
    #[arg(long)]
    pub size: Option<String>,
    /// Format of the voxel tau/sigma textures.
    #[arg(long, value_enum)]
    pub format: Option<TexFormat>,
    /// The adaptive method's per-pixel mode: every pixel within E gray
    /// levels of the exact integral of the same model (reconstruction,
    /// classification, shading), to the accuracy of the error model
    /// (docs/design.md). Replaces --eb / --bits.
    #[arg(long, value_name = "E", allow_negative_numbers = true)]
    pub pixel_error: Option<f64>,
    /// Per-pixel mode: render first at C times E's a priori budget, then
    /// again at E only the pixels whose a posteriori estimate exceeds E
    /// (1..=64; default 1: one pass, every pixel's a priori bound within
    /// E).
    #[arg(long, value_name = "C", allow_negative_numbers = true)]
    pub refine: Option<f64>,
    /// No early ray termination (by default a ray stops once what could
    /// still reach its pixel is at most 0.1 gray level; in the per-pixel
    /// mode, at most the part of the budget the ray has left).
    #[arg(long)]
    pub no_ert: bool,
    /// RMF tolerance: largest |Haar coefficient| counted as zero.
    #[arg(long, allow_negative_numbers = true)]
    pub rmf_tolerance: Option<f64>,
    /// (SC)R reads the plain R8 tau/sigma textures (2 B/voxel) instead of
    /// their cell-gathered copy (16 B/voxel more, about 4x faster on
    /// llvmpipe; the same image up to f32 rounding).
    #[arg(long)]
    pub scr_plain: bool,
    /// Clip box lower corner X,Y,Z (world units; replaces the scene's
    /// [clip] min).
    #[arg(long, value_name = "X,Y,Z", allow_negative_numbers = true)]
    pub clip_min: Option<String>,
    /// Clip box upper corner X,Y,Z (world units).
    #[arg(long, value_name = "X,Y,Z", allow_negative_numbers = true)]
    pub clip_max: Option<String>,
    /// A clip plane NX,NY,NZ,PX,PY,PZ: keeps the side its normal N points
    /// to, through the point P (world units; repeat for up to 4; replaces
    /// the scene's planes).
    #[arg(long, value_name = "N,P", allow_negative_numbers = true)]
    pub clip_plane: Vec<String>,
    /// Render the whole volume, ignoring the scene's [clip].
    #[arg(long)]
    pub no_clip: bool,
    /// Look at the volume from this side of the patient (orthographic,
    /// framing its patient box; replaces the scene's camera). The file's
    /// orientation places the patient; a volume that stores none is taken
    /// as RAS.
    #[arg(long, value_enum)]
    pub view: Option<precast::orientation::View>,
    /// Cap on the device memory a GPU render allocates: bytes, or with a
    /// unit (512MiB, 2G; K/M/G/T are powers of 1024, kB/MB/GB powers of
    /// 1000). Default: the scene's [render] memory_budget, else the largest
    /// device-local heap. A volume whose render does not fit it, or
    /// maxImageDimension3D, renders in bricks (the same image).
    #[arg(long, value_name = "BYTES")]
    pub memory_budget: Option<String>,
    /// Cap on the host memory a file volume may take (same units). Default:
    /// the scene's [volume] host_memory_budget, else half the machine's
    /// memory. An uncompressed raw, MetaImage or NRRD volume beyond it is
    /// not read whole: its GPU renders run in bricks read from the file
    /// (the same image).
    #[arg(long, value_name = "BYTES")]
    pub host_memory_budget: Option<String>,
    /// Vulkan device by index or name substring (see `precast info`).
    #[arg(long)]
    pub device: Option<String>,
    /// Turn on the Vulkan validation layer (also PRECAST_VALIDATE=1).
    #[arg(long)]
    pub validate: bool,
}

impl RenderArgs {
    /// The one place flags override a scene's render options; the result
    /// is validated.
    pub fn apply(&self, mut o: RenderOptions) -> Result<RenderOptions> {
        if let Some(m) = self.method {
            o.method = m;
        }
        if let Some(b) = self.blend {
            o.blend = b;
        }
        if let Some(v) = self.step {
            o.step = v;
        }
        if let Some(v) = self.eb {
            o.eb = v;
        }
        if let Some(v) = self.bits {
            o.bits = v;
        }
        if let Some(e) = self.pixel_error {
            o.pixel_error = Some(e);
        }
        if let Some(c) = self.refine {
            o.refine = c;
        }
        if self.no_ert {
            o.ert_residual = 0.0;
        }
        if let Some(s) = &self.size {
            (o.width, o.height) = parse_size(s)?;
        }
        if let Some(f) = self.format {
            o.tau_sigma_format = f;
        }
        if let Some(t) = self.rmf_tolerance {
            o.rmf_tolerance = t;
        }
        if self.scr_plain {
            o.scr_cells = false;
        }
        if self.no_clip {
            o.clip = Clip::default();
        }
        if let Some(b) = &self.memory_budget {
            o.memory_budget = Some(
                precast::bytes::parse(b).map_err(|e| anyhow::anyhow!("--memory-budget: {e}"))?,
            );
        }
        if let Some(s) = &self.clip_min {
            o.clip.min = Some(parse_numbers::<3>(s, "--clip-min")?);
        }
        if let Some(s) = &self.clip_max {
            o.clip.max = Some(parse_numbers::<3>(s, "--clip-max")?);
        }
        if !self.clip_plane.is_empty() {
            o.clip.plane = self
                .clip_plane
                .iter()
                .map(|s| {
                    let v = parse_numbers::<6>(s, "--clip-plane")?;
                    Ok(ClipPlane {
                        normal: [v[0], v[1], v[2]],
                        point: [v[3], v[4], v[5]],
                    })
                })
                .collect::<Result<_>>()?;
        }
        if self.blend.is_some() && self.method.is_none() {
            o.project_by_default();
        }
        o.validate()
            .map_err(|m| anyhow::anyhow!("invalid option: {m}"))?;
        Ok(o)
    }

    /// How scenes load under these flags.
    pub fn load_options(&self) -> Result<LoadOptions> {
        load_options(self.host_memory_budget.as_deref())
    }

    /// Loads `path` under these flags (see [`load_scene`]).
    pub fn load_scene(&self, path: &Path) -> Result<Scene> {
        let mut sc = load_scene_with(path, &self.load_options()?)?;
        if let Some(view) = self.view {
            let (w, h) = match &self.size {
                Some(s) => parse_size(s)?,
                None => (sc.render.width, sc.render.height),
            };
            let camera = sc.anatomical_camera(view, f64::from(w) / f64::from(h.max(1)));
            sc.set_camera(camera);
        }
        Ok(sc)
    }

    /// `scene`'s render options with these flags applied.
    pub fn options(&self, scene: &Scene) -> Result<RenderOptions> {
        self.apply(scene.render.clone())
    }
}

/// `N` comma-separated numbers (the value of flag `flag`).
pub fn parse_numbers<const N: usize>(s: &str, flag: &str) -> Result<[f64; N]> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != N {
        bail!("{flag} takes {N} comma-separated numbers, got '{s}'");
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .trim()
            .parse()
            .with_context(|| format!("{flag}: '{}' is not a number", p.trim()))?;
    }
    Ok(out)
}

/// An image size: `WxH`, or `N` for `NxN`.
pub fn parse_size(s: &str) -> Result<(u32, u32)> {
    let whole = |part: &str, what: &str| -> Result<u32> {
        part.trim()
            .parse()
            .with_context(|| format!("--size {what} '{part}' is not a whole number"))
    };
    match s.split_once(['x', 'X']) {
        Some((w, h)) => Ok((whole(w, "width")?, whole(h, "height")?)),
        None if !s.trim().is_empty() && s.trim().bytes().all(|b| b.is_ascii_digit()) => {
            let n = whole(s, "edge")?;
            Ok((n, n))
        }
        None => bail!("--size must look like 256x256 (or 256 for a square), got '{s}'"),
    }
}

/// A Vulkan context for `device`, with validation if asked for.
pub fn context(device: Option<String>, validate: bool) -> Result<Arc<Context>> {
    let mut opts = ContextOptions::from_env(device);
    opts.validation |= validate;
    Ok(Context::new(&opts)?)
}

/// Fails if the validation layer reported errors during the run.
pub fn check_validation(ctx: &Context) -> Result<()> {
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
pub fn load_scene(path: &Path) -> Result<Scene> {
    load_scene_with(path, &LoadOptions::default())
}

/// How scenes load under `--host-memory-budget` `budget`.
pub fn load_options(budget: Option<&str>) -> Result<LoadOptions> {
    Ok(LoadOptions {
        host_memory_budget: budget
            .map(precast::bytes::parse)
            .transpose()
            .map_err(|e| anyhow::anyhow!("--host-memory-budget: {e}"))?,
    })
}

/// [`load_scene`] with `opts`.
pub fn load_scene_with(path: &Path, opts: &LoadOptions) -> Result<Scene> {
    Scene::load_with(path, opts).map_err(|e| match e {
        precast::error::Error::Scene { .. } => anyhow::Error::new(e),
        other => anyhow::Error::new(other).context(format!("scene {}", path.display())),
    })
}

/// `12.34 ms`, or `n/a` where a device has no timestamps.
pub fn fmt_ms(v: Option<f64>) -> String {
    v.map(|v| format!("{v:.2} ms"))
        .unwrap_or_else(|| "n/a".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(parse_size("256x128").ok(), Some((256, 128)));
        assert_eq!(parse_size("64X64").ok(), Some((64, 64)));
        assert_eq!(parse_size("96").ok(), Some((96, 96)));
        assert_eq!(parse_size(" 8 x 9 ").ok(), Some((8, 9)));
        for bad in ["", "abc", "x", "3x", "-4", "4.5"] {
            assert!(parse_size(bad).is_err(), "{bad:?}");
        }
    }

    /// Every subcommand and every argument of the command tree says what
    /// it is for in `--help` (positional ones included), so a new flag
    /// without a doc comment fails here rather than printing a bare name.
    #[test]
    fn every_command_and_argument_has_help() {
        use clap::CommandFactory;
        fn walk(cmd: &clap::Command, path: &str, missing: &mut Vec<String>) {
            for arg in cmd.get_arguments() {
                if arg.get_help().is_none() {
                    missing.push(format!("{path} {}", arg.get_id()));
                }
            }
            for sub in cmd.get_subcommands() {
                let path = format!("{path} {}", sub.get_name());
                if sub.get_about().is_none() {
                    missing.push(path.clone());
                }
                walk(sub, &path, missing);
            }
        }
        let mut cmd = Cli::command();
        cmd.build();
        let mut missing = Vec::new();
        walk(&cmd, "precast", &mut missing);
        assert!(missing.is_empty(), "no help text: {missing:?}");
        // The walk saw the whole tree: every command, their flattened
        // render flags, and the global flag in each.
        let render = cmd.find_subcommand("render").expect("render");
        for id in ["scene", "out", "backend", "size", "quiet"] {
            assert!(render.get_arguments().any(|a| a.get_id() == id), "{id}");
        }
        assert_eq!(cmd.get_subcommands().count(), 12, "11 commands and help");
    }

    /// The commands that write files all take `-o` and `--out` for it.
    #[test]
    fn file_writers_take_dash_o_and_out() {
        use clap::CommandFactory;
        let cmd = Cli::command();
        for name in ["render", "composite", "batch", "attributes", "experiment"] {
            let sub = cmd.find_subcommand(name).expect(name);
            let out = sub
                .get_arguments()
                .find(|a| a.get_id() == "out")
                .unwrap_or_else(|| panic!("{name} has no --out"));
            assert_eq!(out.get_short(), Some('o'), "{name}");
            assert_eq!(out.get_long(), Some("out"), "{name}");
        }
    }

    /// `view` and `batch` orbit the same default angle (a full turn).
    #[test]
    fn orbit_defaults_agree() {
        use clap::CommandFactory;
        let cmd = Cli::command();
        for name in ["view", "batch"] {
            let orbit = cmd
                .find_subcommand(name)
                .and_then(|s| s.get_arguments().find(|a| a.get_id() == "orbit"))
                .unwrap_or_else(|| panic!("{name} has no --orbit"));
            let default: Vec<_> = orbit.get_default_values().to_vec();
            assert_eq!(default, ["360"], "{name}");
        }
    }

    #[test]
    fn number_lists() {
        assert_eq!(
            parse_numbers::<3>("1,-2.5, 3", "--f").ok(),
            Some([1.0, -2.5, 3.0])
        );
        for bad in ["", "1,2", "1,2,3,4", "1,x,3", "1,,3"] {
            let e = parse_numbers::<3>(bad, "--f").unwrap_err().to_string();
            assert!(e.contains("--f"), "{bad:?}: {e}");
        }
    }
}
