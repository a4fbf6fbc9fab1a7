//! `precast info`: a scene's volume, transfer function and render
//! defaults, and the Vulkan devices with their usability verdicts.

use std::path::PathBuf;

use anyhow::Result;

use precast::gpu::Context;
use precast::params::Method;

use super::load_scene;

/// Volume statistics of a scene and the Vulkan devices.
#[derive(clap::Args)]
pub struct Args {
    scene: Option<PathBuf>,
}

pub fn run(a: Args) -> Result<()> {
    if let Some(path) = a.scene {
        let sc = load_scene(&path)?;
        let v = &sc.volume;
        let (lo, hi) = v.min_max();
        println!("scene {}", path.display());
        println!(
            "  volume     {} x {} x {} voxels, {}-bit, spacing {} x {} x {}, values {lo}..{hi}",
            v.dims[0], v.dims[1], v.dims[2], v.bits, v.spacing[0], v.spacing[1], v.spacing[2]
        );
        for (i, s) in sc.transfer.surfaces.iter().enumerate() {
            println!(
                "  iso {i}      value {}, opacity {}, thickness {} voxels",
                s.value, s.opacity, s.thickness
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
