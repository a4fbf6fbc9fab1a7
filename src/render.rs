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

use crate::camera::Camera;
pub use crate::cpu::renderer::CpuRenderer;
use crate::error::{Error, Result};
use crate::gpu::{Context, ContextOptions, GpuRenderer};
use crate::params::RenderOptions;
use crate::scene::Scene;
pub use crate::stats::{Memory, PipelineBuild, RenderStats, Rendered};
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
            Backend::Cpu => Inner::Cpu(Box::new(CpuRenderer::new(scene.volume.whole()?))),
            Backend::Gpu => {
                let ctx = match ctx {
                    Some(c) => c,
                    None => Context::new(&ContextOptions::from_env(None))?,
                };
                // Pipelines are built by the first render that needs each.
                Inner::Gpu(Box::new(GpuRenderer::new(&ctx, &scene.volume)?))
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
        if opts.blend.projects() && opts.brick.is_some() && self.transfer.is_colour() {
            return Err(Error::Options(format!(
                "a colour {} cannot be rendered in parts: its colour is the whole ray's \
                 projected value's (render it whole, or its parts in gray)",
                opts.blend.name()
            )));
        }
        let on_gpu = matches!(self.inner, Inner::Gpu(_));
        let mut one = |tf: &Transfer| -> Result<Rendered> {
            match &mut self.inner {
                Inner::Cpu(r) => Ok(r.render(camera, tf, opts, progress)),
                Inner::Gpu(r) => {
                    r.set_progress(progress.cloned());
                    let out = r.render(camera, tf, opts);
                    r.set_progress(None);
                    Ok(out?)
                }
            }
        };
        // A colour transfer table on the CPU: one render per component,
        // each a gray render of its own tau with the shared sigma
        // (`transfer`); the GPU casts the three in one walk.
        // (A projection's colour is its projected value's, made once.)
        if !self.transfer.is_colour() || on_gpu || opts.blend.projects() {
            let tf = self.transfer.clone();
            return one(&tf);
        }
        let tf = self.transfer.clone();
        let [r, g, b] = [0, 1, 2].map(|c| tf.channel(c));
        Ok(Rendered::from_channels([one(&r)?, one(&g)?, one(&b)?]))
    }
}
