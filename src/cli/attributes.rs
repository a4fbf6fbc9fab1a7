//! `precast attributes`: run the pre-pass and look at what it decided.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::attribute_maps::{self, AttributeSummary};
use precast::params::Method;
use precast::picture::save_gray_png;
use precast::render::Backend;

use super::{check_validation, context, fmt_ms, RenderArgs};

/// Run the attribute pass; print the RRL histogram and RMF fraction and
/// write PNG slices of RRL, RMF and D(c).
#[derive(clap::Args)]
pub struct Args {
    /// The scene file (.toml).
    scene: PathBuf,
    #[command(flatten)]
    args: RenderArgs,
    /// Folder for the slice PNGs (created if missing).
    #[arg(short, long, value_name = "DIR", default_value = "attributes")]
    out: PathBuf,
    /// Slice (z index) to write; default the middle.
    #[arg(long, value_name = "Z")]
    slice: Option<u32>,
    /// Where to run the pass: the Vulkan device, or the f64 CPU reference.
    #[arg(long, value_enum, default_value = "gpu")]
    backend: Backend,
}

pub fn run(a: Args) -> Result<()> {
    let sc = a.args.load_scene(&a.scene)?;
    let mut opts = a.args.options(&sc)?;
    opts.method = Method::Adaptive;
    let [nx, ny, nz] = sc.volume.dims();
    let z = a.slice.unwrap_or(nz / 2);
    if z >= nz {
        bail!("--slice {z} is outside the volume (0..{nz})");
    }
    let (attr, d, ms, filled) = match a.backend {
        Backend::Gpu => {
            let ctx = context(a.args.device.clone(), a.args.validate)?;
            let mut g = precast::gpu::GpuRenderer::new(&ctx, &sc.volume)?;
            let r = g.read_attributes(&sc.camera, &sc.transfer, &opts)?;
            check_validation(&ctx)?;
            let filled = attribute_maps::holds_something(&r.tau, &r.sigma);
            (r.attr, r.d, r.gpu_ms, filled)
        }
        Backend::Cpu => {
            let t = std::time::Instant::now();
            let r = precast::cpu::attributes::compute(
                sc.volume
                    .whole()
                    .with_context(|| format!("scene {}", a.scene.display()))?,
                &sc.transfer,
                &opts,
                true,
            );
            let filled = attribute_maps::holds_something(&r.voxels.tau, &r.voxels.sigma);
            (r.attr, r.d, Some(t.elapsed().as_secs_f64() * 1e3), filled)
        }
    };
    let s = AttributeSummary::of(&attr, &filled, opts.eb, opts.bits);
    println!(
        "attributes of {} (E_b = {}, {} bits): pass {}",
        a.scene.display(),
        opts.eb,
        opts.bits,
        fmt_ms(ms)
    );
    println!(
        "RMF: {:.2}% of voxel regions use (SC)R; {} of them hold a non-zero voxel tau or sigma (the others are skipped by the ray caster)",
        s.percent(s.scr_regions),
        s.nonempty_scr_regions
    );
    println!("RRL histogram:");
    for (l, &c) in s.rrl_histogram.iter().enumerate() {
        println!("  {l:3}: {c:8} ({:5.2}%)", s.percent(c));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    let slices = [
        (
            "rrl",
            attribute_maps::rrl_slice(&attr, [nx, ny], z, opts.eb, opts.bits),
        ),
        ("rmf", attribute_maps::rmf_slice(&attr, [nx, ny], z)),
        ("d", attribute_maps::d_slice(&d, [nx, ny], z)),
    ];
    for (name, px) in slices {
        let p = a.out.join(format!("{name}_z{z}.png"));
        save_gray_png(&p, nx, ny, &px)?;
        println!("wrote {}", p.display());
    }
    Ok(())
}
