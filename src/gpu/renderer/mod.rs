//! `GpuRenderer`: the uploaded volume, the pipelines (built on first use,
//! `gpu::pipelines`), and the attribute textures cached across renders.
//!
//! Attributes are cached under the [`AttributeKey`] they were made for and
//! reused whenever it serves the next render's (the camera and image size
//! are not in it), so a walk-through of camera moves reuses them, as the
//! paper intends; `attribute_passes` counts the runs.
//!
//! A volume that does not fit the device (its memory budget or
//! `maxImageDimension3D`) is rendered in bricks (`bricked`): the device
//! then holds one brick's voxel box at a time.

use std::sync::Arc;
use std::time::Instant;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::attributes::AttributeKey;
use crate::camera::Camera;
use crate::gpu::attributes::{self, AttributeJob, AttributeMode, AttributeTextures};
use crate::gpu::buffer::Buffer;
use crate::gpu::context::Context;
use crate::gpu::error::GpuResult;
use crate::gpu::image::Image;
use crate::gpu::pipeline::ComputePipeline;
use crate::gpu::pipelines::{Pass, PipelineKey, Pipelines};
use crate::gpu::raycast;
use crate::gpu::scr_cells;
use crate::gpu::transfer::{download_image, upload_image};
use crate::grid::Grid;
use crate::params::{Method, Params, RenderOptions, TexFormat};
use crate::picture::FloatImage;
use crate::source::VolumeSource;
use crate::stats::{Memory, RenderStats, Rendered};
use crate::transfer::Transfer;

mod bricked;
mod inspect;

pub use inspect::{AttributeReadback, AttributeTiming};

/// What a render's pre-pass step did.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Prepass {
    /// The cached textures served the render.
    Reused,
    /// It ran now; its GPU time (`None` without timestamps).
    Ran(Option<f64>),
}

/// Settings tests use to exercise code paths a normal render takes only on
/// large inputs, or to compare variants; the defaults are what renders use.
#[doc(hidden)]
#[derive(Clone, Debug)]
pub struct TestKnobs {
    /// Always use the adaptive variant with the (SC)R sampling path.
    pub general_adaptive: bool,
    /// Voxels per submission of the attribute pass and the cell gather
    /// (default `attributes::SLAB_VOXELS`).
    pub attribute_slab_voxels: u64,
    /// Workgroups per row of the work-list dispatch (default
    /// `layout::ATTR_LIST_ROW`; clamped by `attributes::list_row`).
    pub attribute_list_row: u32,
    /// Ray-casting tile edge instead of `raycast::tile_edge`'s (clamped to
    /// `MIN_TILE ..= MAX_TILE`).
    pub tile: Option<u32>,
    /// Whether constant-step (SC)R takes runs, instead of
    /// `raycast::takes_runs`'s choice.
    pub runs: Option<bool>,
    /// The smallest brick edge a render retried for the driver's loop
    /// limit is cut to (default [`MIN_LOOP_BRICK_EDGE`]; at least the
    /// volume's longest axis plus its ghost layers: no retry).
    pub min_loop_brick_edge: u32,
}

impl Default for TestKnobs {
    fn default() -> Self {
        TestKnobs {
            general_adaptive: false,
            attribute_slab_voxels: attributes::SLAB_VOXELS,
            attribute_list_row: crate::layout::ATTR_LIST_ROW,
            tile: None,
            runs: None,
            min_loop_brick_edge: MIN_LOOP_BRICK_EDGE,
        }
    }
}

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
    /// The attribute textures and the key they were made for. For a colour
    /// table: one RGBA tau/sigma texture and attribute bytes whose D(c) is
    /// the largest component's, which the one walk of the three components
    /// reads (`AttributeKey` leaves the component out).
    cached: Option<(AttributeKey, AttributeTextures)>,
    /// Whether the transfer function rendered with is a colour table's
    /// (`use_transfer`): its pre-pass is the colour one, whose textures the
    /// memory plan counts.
    colour: bool,
    /// The ray casters' output images (intensity and counters; error
    /// bounds; transmittance and depth; a bricked per-pixel render's budget
    /// and weight).
    output: Option<(Image, Image, Image, Image)>,
    /// A colour table's casters' green and blue intensity (made by the
    /// first colour render at its size).
    green_blue: Option<Image>,
    grid: Grid,
    bits: u8,
    /// Set when a pass of the current render is its pipeline's first dispatch.
    first_dispatch: bool,
    /// How many times the attribute pass has run.
    pub attribute_passes: u32,
    /// Host bytes a brick of the current bricked render held at its peak
    /// (`bricked::load_box`).
    host_peak: u64,
    #[doc(hidden)]
    pub knobs: TestKnobs,
    /// While a render retries in bricks because the driver's loop limit
    /// cut rays short: the longest voxel box a brick may have.
    max_brick_edge: Option<u32>,
    /// The longest voxel box of the last bricked render's plan (ghost
    /// layers included): where a retry for the loop limit halves from.
    last_box_edge: Option<u32>,
    ctx: Arc<Context>,
}

