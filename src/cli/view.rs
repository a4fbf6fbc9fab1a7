//! `precast view`: the walk-through viewer (`precast::viewer`), interactive
//! or scripted.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use super::{parse_size, RenderArgs};

/// Walk through a scene in a window (X11 or Wayland). Keys: press H in
/// the window, or see README.md.
#[derive(clap::Args)]
pub struct Args {
    /// The scene file (.toml).
    scene: PathBuf,
    #[command(flatten)]
    args: RenderArgs,
    /// Scripted: render this many frames of the scene's camera path, then exit.
    #[arg(long, value_name = "K")]
    frames: Option<u32>,
    /// Scripted: save the last frame (without the overlay) as PNG.
    #[arg(long, value_name = "FILE")]
    screenshot: Option<PathBuf>,
    /// Scripted: orbit this many degrees about the camera's up axis over
    /// the frames (default a full turn, as `batch --orbit`; 0 for a still
    /// camera), ending at the scene's camera.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = super::ORBIT_DEGREES,
        allow_negative_numbers = true
    )]
    orbit: f64,
    /// Scripted: after frame K, resize the window to WxH (K:WxH, or K:N
    /// for NxN).
    #[arg(long, value_name = "K:WxH")]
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
}

pub fn run(a: Args) -> Result<()> {
    let sc = a.args.load_scene(&a.scene)?;
    let opts = a.args.options(&sc)?;
    if !a.orbit.is_finite() {
        bail!(
            "--orbit must be a finite number of degrees, got {}",
            a.orbit
        );
    }
    if a.frames == Some(0) {
        bail!("--frames must be at least 1");
    }
    if a.screenshot.is_some() && a.frames.is_none() {
        bail!("--screenshot needs --frames (interactively, press P)");
    }
    let resize = match a.resize {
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
        scene: a.scene,
        size: [opts.width, opts.height],
        frames: a.frames,
        screenshot: a.screenshot,
        orbit: a.orbit,
        resize,
        vsync: !a.no_vsync,
        progressive: !a.no_progressive,
        device: a.args.device.clone(),
        validate: a.args.validate,
        render: opts,
    })?;
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    }
    if report.validation_errors > 0 {
        bail!(
            "{} Vulkan validation error(s):\n{}",
            report.validation_errors,
            report.validation_messages.join("\n")
        );
    }
    Ok(())
}
