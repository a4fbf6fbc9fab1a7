//! `GpuRenderer`: the uploaded volume, the pipelines (built on first use,
//! `gpu::passes::pipelines`), and the images cached across renders.
//!
//! Attributes are cached under the [`AttributeKey`] they were made for and
//! reused whenever it serves the next render's (the camera and image size
//! are not in it), so a walk-through of camera moves reuses them, as the
//! paper intends; `attribute_passes` counts the runs.
//!
//! A volume that does not fit the device (its memory budget or
//! `maxImageDimension3D`) is rendered in bricks (`bricked`): the device
//! then holds one brick's voxel box at a time.
//!
//! One concern a module: this one holds the renderer's state and decides
//! how a render runs (whole or in bricks, which passes); `cache` keeps the
//! images reused between renders and makes them when they cannot be;
//! `render` is one render in named steps; `retry` renders again in
//! smaller bricks when the driver's loop limit cuts rays short; `bricked`
//! renders in bricks; `inspect` reads back and times what tools and tests
//! look at; `knobs` holds the settings only tests change.

use std::sync::Arc;
use std::time::Instant;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::attributes::AttributeKey;
use crate::camera::Camera;
use crate::gpu::passes::attributes::{self, AttributeJob, AttributeMode, AttributeTextures};
use crate::gpu::passes::pipelines::{CastMode, Pass, PipelineKey, Pipelines};
use crate::gpu::passes::raycast;
use crate::gpu::passes::scr_cells;
use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::{GpuError, GpuResult};
use crate::gpu::vulkan::image::Image;
use crate::gpu::vulkan::pipeline::ComputePipeline;
use crate::gpu::vulkan::upload::{download_image, upload_image};
use crate::grid::Grid;
use crate::params::{Method, Params, RenderOptions, TexFormat};
use crate::picture::FloatImage;
use crate::source::VolumeSource;
use crate::stats::{Memory, RenderStats, Rendered};
use crate::transfer::Transfer;

mod bricked;
mod cache;
mod inspect;
mod knobs;
mod render;
mod retry;

use cache::{Output, Prepass};
pub use inspect::{AttributeReadback, AttributeTiming};
#[doc(hidden)]
pub use knobs::TestKnobs;
pub use retry::MIN_LOOP_BRICK_EDGE;

/// A read-only 3D texture holding `texels` (tightly packed, x fastest).
fn sampled_3d(
    ctx: &Arc<Context>,
    name: &str,
    extent: [u32; 3],
    format: vk::Format,
    texels: &[u8],
) -> GpuResult<Image> {
    let image = Image::new_3d(
        ctx,
        name,
        extent,
        format,
        vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
    )?;
    upload_image(
        ctx,
        &image,
        texels,
        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
    )?;
    Ok(image)
}

