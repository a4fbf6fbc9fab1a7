//! `precast batch`: a list of scenes, or an orbit of one, rendered as one
//! shard of a job array (`precast::batch` plans it).

use std::collections::hash_map::Entry;
use std::collections::HashMap;
use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::batch::{self, Shard};
use precast::render::{Backend, Renderer};

use super::progress::Bar;
use super::{check_validation, context, RenderArgs};

/// Render a list of scenes (one path per line) or an orbit of one scene
/// (`--frames`), or one shard of it: job j belongs to shard j mod N.
#[derive(clap::Args)]
pub struct Args {
    /// A list file, or a scene (.toml) with --frames.
    input: PathBuf,
    /// Output folder (created if missing).
    #[arg(short, long, value_name = "DIR")]
    out: PathBuf,
    /// Render only shard i of N (0-based: i in 0..N).
    #[arg(long, value_name = "i/N")]
    shard: Option<String>,
    /// With a scene: the number of orbit frames.
    #[arg(long, value_name = "K")]
    frames: Option<u32>,
    /// With --frames: the orbit's whole angle about the camera's up axis,
    /// in degrees over the frames (default a full turn; as `view --orbit`).
    /// Frame 0 is the scene's camera, frame k turned k x DEG / K.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = super::ORBIT_DEGREES,
        allow_negative_numbers = true
    )]
    orbit: f64,
    #[command(flatten)]
    args: RenderArgs,
    /// Where to render: the Vulkan device, or the f64 CPU reference.
    #[arg(long, value_enum, default_value = "gpu")]
    backend: Backend,
    /// Write 16-bit gray PNGs (as `render --png16`).
    #[arg(long)]
    png16: bool,
}

pub fn run(a: Args) -> Result<()> {
    let shard = match &a.shard {
        Some(s) => Shard::parse(s).map_err(|e| anyhow::anyhow!("--shard: {e}"))?,
        None => Shard::ALL,
    };
    let is_scene = a.input.extension().is_some_and(|e| e == "toml");
    let jobs = match (is_scene, a.frames) {
        (true, Some(k)) => {
            let sc = a.args.load_scene(&a.input)?;
            batch::orbit_jobs(&a.input, &sc.camera, k, a.orbit)?
        }
        (true, None) => bail!(
            "{} is a scene: give --frames K for an orbit, or a list file of scenes",
            a.input.display()
        ),
        (false, Some(_)) => bail!("--frames takes a scene (.toml), not a list"),
        (false, None) => batch::list_jobs(&a.input)?,
    };
    let total = jobs.len();
    let mine = batch::select(jobs, shard);
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    let ctx = match a.backend {
        Backend::Gpu => Some(context(a.args.device.clone(), a.args.validate)?),
        Backend::Cpu => None,
    };
    let bar = Bar::new(mine.len() as u64, "jobs");
    // One renderer per scene: an orbit's frames reuse its attributes.
    let mut renderers: HashMap<PathBuf, (precast::scene::Scene, Renderer)> = HashMap::new();
    for job in &mine {
        bar.set_message(job.scene.display().to_string());
        let (sc, r) = match renderers.entry(job.scene.clone()) {
            Entry::Occupied(e) => e.into_mut(),
            Entry::Vacant(e) => {
                let sc = a.args.load_scene(&job.scene)?;
                let r = Renderer::new(&sc, a.backend, ctx.clone())
                    .with_context(|| format!("scene {}", job.scene.display()))?;
                e.insert((sc, r))
            }
        };
        let opts = a
            .args
            .options(sc)
            .with_context(|| format!("job {} ({})", job.number, job.scene.display()))?;
        let camera = job.camera.unwrap_or(sc.camera);
        let res = r.render(&camera, &opts)?;
        if let Some(c) = &ctx {
            check_validation(c)?;
        }
        let path = a.out.join(&job.output);
        // Gray, or RGBA for a colour scene (as `render`).
        res.save_png(&path, a.png16)?;
        bar.println(format_args!(
            "job {}/{total} {} -> {} ({:.1} ms)",
            job.number,
            job.scene.display(),
            path.display(),
            res.stats.wall_ms
        ));
        bar.inc();
    }
    drop(bar);
    println!(
        "shard {}/{}: {} of {total} jobs",
        shard.index,
        shard.count,
        mine.len()
    );
    Ok(())
}
