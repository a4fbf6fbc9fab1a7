//! `precast render`: one image of a scene, with its statistics.

use std::path::PathBuf;

use anyhow::{bail, Context as _, Result};

use precast::batch::Shard;
use precast::brick::Brick;
use precast::render::{Backend, Renderer};

use super::progress::Bar;
use super::{check_validation, context, fmt_ms, RenderArgs};

/// Render a scene to an 8-bit gray PNG (16-bit with --png16), or to an
/// OpenEXR file (name ending in .exr) with intensity, alpha and depth.
#[derive(clap::Args)]
pub struct Args {
    /// The scene file (.toml).
    scene: PathBuf,
    /// The image to write: .png, or .exr for OpenEXR.
    #[arg(short, long, value_name = "FILE")]
    out: PathBuf,
    #[command(flatten)]
    args: RenderArgs,
    /// Where to render: the Vulkan device, or the f64 CPU reference.
    #[arg(long, value_enum, default_value = "gpu")]
    backend: Backend,
    /// Print a one-line JSON summary.
    #[arg(long)]
    json: bool,
    /// Write a 16-bit gray PNG holding round(256 x intensity), clamped, so
    /// comparisons resolve 1/256 gray level.
    #[arg(long)]
    png16: bool,
    /// Write gray + alpha (alpha = 1 - transmittance, straight: gray =
    /// intensity / alpha), 8-bit or with --png16 16-bit.
    #[arg(long)]
    alpha: bool,
    /// Per-pixel mode: write each pixel's error as a 16-bit gray PNG on the
    /// same scale (round(256 x error)): its a posteriori estimate, or with
    /// --error-map-kind bound its a priori bound.
    #[arg(long, value_name = "FILE.png")]
    error_map: Option<PathBuf>,
    /// What --error-map writes.
    #[arg(long, value_enum, default_value = "estimate")]
    error_map_kind: MapKind,
    /// After the image, render it N more times, rerunning the pre-pass each
    /// time, and report the median pass times as `steady` (GPU): the
    /// first render's times include one-time costs (a driver's compile at a
    /// pipeline's first dispatch), these do not.
    #[arg(long, value_name = "N")]
    steady: Option<u32>,
    /// Render part i of N (0-based) of a bricked render: a slab of regions
    /// along the axis most aligned with the view, written as OpenEXR with
    /// its place along each ray, for `precast composite` (no early ray
    /// termination; not the per-pixel mode).
    #[arg(long, value_name = "i/N")]
    brick: Option<String>,
}

/// Median pass times of the `--steady` renders.
#[derive(serde::Serialize)]
struct Steady {
    renders: u32,
    attribute_ms: Option<f64>,
    raycast_ms: Option<f64>,
}