pub struct GpuRenderer {
    // Field order is drop order: resources before the context they hold.
    pipelines: Pipelines,
    params: Buffer,
    /// The volume tiles on the device: the whole volume's, or in a bricked
    /// renderer the current brick's voxel box (`None` between bricks).
    volume: Option<Image>,
    /// The voxels `volume` holds, `lo .. hi` (exclusive).
    voxel_box: ([u32; 3], [u32; 3]),
    /// The extent of the voxel textures (at least the box's: a bricked
    /// render gives all its bricks' textures one size).
    extent: [u32; 3],
    /// The volume on the host: bricks are cut from it (or read from its
    /// file when it is streamed), and the whole is uploaded again when a
    /// render fits after a bricked one.
    host: VolumeSource,
    /// Stand-in for bindings a pass does not read (R(SC)'s voxel tau/sigma).
    placeholder: Image,
    /// The regions' and blocks' value bounds (`extrema::RegionBounds`,
    /// two RGBA32F textures) of the projections' pixel budget, made by the
    /// first render that needs them (they depend on the volume alone).
    extrema: Option<(Image, Image)>,
    /// The largest second-derivative bound among them (tile sizing).
    extrema_m2_max: f64,
    /// The attribute textures and the key they were made for. For a colour
    /// table: one RGBA tau/sigma texture and attribute bytes whose D(c) is
    /// the largest component's, which the one walk of the three components
    /// reads (`AttributeKey` leaves the component out).
    cached: Option<(AttributeKey, AttributeTextures)>,
    /// Whether the transfer function rendered with is a colour table's
    /// (`use_transfer`): its pre-pass is the colour one, whose textures the
    /// memory plan counts.
    colour: bool,
    /// The ray casters' output images, at the size of the last render.
    output: Option<Output>,
    grid: Grid,
    bits: u8,
    /// Set when a pass of the current render is its pipeline's first dispatch.
    first_dispatch: bool,
    /// How many times the attribute pass has run.
    pub attribute_passes: u32,
    /// Host bytes a brick of the current bricked render held at its peak
    /// (`bricked::load_box`).
    host_peak: u64,
    /// What tests change (`knobs`); the defaults otherwise.
    knobs: TestKnobs,
    /// Advanced once per brick pass of a bricked render, and once per
    /// submission of a large whole-volume attribute pass
    /// ([`GpuRenderer::set_progress`]).
    progress: Option<indicatif::ProgressBar>,
    /// While a render retries in bricks because the driver's loop limit
    /// cut rays short: the longest voxel box a brick may have.
    max_brick_edge: Option<u32>,
    /// The longest voxel box of the last bricked render's plan (ghost
    /// layers included): where a retry for the loop limit halves from.
    last_box_edge: Option<u32>,
    ctx: Arc<Context>,
}

impl GpuRenderer {
    /// Uploads `volume`; pipelines are built by the first render that needs
    /// each (or by [`prepare`](GpuRenderer::prepare)).
    ///
    /// The voxel values live in an RGBA32_UINT 3D image whose texels are
    /// tiles of 4 x 4 voxels of a slice at 8 bits, 4 x 2 at 16
    /// ([`Volume::to_gpu_tiles`]; 1 or 2 bytes per voxel as the paper's
    /// Table 1, plus padding to whole tiles), read with `texelFetch`: R(SC)
    /// reads a 4^3 neighbourhood in 16 (24) texel fetches, where a packed
    /// storage buffer would cost 32 (48) per-invocation word loads, and on
    /// llvmpipe a fetch is one gather while a storage-buffer load loops over
    /// the lanes per word. The 3D image limit applies to the voxel
    /// tau/sigma/attribute textures, which have the volume's size.
    ///
    /// `volume` is a [`Volume`] in host memory (`&Arc<Volume>`) or a
    /// [`VolumeSource`], which a streamed volume is: its renders run in
    /// bricks read from the file.
    pub fn new(ctx: &Arc<Context>, volume: impl Into<VolumeSource>) -> GpuResult<GpuRenderer> {
        let volume: VolumeSource = volume.into();
        let (dims, spacing, bits) = (volume.dims(), volume.spacing(), volume.bits());
        let placeholder = sampled_3d(
            ctx,
            "placeholder texture",
            [1, 1, 1],
            vk::Format::R8_UNORM,
            &[0],
        )?;
        let params = Buffer::new(
            ctx,
            "params",
            std::mem::size_of::<Params>() as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            MemoryLocation::CpuToGpu,
        )?;
        Ok(GpuRenderer {
            pipelines: Pipelines::new(bits),
            params,
            // Uploaded by the first render that runs whole (or cut into
            // bricks by one that does not fit).
            volume: None,
            voxel_box: ([0; 3], dims),
            extent: dims,
            host: volume,
            placeholder,
            extrema: None,
            extrema_m2_max: 0.0,
            cached: None,
            colour: false,
            output: None,
            grid: Grid::new(dims, spacing),
            bits,
            first_dispatch: false,
            attribute_passes: 0,
            host_peak: 0,
            knobs: TestKnobs::default(),
            progress: None,
            max_brick_edge: None,
            last_box_edge: None,
            ctx: ctx.clone(),
        })
    }

    /// Applies a render's memory budget to the context for the render's
    /// duration; returns the budget to restore.
    fn apply_budget(&self, opts: &RenderOptions) -> Option<u64> {
        let saved = self.ctx.device_memory_budget();
        opts.memory_budget.map(|b| {
            self.ctx.limit_device_memory(b);
            saved
        })
    }