/// The smallest brick edge (voxels, ghost layers included) a render
/// retried for the driver's loop limit is cut to; a render still cut
/// short there is an error.
pub const MIN_LOOP_BRICK_EDGE: u32 = 32;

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
            cached: None,
            colour: false,
            output: None,
            green_blue: None,
            grid: Grid::new(dims, spacing),
            bits,
            first_dispatch: false,
            attribute_passes: 0,
            host_peak: 0,
            knobs: TestKnobs::default(),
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
        self.volume.as_ref().ok_or_else(|| {
            crate::gpu::GpuError::Usage(String::from("no volume (or brick) is on the device"))
        })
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

    /// The ray caster a render with `opts` dispatches, given the cached
    /// attributes (the adaptive variant depends on them).
    fn raycast_pass(&self, opts: &RenderOptions) -> Pass {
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
            },
        }
    }

    /// Builds, ahead of the first render, the pipelines a render of `tf`
    /// with `opts` will dispatch (for the adaptive caster, the general
    /// variant unless attributes are cached), so that render's wall time
    /// holds only its passes.
    pub fn prepare(&mut self, tf: &Transfer, opts: &RenderOptions) -> GpuResult<()> {
        tf.validate().map_err(crate::gpu::GpuError::Usage)?;
        opts.validate().map_err(crate::gpu::GpuError::Usage)?;
        self.use_transfer(tf);
        let mut passes = self.prepass_passes(opts);
        passes.push(self.raycast_pass(opts));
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

    /// Makes sure attribute textures serving `need` exist (with D(c) if
    /// `keep_d`).
    fn ensure_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        need: AttributeKey,
        keep_d: bool,
    ) -> GpuResult<Prepass> {
        self.use_transfer(tf);
        if let Some((k, t)) = &self.cached {
            if k.serves(&need) && (!keep_d || t.with_d) {
                return Ok(Prepass::Reused);
            }
        }
        let (f, colour) = (opts.tau_sigma_format, self.colour);
        let full = need.adaptive.is_some();
        let voxels = self.pipeline(Pass::AttributeVoxels(f, colour), tf)?;
        let rest = if full {
            Some((
                self.pipeline(Pass::AttributeList(f, colour), tf)?,
                self.pipeline(Pass::RmfSupport(f), tf)?,
            ))
        } else {
            None
        };
        let params = self.attribute_params(camera, tf, opts);
        self.cached = None;
        let mode = match rest {
            Some((list, support)) => AttributeMode::Full {
                list: self.pipelines.get(list)?,
                support: self.pipelines.get(support)?,
                keep_d,
            },
            None => AttributeMode::TauSigma,
        };
        let tex = attributes::run(
            &self.ctx,
            &AttributeJob {
                voxels: self.pipelines.get(voxels)?,
                mode,
                params: &self.params,
                base: &params,
                volume: self.volume_image()?,
                dims: self.extent,
                format: f,
                colour,
                slab_voxels: self.knobs.attribute_slab_voxels,
            },
        )?;
        self.attribute_passes += 1;
        let ms = tex.gpu_ms;
        self.cached = Some((need, tex));
        Ok(Prepass::Ran(ms))
    }

    /// The attribute pass's parameter block, with its work-list row
    /// (`attributes::run` sets the mode and each slab's first slice).
    fn attribute_params(&self, camera: &Camera, tf: &Transfer, opts: &RenderOptions) -> Params {
        let mut params = self.params_for(camera, tf, opts);
        params.dispatch.list_row = attributes::list_row(&self.ctx, self.knobs.attribute_list_row);
        params
    }

    /// The cell-gathered (SC)R copy of the cached attributes, if made.
    fn cells(&self) -> Option<&Image> {
        self.cached.as_ref().and_then(|(_, t)| t.cells.as_ref())
    }

    /// Whether a render with `opts` reads the cell-gathered tau/sigma:
    /// constant-step (SC)R at R8 of a gray transfer function unless turned
    /// off (see `cpu::scr_cells`; a colour table's components read the
    /// RGBA texture).
    fn uses_cells(&self, opts: &RenderOptions) -> bool {
        opts.method == Method::Scr
            && opts.scr_cells
            && opts.tau_sigma_format == TexFormat::R8
            && !self.colour
    }

    /// Makes the cell-gathered copy of the cached R8 tau/sigma unless it
    /// exists.
    fn ensure_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Prepass> {
        if self.cells().is_some() {
            return Ok(Prepass::Reused);
        }
        let gather = self.pipeline(Pass::CellGather, tf)?;
        let params = self.params_for(camera, tf, opts);
        let gather = self.pipelines.get(gather)?;
        let dims = self.extent;
        let Some((_, tex)) = self.cached.as_mut() else {
            return Err(crate::gpu::GpuError::Usage(String::from(
                "the (SC)R cell gather needs the voxel tau/sigma first",
            )));
        };
        let Some(sigma) = tex.sigma.as_ref() else {
            return Err(crate::gpu::GpuError::Usage(String::from(
                "the (SC)R cell gather reads gray tau/sigma textures",
            )));
        };
        let (cells, ms) = scr_cells::run(
            &self.ctx,
            gather,
            &self.params,
            &params,
            &tex.tau,
            sigma,
            dims,
            self.knobs.attribute_slab_voxels,
        )?;
        tex.cells = Some(cells);
        Ok(Prepass::Ran(ms))
    }

    /// Renders one image (in bricks if the renderer is bricked).
    pub fn render(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Rendered> {
        // The parameter block holds a bounded number of surfaces and lights.
        tf.validate().map_err(crate::gpu::GpuError::Usage)?;
        opts.validate().map_err(crate::gpu::GpuError::Usage)?;
        self.use_transfer(tf);
        let saved = self.apply_budget(opts);
        let start = Instant::now();
        self.last_box_edge = None;
        let mut out = if self.renders_whole(opts) {
            self.ensure_whole()
                .and_then(|()| self.render_pass(camera, tf, opts, None))
        } else {
            self.render_bricked(camera, tf, opts)
        };
        // Rays the driver's loop limit cut short: render again in bricks
        // of half the edge of the attempt that was cut (ghost layers
        // aside: the whole volume's, or a bricked render's longest box, so
        // that no retry replans the bricks just cut), whose dispatches each
        // take only the samples inside one box (the same image: bricks
        // composite exactly), down to MIN_LOOP_BRICK_EDGE voxels a side (a
        // brick that long has a chord of at most 55 voxels: 55400 samples
        // of R(SC) at its finest step, 0.001 voxel).
        let ghosts = 2 * crate::layout::GHOST;
        let whole = self.grid.dims.into_iter().max().unwrap_or(1) + ghosts;
        let min_edge = self.knobs.min_loop_brick_edge;
        let mut cuts = Vec::new();
        while matches!(out, Err(crate::gpu::GpuError::LoopLimit { .. })) {
            let tried = self.last_box_edge.take().unwrap_or(whole);
            cuts.push(tried);
            if tried <= min_edge {
                break;
            }
            let edge = ((tried.max(ghosts + 1) - ghosts).div_ceil(2) + ghosts).max(min_edge);
            self.max_brick_edge = Some(edge);
            out = self.render_bricked(camera, tf, opts).map(|mut r| {
                // The wall time includes the renders the limit cut short.
                r.stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
                r
            });
        }
        if let Ok(r) = &mut out {
            r.stats.loop_limit_cuts = cuts;
        }
        self.last_box_edge = None;
        self.max_brick_edge = None;
        self.restore_budget(saved);
        out
    }

    /// Renders what the device holds: the whole volume, or (`brick`) one
    /// brick's samples in a mode of `layout::BRICK_*`.
    fn render_pass(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        brick: Option<&bricked::BrickPass>,
    ) -> GpuResult<Rendered> {
        let start = Instant::now();
        self.first_dispatch = false;
        let mut prepass = Prepass::Reused;
        if opts.method != Method::Rsc {
            prepass = self.ensure_attributes(
                camera,
                tf,
                opts,
                AttributeKey::for_render(tf, opts),
                false,
            )?;
        }
        let cells = self.uses_cells(opts);
        if cells {
            // The gather is part of (SC)R's pre-pass: its time adds to the
            // attribute pass's, or is the pre-pass time if those were reused.
            prepass = match (prepass, self.ensure_cells(camera, tf, opts)?) {
                (p, Prepass::Reused) => p,
                (Prepass::Reused, ran) => ran,
                (Prepass::Ran(a), Prepass::Ran(b)) => Prepass::Ran(crate::gpu::timer::add_ms(a, b)),
            };
        }
        let key = self.pipeline(self.raycast_pass(opts), tf)?;
        self.ensure_output(opts)?;
        let Some((out, error, aux, budget)) = self.output.as_ref() else {
            unreachable!("output images just created")
        };
        let pipeline = self.pipelines.get(key)?;
        self.bind_inputs(pipeline, opts, cells)?;
        let mut params = self.params_for(camera, tf, opts);
        if let Some(b) = brick {
            let mode = if b.weights {
                crate::layout::BRICK_WEIGHT
            } else {
                crate::layout::BRICK_CARRY
            };
            params.set_brick(&b.brick, mode);
        }
        let max_code = self.max_code().filter(|_| opts.method == Method::Adaptive);
        let tile = self.knobs.tile.unwrap_or_else(|| {
            let per_ray = raycast::worst_samples_per_ray(&self.grid, opts, max_code);
            raycast::tile_edge(per_ray, raycast::tile_budget(self.ctx.is_cpu()))
        });
        let error = (opts.method == Method::Adaptive).then_some((error, budget));
        let green_blue = self.green_blue.as_ref().filter(|_| self.colour);
        let result = raycast::run(
            &self.ctx,
            pipeline,
            &self.params,
            &params,
            out,
            aux,
            error,
            green_blue,
            raycast::Coverage {
                tile,
                carry: brick.is_some(),
                rect: brick.map(|b| b.rect),
                readback: brick.is_none_or(|b| b.last && !b.weights),
            },
        )?;
        let mut stats = RenderStats::new(opts, self.ctx.device_name());
        stats.backend = "gpu".into();
        stats.raycast_ms = result.gpu_ms;
        (stats.attribute_ms, stats.attributes_reused) = match prepass {
            Prepass::Ran(ms) => (ms, false),
            Prepass::Reused => (None, opts.method != Method::Rsc),
        };
        // Rays the driver's loop limit cut short where what they left out
        // could show (the casters flag them in the auxiliary image's w:
        // raycast 1, adaptive + 2, judged at the cut: at most T times the
        // largest emission, the bound early termination uses, over 1/256
        // gray level, the 16-bit PNG's resolution).
        let flag = if opts.method == Method::Adaptive {
            2.0
        } else {
            1.0
        };
        let cut = result.aux.iter().filter(|a| a[3] >= flag).count();
        if cut > 0 {
            return Err(crate::gpu::GpuError::LoopLimit {
                cut,
                rays: result.aux.len(),
                edge: self.max_brick_edge,
            });
        }
        let mut data = Vec::with_capacity(result.texels.len());
        for t in &result.texels {
            data.push(t[0]);
            stats.samples += t[1] as u64;
            stats.scr_samples += t[2] as u64;
            stats.segments += t[3] as u64;
        }
        stats.memory = Some(self.memory(opts.method, cells));
        stats.scr_layout =
            (opts.method == Method::Scr).then(|| if cells { "cells" } else { "plain" }.to_string());
        stats.pipelines = self.pipelines.take_log();
        stats.pipeline_ms = stats.pipelines.iter().map(|b| b.ms).sum();
        stats.first_use = self.first_dispatch;
        stats.pipeline_cache = Some(self.ctx.pipeline_cache_status().to_string());
        let error_map = match (opts.pixel_error, result.errors) {
            (Some(_), Some(data)) => Some(FloatImage {
                width: opts.width,
                height: opts.height,
                data,
            }),
            _ => None,
        };
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.finish(error_map.as_ref());
        let plane = |data: Vec<f32>| FloatImage {
            width: opts.width,
            height: opts.height,
            data,
        };
        let unit = self.grid.unit() as f32;
        // The shaders' "none" is INF = 3e38 (grid.glsl).
        let world = |v: f32| if v >= 1e38 { f32::INFINITY } else { v * unit };
        let depth = result.aux.iter().map(|a| world(a[1])).collect();
        let entry = result.aux.iter().map(|a| world(a[2])).collect();
        // A colour table's walk: red in the texels, green and blue beside.
        let (image, colour) = match result.green_blue {
            Some(gb) if self.colour => {
                let rgb = [
                    plane(data),
                    plane(gb.iter().map(|c| c[0]).collect()),
                    plane(gb.iter().map(|c| c[1]).collect()),
                ];
                (crate::stats::luma(&rgb), Some(Box::new(rgb)))
            }
            _ => (plane(data), None),
        };
        Ok(Rendered {
            colour,
            image,
            error_map,
            transmittance: plane(result.aux.iter().map(|a| a[0]).collect()),
            depth: plane(depth),
            entry: plane(entry),
            stats,
        })
    }

    /// Makes the ray casters' output images unless they exist at the
    /// render's size.
    fn ensure_output(&mut self, opts: &RenderOptions) -> GpuResult<()> {
        let fits = matches!(&self.output, Some((img, ..)) if img.extent()[..2] == [opts.width, opts.height]);
        if !fits {
            self.output = None;
            let size = [opts.width, opts.height];
            let usage = vk::ImageUsageFlags::STORAGE
                | vk::ImageUsageFlags::TRANSFER_SRC
                | vk::ImageUsageFlags::TRANSFER_DST;
            let color = Image::new_2d(
                &self.ctx,
                "ray casting output",
                size,
                vk::Format::R32G32B32A32_SFLOAT,
                usage,
            )?;
            let error = Image::new_2d(
                &self.ctx,
                "error bounds",
                size,
                vk::Format::R32_SFLOAT,
                usage,
            )?;
            let aux = Image::new_2d(
                &self.ctx,
                "transmittance, depth and brick entry",
                size,
                vk::Format::R32G32B32A32_SFLOAT,
                usage,
            )?;
            let budget = Image::new_2d(
                &self.ctx,
                "per-pixel budget and weight",
                size,
                vk::Format::R32G32_SFLOAT,
                usage,
            )?;
            self.output = Some((color, error, aux, budget));
            self.green_blue = None;
        }
        if self.colour && self.green_blue.is_none() {
            self.green_blue = Some(Image::new_2d(
                &self.ctx,
                "green and blue intensity",
                [opts.width, opts.height],
                vk::Format::R32G32_SFLOAT,
                vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST,
            )?);
        }
        Ok(())
    }

    /// Binds the volume and the tau/sigma (or cell) and attribute textures
    /// a ray caster reads; a 1^3 placeholder where it reads none (R(SC)'s
    /// tau/sigma), so every binding is valid.
    fn bind_inputs(
        &self,
        pipeline: &ComputePipeline,
        opts: &RenderOptions,
        cells: bool,
    ) -> GpuResult<()> {
        pipeline.bind_sampled_image(1, self.volume_image()?);
        match (&self.cached, self.cells()) {
            (_, Some(c)) if cells => {
                pipeline.bind_sampled_image(2, c);
                pipeline.bind_sampled_image(3, &self.placeholder);
            }
            (Some((_, tex)), _) if opts.method != Method::Rsc => {
                tex.bind_tau_sigma(pipeline, (2, 3), vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL);
                if opts.method == Method::Adaptive {
                    pipeline.bind_sampled_image(5, &tex.attr);
                }
            }
            _ => {
                pipeline.bind_sampled_image(2, &self.placeholder);
                pipeline.bind_sampled_image(3, &self.placeholder);
            }
        }
        Ok(())
    }
}