pub fn run(a: Args) -> Result<()> {
    let sc = a.args.load_scene(&a.scene)?;
    let mut opts = a.args.options(&sc)?;
    let exr = a
        .out
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
    let part = match &a.brick {
        Some(s) => {
            let shard = Shard::parse(s).map_err(|e| anyhow::anyhow!("--brick: {e}"))?;
            if !exr {
                bail!("--brick writes a part for `precast composite`: give -o PART.exr");
            }
            let b = Brick::for_view(&sc.volume, &sc.camera, shard)
                .map_err(|e| anyhow::anyhow!("--brick: {e}"))?;
            opts.brick = Some(b);
            opts.validate()
                .map_err(|m| anyhow::anyhow!("invalid option: {m}"))?;
            Some(shard)
        }
        None => None,
    };
    if a.steady.is_some() && a.backend != Backend::Gpu {
        bail!("--steady times GPU passes; it needs --backend gpu");
    }
    if a.steady == Some(0) {
        bail!("--steady needs at least 1 render");
    }
    if a.error_map.is_some() && opts.pixel_error.is_none() {
        bail!("--error-map needs the per-pixel mode (--pixel-error E): only it bounds pixels");
    }
    if a.error_map.is_some() && a.error_map_kind == MapKind::Estimate {
        opts.estimate = true;
    }
    let ctx = match a.backend {
        Backend::Gpu => Some(context(a.args.device.clone(), a.args.validate)?),
        Backend::Cpu => None,
    };
    let mut r = Renderer::new(&sc, a.backend, ctx.clone())
        .with_context(|| format!("scene {}", a.scene.display()))?;
    // The CPU renders a row at a time (a colour table: each component's
    // rows in turn); a bricked GPU render steps once per brick pass, a
    // large attribute pass once per slab (the bar draws only then: other
    // GPU renders leave it untouched).
    let bar = (!a.json).then(|| match a.backend {
        Backend::Cpu => {
            let components = if sc.transfer.is_colour() { 3 } else { 1 };
            let b = Bar::new(u64::from(opts.height) * components, "rows");
            b.set_message(format!("rendering {} on the CPU", opts.method.name()));
            b
        }
        Backend::Gpu => Bar::new(0, "steps"),
    });
    let res = r.render_with_progress(&sc.camera, &opts, bar.as_ref().map(Bar::inner))?;
    drop(bar);
    let steady = match a.steady {
        Some(n) => {
            let (mut attr, mut cast) = (Vec::new(), Vec::new());
            for _ in 0..n {
                if let Some(g) = r.gpu() {
                    g.forget_attributes();
                }
                let s = r.render(&sc.camera, &opts)?.stats;
                attr.extend(s.attribute_ms);
                cast.extend(s.raycast_ms);
            }
            Some(Steady {
                renders: n,
                attribute_ms: precast::stats::median(attr),
                raycast_ms: precast::stats::median(cast),
            })
        }
        None => None,
    };
    // A render the validation layer objected to writes no image.
    if let Some(c) = &ctx {
        check_validation(c)?;
    }
    if let Some(shard) = part {
        let id = precast::parts::render_id(&sc, &sc.camera, &opts)?;
        precast::parts::save(&a.out, &res, shard.index, shard.count, &id)?;
    } else {
        // Colour renders are RGBA (straight alpha = 1 - T) with or without
        // --alpha.
        res.save(&a.out, a.png16, a.alpha)?;
    }
    if let Some(path) = &a.error_map {
        let map = match a.error_map_kind {
            // (A projection's bound is made per ray from its own samples:
            // its one map.)
            MapKind::Estimate if opts.blend.projects() => res.error_map.as_ref(),
            MapKind::Estimate => res.error_estimate.as_ref(),
            MapKind::Bound => res.error_map.as_ref(),
        };
        match map {
            Some(m) => m.save_png16(path)?,
            None => bail!(
                "--error-map: this render made no {} (a bricked render, one over the memory \
                 budget, makes no estimate; --error-map-kind bound writes its bound)",
                a.error_map_kind.name()
            ),
        }
    }
    let s = &res.stats;
    if a.json {
        let mut v = serde_json::to_value(s)?;
        if let (Some(st), Some(map)) = (&steady, v.as_object_mut()) {
            map.insert("steady".into(), serde_json::to_value(st)?);
        }
        println!("{v}");
        return Ok(());
    }
    println!(
        "{}: {} {}x{} on {} — {} samples ({:.1}/ray, {:.0}% (SC)R), ray casting {}, attributes {}, wall {:.1} ms{}{}",
        a.out.display(),
        s.method,
        s.width,
        s.height,
        s.device,
        s.samples,
        s.mean_samples_per_ray,
        100.0 * s.scr_fraction,
        fmt_ms(s.raycast_ms),
        if s.attributes_reused { "reused".into() } else { fmt_ms(s.attribute_ms) },
        s.wall_ms,
        match s.bricks {
            Some(n) => format!(" in {n} bricks"),
            None => String::new(),
        },
        if s.pipelines.is_empty() {
            String::new()
        } else {
            format!(" (of which building {} pipelines {:.1} ms)", s.pipelines.len(), s.pipeline_ms)
        }
    );
    if let (Some(budget), Some(max), Some(mean), Some(over)) = (
        s.pixel_error,
        s.error_bound_max,
        s.error_bound_mean,
        s.error_bound_over,
    ) {
        println!(
            "pixel budget {budget} gray levels: a priori bound max {max:.3}, mean {mean:.3}; {:.3}% of pixels over it",
            100.0 * over
        );
        if let (Some(emax), Some(emean)) = (s.error_estimate_max, s.error_estimate_mean) {
            println!("  a posteriori estimate max {emax:.3}, mean {emean:.3}");
        }
        if let (Some(c), Some(n), Some(share)) =
            (s.refine_factor, s.refined_pixels, s.refined_share)
        {
            println!(
                "  refinement: first pass at {c} x the budget, {n} pixels ({:.3}%) rendered again",
                100.0 * share
            );
        }
    }
    if let Some(st) = steady {
        println!(
            "steady over {} renders: ray casting {}, attributes {}",
            st.renders,
            fmt_ms(st.raycast_ms),
            fmt_ms(st.attribute_ms)
        );
    }
    Ok(())
}

/// What `--error-map` writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum MapKind {
    /// The a posteriori estimate (precast::estimate).
    Estimate,
    /// The a priori bound from the attribute pass.
    Bound,
}

impl MapKind {
    fn name(self) -> &'static str {
        match self {
            MapKind::Estimate => "estimate",
            MapKind::Bound => "bound",
        }
    }
}