    fn restore_budget(&self, saved: Option<u64>) {
        if let Some(b) = saved {
            self.ctx.limit_device_memory(b);
        }
    }

    /// Whether a render with `opts` runs on the whole volume: within
    /// `maxImageDimension3D`, and what it allocates (the tiles, their
    /// upload unless they are on the device, its pre-pass textures and the
    /// output images) within the memory budget beside everything else in
    /// use, and a volume in host memory (a streamed one always renders in
    /// A bar the next renders advance: a bricked render sets its length to
    /// its brick passes and steps it once per pass (a whole render leaves
    /// it alone). `None` removes it.
    pub fn set_progress(&mut self, bar: Option<indicatif::ProgressBar>) {
        self.progress = bar;
    }

    /// bricks). Otherwise it renders in bricks (`bricked`).
    pub fn renders_whole(&self, opts: &RenderOptions) -> bool {
        let dims = self.grid.dims;
        if self.host.resident().is_none()
            || dims
                .iter()
                .any(|&d| d > self.ctx.limits().max_image_dimension3_d)
        {
            return false;
        }
        let whole_on_device = self.volume.is_some() && self.voxel_box == ([0; 3], dims);
        self.in_use_beside_volume()
            .saturating_add(bricked::outputs_needed(self, opts))
            .saturating_add(self.box_bytes(dims, opts, !whole_on_device))
            <= self.ctx.device_memory_budget()
    }

    /// Device bytes in use besides the voxel box on the device and the
    /// attribute textures made from it (which a render replaces or keeps
    /// as it needs: its own estimate counts them).
    fn in_use_beside_volume(&self) -> u64 {
        let held = self.volume.as_ref().map_or(0, Image::allocation_size)
            + self
                .cached
                .as_ref()
                .map_or(0, |(_, t)| t.allocation_bytes());
        self.ctx.allocated_bytes().saturating_sub(held)
    }

    /// Puts the whole volume on the device unless it is there.
    fn ensure_whole(&mut self) -> GpuResult<()> {
        if self.volume.is_some() && self.voxel_box == ([0; 3], self.grid.dims) {
            return Ok(());
        }
        let dims = self.grid.dims;
        self.load_box([0; 3], dims, dims)
    }

    /// The volume tiles on the device.
    fn volume_image(&self) -> GpuResult<&Image> {
        self.volume
            .as_ref()
            .ok_or_else(|| GpuError::Usage(String::from("no volume (or brick) is on the device")))
    }

    /// The parameter block of a pass for `opts`, reading the voxel box the
    /// device holds.
    fn params_for(&self, camera: &Camera, tf: &Transfer, opts: &RenderOptions) -> Params {
        let mut p = Params::new(&self.grid, self.bits, camera, tf, opts);
        p.set_voxel_box(self.voxel_box.0, self.voxel_box.1);
        p
    }

    /// Voxels per axis of what the device holds.
    fn box_dims(&self) -> [u32; 3] {
        let (lo, hi) = self.voxel_box;
        [0, 1, 2].map(|a| hi[a] - lo[a])
    }

    /// Regions of the cached attributes with RMF = (SC)R and a non-zero
    /// voxel tau or sigma (`None` before an adaptive attribute pass).
    pub fn nonempty_scr_regions(&self) -> Option<u32> {
        self.cached
            .as_ref()
            .and_then(|(_, t)| t.nonempty_scr_regions)
    }

