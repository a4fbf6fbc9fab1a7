//! The library's front door: render a scene with a method on a backend and
//! get the linear image plus statistics and timings.
//!
//! ```no_run
//! use precast::{render::{Backend, Renderer}, scene::Scene, params::Method};
//! # fn main() -> Result<(), precast::error::Error> {
//! let scene = Scene::load("scenes/marschner.toml".as_ref())?;
//! let mut opts = scene.render.clone();
//! opts.method = Method::Adaptive;
//! opts.eb = 1.0;
//! let mut renderer = Renderer::new(&scene, Backend::Gpu, None)?;
//! let out = renderer.render(&scene.camera, &opts)?;
//! out.image.save_png("marschner.png".as_ref())?;
//! println!("{} samples, ray casting {:?} ms", out.stats.samples, out.stats.raycast_ms);
//! # Ok(()) }
//! ```

use std::sync::Arc;
use std::time::Instant;

use crate::camera::Camera;
use crate::cpu::{self, attributes::AttributeVolume, RayStats};
use crate::error::{Error, Result};
use crate::gpu::{Context, ContextOptions, GpuRenderer};
use crate::grid::Grid;
use crate::params::{Method, RenderOptions};
use crate::picture::FloatImage;
use crate::scene::Scene;
use crate::transfer::Transfer;

/// Where a render runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    /// Vulkan compute (Mesa lavapipe when there is no GPU).
    Gpu,
    /// The f64 multi-threaded CPU reference.
    Cpu,
}

/// GPU memory a method reads (the paper's Table 1, measured).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Memory {
    pub voxels: u64,
    pub volume_bytes: u64,
    pub tau_sigma_bytes: u64,
    pub attribute_bytes: u64,
    /// Bytes per voxel of the texel formats alone (allocations of small
    /// images are padded to the allocator's granularity).
    pub texel_bytes_per_voxel: f64,
}

impl Memory {
    pub fn total(&self) -> u64 {
        self.volume_bytes + self.tau_sigma_bytes + self.attribute_bytes
    }
    pub fn bytes_per_voxel(&self) -> f64 {
        self.total() as f64 / self.voxels.max(1) as f64
    }
}

/// Statistics of one render (the CLI's `--json` line).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RenderStats {
    pub method: String,
    pub backend: String,
    pub device: String,
    pub width: u32,
    pub height: u32,
    pub step: Option<f64>,
    pub eb: Option<f64>,
    pub bits: Option<u32>,
    /// Midpoint samples (subintervals) taken over the whole image.
    pub samples: u64,
    /// Of which by (SC)R.
    pub scr_samples: u64,
    /// Voxel segments walked (adaptive).
    pub segments: u64,
    /// Mean subintervals per pixel.
    pub mean_samples_per_ray: f64,
    /// Fraction of samples taken by (SC)R.
    pub scr_fraction: f64,
    /// GPU time of the attribute pass if it ran for this render.
    pub attribute_ms: Option<f64>,
    /// True when cached attributes were reused.
    pub attributes_reused: bool,
    /// GPU time of ray casting (timestamp queries).
    pub raycast_ms: Option<f64>,
    /// Wall time of the whole call.
    pub wall_ms: f64,
    pub memory: Option<Memory>,
    /// (SC)R on the GPU: "cells" (the cell-gathered R8 tau/sigma) or "plain".
    pub scr_layout: Option<String>,
}

impl RenderStats {
    pub fn new(opts: &RenderOptions, device: &str) -> RenderStats {
        let adaptive = opts.method == Method::Adaptive;
        RenderStats {
            method: opts.method.name().into(),
            device: device.into(),
            width: opts.width,
            height: opts.height,
            step: (!adaptive).then_some(opts.step),
            eb: adaptive.then_some(opts.eb),
            bits: adaptive.then_some(opts.bits),
            ..Default::default()
        }
    }
    /// Fills the derived means.
    pub fn finish(&mut self) {
        let pixels = (self.width as u64 * self.height as u64).max(1);
        self.mean_samples_per_ray = self.samples as f64 / pixels as f64;
        self.scr_fraction = if self.samples > 0 {
            self.scr_samples as f64 / self.samples as f64
        } else {
            0.0
        };
    }
}

/// An image and how it was made.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub image: FloatImage,
    pub stats: RenderStats,
}

/// CPU reference renderer with the same attribute caching as the GPU one.
pub struct CpuRenderer {
    volume: crate::volume::Volume,
    cached: Option<(
        crate::transfer::Transfer,
        RenderOptions,
        bool,
        AttributeVolume,
    )>,
    pub attribute_passes: u32,
}

impl CpuRenderer {
    pub fn new(volume: &crate::volume::Volume) -> CpuRenderer {
        CpuRenderer {
            volume: volume.clone(),
            cached: None,
            attribute_passes: 0,
        }
    }

    /// Attribute volume for `opts` (recomputed only when needed).
    pub fn attributes(
        &mut self,
        tf: &Transfer,
        opts: &RenderOptions,
        full: bool,
    ) -> (&AttributeVolume, Option<f64>) {
        let ok = match &self.cached {
            Some((t, o, f, _)) => {
                t == tf
                    && o.tau_sigma_format == opts.tau_sigma_format
                    && (!full
                        || (*f
                            && o.eb == opts.eb
                            && o.bits == opts.bits
                            && o.rmf_tolerance == opts.rmf_tolerance))
            }
            None => false,
        };
        let mut ms = None;
        if !ok {
            let t = Instant::now();
            let a = cpu::attributes::compute(&self.volume, tf, opts, full);
            ms = Some(t.elapsed().as_secs_f64() * 1e3);
            self.attribute_passes += 1;
            self.cached = Some((tf.clone(), opts.clone(), full, a));
        }
        (&self.cached.as_ref().expect("just computed").3, ms)
    }

