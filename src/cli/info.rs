//! `precast info`: a scene's volume, transfer function and render
//! defaults, whether its render fits the default device whole or in how
//! many bricks, and the Vulkan devices with their usability verdicts.

use std::path::PathBuf;

use anyhow::Result;

use precast::gpu::{Context, ContextOptions, GpuRenderer};
use precast::params::Method;

/// Volume statistics of a scene and the Vulkan devices.
#[derive(clap::Args)]
pub struct Args {
    /// A scene file (.toml) to describe, or a volume file or DICOM folder
    /// (as `inspect`); without one, only the devices.
    scene: Option<PathBuf>,
    /// As `render --host-memory-budget`.
    #[arg(long, value_name = "BYTES")]
    host_memory_budget: Option<String>,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(path) = a.scene {
        let is_scene = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
        if !is_scene {
            return super::volume::inspect(super::volume::InspectArgs {
                volume: path,
                frame: None,
                series: None,
            });
        }
        let opts = super::load_options(a.host_memory_budget.as_deref())?;
        let sc = super::load_scene_with(&path, &opts)?;
        let v = &sc.volume;
        let (d, s) = (v.dims(), v.spacing());
        let values = match (v.resident(), v.path()) {
            (Some(vol), _) => {
                let (lo, hi) = vol.min_max();
                let (lo, hi) = (f64::from(lo), f64::from(hi));
                // Iso values are written in the physical ones.
                match (raw_beside(&sc, lo), raw_beside(&sc, hi)) {
                    (None, None) => format!("values {lo}..{hi}"),
                    _ => format!(
                        "values {}..{} (raw {lo}..{hi})",
                        sc.physical_value_text(lo),
                        sc.physical_value_text(hi)
                    ),
                }
            }
            (None, path) => format!(
                "streamed brick by brick from {} (beyond the host memory budget of {})",
                path.map_or(String::new(), |p| p.display().to_string()),
                precast::bytes::show(v.host_budget().unwrap_or(0))
            ),
        };
        println!("scene {}", path.display());
        println!(
            "  volume     {} x {} x {} voxels, {}-bit, spacing {} x {} x {}, {values}",
            d[0],
            d[1],
            d[2],
            v.bits(),
            s[0],
            s[1],
            s[2]
        );
        let (code, transform) = sc.orientation.describe();
        println!("  orient     {code}");
        println!("  transform  {transform}");
        println!(
            "  camera     in {} space",
            match sc.space {
                precast::scene::Space::Patient => "patient (RAS mm)",
                precast::scene::Space::Volume => "volume (voxel frame, centred)",
            }
        );
        for (i, s) in sc.transfer.surfaces.iter().enumerate() {
            let value = sc.physical_value_text(s.value);
            let raw = raw_beside(&sc, s.value).map_or(String::new(), |r| format!(" (raw {r})"));
            println!(
                "  iso {i}      value {value}{raw}, opacity {}, thickness {} voxels",
                s.opacity, s.thickness
            );
        }
        if let Some(t) = &sc.transfer.table {
            println!(
                "  transfer   table of {} opacity, {} gradient and {} colour points ({}), \
                 {}shaded, sigma = -ln(1 - alpha) x {}",
                t.opacity.len(),
                t.gradient.len(),
                t.colour.len(),
                if t.is_colour() {
                    "colour: three components, one attribute pass"
                } else {
                    "gray"
                },
                if t.shade { "" } else { "un" },
                t.density
            );
        }
        let sh = &sc.transfer.shading;
        println!(
            "  shading    ambient {}, diffuse {}, specular {}, shininess {}, {} light(s)",
            sh.ambient,
            sh.diffuse,
            sh.specular,
            sh.shininess,
            sh.lights.len()
        );
        let r = &sc.render;
        let method = match r.method {
            Method::Rsc => format!("R(SC), step {} voxel", r.step),
            Method::Scr => format!("(SC)R, step {} voxel", r.step),
            Method::Adaptive => format!("adaptive, E_b {}, {} RRL bits", r.eb, r.bits),
        };
        println!(
            "  render     {method}, {}x{}, tau/sigma {:?}, RMF tolerance {}{}",
            r.width,
            r.height,
            r.tau_sigma_format,
            r.rmf_tolerance,
            if r.scr_cells {
                ""
            } else {
                ", plain (SC)R textures"
            }
        );
        println!("  device     {}", device_fit(&sc));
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
    Ok(())
}

/// Whether the scene's render (its `[render]` options, memory budget
/// included) runs whole on the default device or in bricks.
fn device_fit(sc: &precast::scene::Scene) -> String {
    let ctx = match Context::new(&ContextOptions::from_env(None)) {
        Ok(c) => c,
        Err(e) => return format!("none usable: {e}"),
    };
    if let Some(b) = sc.render.memory_budget {
        ctx.limit_device_memory(b);
    }
    let mib = ctx.device_memory_budget() as f64 / (1u64 << 20) as f64;
    let name = ctx.device_name().to_string();
    let mut r = match GpuRenderer::new(&ctx, &sc.volume) {
        Ok(r) => r,
        Err(e) => return format!("{name}: {e}"),
    };
    r.use_transfer(&sc.transfer);
    if r.renders_whole(&sc.render) {
        return format!("renders whole on {name} (memory budget {mib:.1} MiB)");
    }
    match r.plan_bricks(&sc.render) {
        Ok(p) => {
            let largest = p.iter().fold([0u32; 3], |m, b| {
                let e = b.extent();
                [0, 1, 2].map(|a| m[a].max(e[a]))
            });
            let host = sc.volume.host_budget().map_or(String::new(), |b| {
                format!(", host memory budget {}", precast::bytes::show(b))
            });
            format!(
                "renders in {} bricks of up to {}x{}x{} regions on {name} (memory budget \
                 {mib:.1} MiB{host})",
                p.len(),
                largest[0],
                largest[1],
                largest[2]
            )
        }
        Err(e) => format!("{name}: {e}"),
    }
}

/// The raw value `raw` as text where it reads differently from the scene's
/// (physical) value for it; `None` where the two read the same.
fn raw_beside(sc: &precast::scene::Scene, raw: f64) -> Option<String> {
    let r = precast::scene::value_text(raw);
    (sc.physical_value_text(raw) != r).then_some(r)
}