    /// The largest attribute byte (largest D) of the cached attributes (`None` before an adaptive
    /// attribute pass).
    pub fn max_code(&self) -> Option<u8> {
        self.cached.as_ref().and_then(|(_, t)| t.max_code)
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    /// How many pipelines are built.
    pub fn pipelines_built(&self) -> usize {
        self.pipelines.len()
    }

    /// Forgets the cached attribute textures, so the next render reruns the
    /// pass (for timing the pass as a render runs it).
    pub fn forget_attributes(&mut self) {
        self.cached = None;
    }

    /// Sets what the memory plan and the pre-pass assume of the transfer
    /// function (whether it is a colour table's); every render and
    /// `prepare` call it with theirs.
    pub fn use_transfer(&mut self, tf: &Transfer) {
        self.colour = tf.is_colour();
    }

    /// The pre-pass pipelines a render with `opts` dispatches (in order).
    fn prepass_passes(&self, opts: &RenderOptions) -> Vec<Pass> {
        let (f, c) = (opts.tau_sigma_format, self.colour);
        if opts.blend.projects() {
            // A projection reads the volume alone.
            return vec![];
        }
        match opts.method {
            Method::Rsc => vec![],
            Method::Scr if self.uses_cells(opts) => {
                vec![Pass::AttributeVoxels(f, c), Pass::CellGather]
            }
            Method::Scr => vec![Pass::AttributeVoxels(f, c)],
            Method::Adaptive => vec![
                Pass::AttributeVoxels(f, c),
                Pass::AttributeList(f, c),
                Pass::RmfSupport(f),
            ],
        }
    }

    /// The ray caster a render with `opts` dispatches (`bricked`: a sweep
    /// of a bricked render), given the cached attributes (the adaptive
    /// variant depends on them).
    fn raycast_pass(&self, opts: &RenderOptions, bricked: bool) -> Pass {
        if opts.blend.projects() {
            return Pass::Project {
                scr: opts.method == Method::Scr,
                blend: opts.blend,
                pixel: opts.pixel_error.is_some(),
            };
        }
        match opts.method {
            Method::Rsc => Pass::Rsc {
                colour: self.colour,
            },
            Method::Scr => Pass::Scr {
                cells: self.uses_cells(opts),
                runs: self.knobs.runs.unwrap_or_else(|| raycast::takes_runs(opts)),
                colour: self.colour,
            },
            // Without (SC)R regions that hold anything, the variant with no
            // (SC)R sampling path gives the same image, faster.
            Method::Adaptive => Pass::Adaptive {
                scr_path: self.knobs.general_adaptive || self.nonempty_scr_regions() != Some(0),
                colour: self.colour,
                mode: CastMode::of(opts, bricked),
            },
        }
    }

    /// Builds, ahead of the first render, the pipelines a render of `tf`
    /// with `opts` will dispatch (for the adaptive caster, the general
    /// variant unless attributes are cached), so that render's wall time
    /// holds only its passes.
    pub fn prepare(&mut self, tf: &Transfer, opts: &RenderOptions) -> GpuResult<()> {
        tf.validate().map_err(GpuError::Usage)?;
        opts.validate().map_err(GpuError::Usage)?;
        self.use_transfer(tf);
        let mut passes = self.prepass_passes(opts);
        passes.push(self.raycast_pass(opts, false));
        for pass in passes {
            self.pipelines
                .ensure(&self.ctx, PipelineKey::new(pass, tf))?;
        }
        Ok(())
    }

    /// The pipeline for `pass` and `tf`, built if needed; notes whether
    /// this is its first dispatch.
    fn pipeline(&mut self, pass: Pass, tf: &Transfer) -> GpuResult<PipelineKey> {
        let key = PipelineKey::new(pass, tf);
        self.pipelines.ensure(&self.ctx, key)?;
        self.first_dispatch |= !self.pipelines.get(key)?.dispatched();
        Ok(key)
    }

    /// The attribute pass's parameter block, with its work-list row
    /// (`attributes::run` sets the mode and each slab's first slice).
    fn attribute_params(&self, camera: &Camera, tf: &Transfer, opts: &RenderOptions) -> Params {
        let mut params = self.params_for(camera, tf, opts);
        params.dispatch.list_row = attributes::list_row(&self.ctx, self.knobs.attribute_list_row);
        params
    }

    /// Whether a render with `opts` reads the cell-gathered tau/sigma:
    /// constant-step (SC)R at R8 of a gray transfer function unless turned
    /// off (see `cpu::scr_cells`; a colour table's components read the
    /// RGBA texture).
    fn uses_cells(&self, opts: &RenderOptions) -> bool {
        opts.method == Method::Scr
            && !opts.blend.projects()
            && opts.scr_cells
            && opts.tau_sigma_format == TexFormat::R8
            && !self.colour
    }
}