    pub fn render(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Rendered {
        let start = Instant::now();
        let (w, h) = (opts.width, opts.height);
        let mut stats = RenderStats::new(opts, "cpu (f64 reference)");
        stats.backend = "cpu".into();
        if opts.method != Method::Rsc {
            let (_, ms) = self.attributes(tf, opts, opts.method == Method::Adaptive);
            stats.attribute_ms = ms;
            stats.attributes_reused = ms.is_none();
        }
        let vol = &self.volume;
        let grid = Grid::new(vol.dims, vol.spacing);
        let cached = self.cached.as_ref().map(|c| &c.3);
        let (image, rs): (FloatImage, RayStats) = match opts.method {
            Method::Rsc => cpu::render_pixels(w, h, progress, |px, py| {
                let (o, d) = cpu::pixel_ray(camera, &grid, px, py, w, h);
                cpu::raycast::march(o, d, grid.dims_f(), opts.step, false, |p| {
                    cpu::sample_rsc(vol, &grid, tf, p)
                })
            }),
            Method::Scr => {
                let Some(a) = cached else {
                    unreachable!("attributes computed above")
                };
                let vox = &a.voxels;
                cpu::render_pixels(w, h, progress, |px, py| {
                    let (o, d) = cpu::pixel_ray(camera, &grid, px, py, w, h);
                    cpu::raycast::march(o, d, grid.dims_f(), opts.step, true, |p| vox.sample_scr(p))
                })
            }
            Method::Adaptive => {
                let Some(a) = cached else {
                    unreachable!("attributes computed above")
                };
                let [nx, ny, _] = vol.dims;
                cpu::render_pixels(w, h, progress, |px, py| {
                    let (o, d) = cpu::pixel_ray(camera, &grid, px, py, w, h);
                    cpu::adaptive::march(
                        o,
                        d,
                        vol.dims,
                        |c| a.attr[(c[0] as u32 + nx * (c[1] as u32 + ny * c[2] as u32)) as usize],
                        |c| {
                            let i = (c[0] as u32 + nx * (c[1] as u32 + ny * c[2] as u32)) as usize;
                            a.voxels.tau[i] == 0.0 && a.voxels.sigma[i] == 0.0
                        },
                        |p| cpu::sample_rsc(vol, &grid, tf, p),
                        |p| a.voxels.sample_scr(p),
                    )
                })
            }
        };
        stats.samples = rs.samples;
        stats.scr_samples = rs.scr_samples;
        stats.segments = rs.segments;
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.raycast_ms = Some(stats.wall_ms - stats.attribute_ms.unwrap_or(0.0));
        stats.finish();
        Rendered { image, stats }
    }
}

/// A renderer on either backend, holding the transfer function it shades
/// with (change it with `set_transfer`; attributes follow automatically).
pub struct Renderer {
    pub transfer: Transfer,
    inner: Inner,
}

enum Inner {
    Cpu(Box<CpuRenderer>),
    Gpu(Box<GpuRenderer>),
}

impl Renderer {
    /// Creates a renderer for `scene`. For the GPU, `ctx` may share an
    /// existing context; otherwise one is made from the environment
    /// (`PRECAST_VALIDATE=1` turns validation on).
    pub fn new(scene: &Scene, backend: Backend, ctx: Option<Arc<Context>>) -> Result<Renderer> {
        let inner = match backend {
            Backend::Cpu => Inner::Cpu(Box::new(CpuRenderer::new(&scene.volume))),
            Backend::Gpu => {
                let ctx = match ctx {
                    Some(c) => c,
                    None => Context::new(&ContextOptions::from_env(None))?,
                };
                let mut g = GpuRenderer::new(&ctx, &scene.volume)?;
                // Build the scene's shading pipelines now rather than inside
                // the first render (an invalid transfer function is reported
                // by render, which validates it first).
                if scene.transfer.validate().is_ok() {
                    g.prepare_shading(&scene.transfer)?;
                }
                Inner::Gpu(Box::new(g))
            }
        };
        Ok(Renderer {
            transfer: scene.transfer.clone(),
            inner,
        })
    }

    pub fn set_transfer(&mut self, tf: Transfer) {
        self.transfer = tf;
    }

    /// The GPU renderer, if this is one.
    pub fn gpu(&mut self) -> Option<&mut GpuRenderer> {
        match &mut self.inner {
            Inner::Gpu(g) => Some(g),
            Inner::Cpu(_) => None,
        }
    }

    /// How many times the attribute pass has run.
    pub fn attribute_passes(&self) -> u32 {
        match &self.inner {
            Inner::Gpu(g) => g.attribute_passes,
            Inner::Cpu(c) => c.attribute_passes,
        }
    }

    /// Renders `camera` with `opts` (validated first).
    pub fn render(&mut self, camera: &Camera, opts: &RenderOptions) -> Result<Rendered> {
        self.render_with_progress(camera, opts, None)
    }

    pub fn render_with_progress(
        &mut self,
        camera: &Camera,
        opts: &RenderOptions,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Result<Rendered> {
        opts.validate().map_err(Error::Options)?;
        camera.validate().map_err(Error::Options)?;
        self.transfer.validate().map_err(Error::Options)?;
        match &mut self.inner {
            Inner::Cpu(r) => Ok(r.render(camera, &self.transfer, opts, progress)),
            Inner::Gpu(r) => Ok(r.render(camera, &self.transfer, opts)?),
        }
    }
}
