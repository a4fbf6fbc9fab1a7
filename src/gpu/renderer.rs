//! `GpuRenderer`: the uploaded volume, the three pipelines, and the
//! attribute textures cached across renders.
//!
//! Attributes depend on the volume, the transfer function, the texture
//! format and (for the adaptive method) E_b, the RRL bits and the RMF
//! tolerance, never on the camera or image size. `render` reruns the pass
//! only when one of those changed (`attribute_passes` counts the runs), so a
//! walk-through of camera moves reuses them, as the paper intends.

use std::sync::Arc;
use std::time::Instant;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::camera::Camera;
use crate::gpu::attributes::{self, AttributeTextures};
use crate::gpu::buffer::Buffer;
use crate::gpu::context::Context;
use crate::gpu::error::GpuResult;
use crate::gpu::image::{download_image, upload_image, Image};
use crate::gpu::pipeline::ComputePipeline;
use crate::gpu::raycast;
use crate::gpu::scr_cells;
use crate::gpu::spirv;
use crate::grid::Grid;
use crate::layout::{METHOD_RSC, METHOD_SCR, METHOD_SCR_CELLS};
use crate::params::{Method, Params, RenderOptions, TexFormat};
use crate::picture::FloatImage;
use crate::render::{Memory, RenderStats, Rendered};
use crate::transfer::Transfer;
use crate::volume::Volume;

/// What the cached attribute textures were computed from.
#[derive(Clone, Debug, PartialEq)]
struct AttrKey {
    transfer: Transfer,
    format: TexFormat,
    /// Adaptive parameters when the RMF/RRL were computed (`None`: only tau/sigma).
    adaptive: Option<(u64, u32, u64)>,
    with_d: bool,
}

/// The attribute pass timed in parts (Table 2 of the paper); `None` where
/// the device has no timestamps.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct AttributeTiming {
    /// tau and sigma by R(SC) at the 4^3 points of every voxel region.
    pub evaluation_ms: Option<f64>,
    /// Haar coefficients, derivative estimates, D(c), RMF and RRL.
    pub wavelet_ms: Option<f64>,
    /// The RMF support check (last dispatch).
    pub support_ms: Option<f64>,
}

impl AttributeTiming {
    /// The whole pass: the full first dispatches and the support check.
    pub fn total_ms(&self) -> Option<f64> {
        Some(self.evaluation_ms? + self.wavelet_ms? + self.support_ms?)
    }
}

/// Attribute images read back for inspection (`precast attributes`, tests).
pub struct AttributeReadback {
    pub tau: Vec<f32>,
    pub sigma: Vec<f32>,
    pub attr: Vec<u8>,
    pub d: Vec<f32>,
    pub gpu_ms: Option<f64>,
}

/// The pipelines whose shaders classify and shade, specialised for one
/// transfer-function shape: `ISO_COUNT` (constant_id 0) iso surfaces and
/// `LIGHT_COUNT` (constant_id 1) lights (see shaders/include/transfer.glsl).
struct ShadedPipelines {
    /// (iso surfaces, lights) these were specialised for.
    counts: (u32, u32),
    /// Constant-step R(SC).
    rsc: ComputePipeline,
    /// The adaptive ray caster: `[NONEMPTY_SCR=0, NONEMPTY_SCR=1]`.
    adaptive: [ComputePipeline; 2],
    /// One attribute pipeline per tau/sigma texture format: its first
    /// dispatch (`ATTR_LIST=0`) and its work-list dispatch (`ATTR_LIST=1`).
    attributes: Vec<(TexFormat, ComputePipeline)>,
    attribute_lists: Vec<(TexFormat, ComputePipeline)>,
}

impl ShadedPipelines {
    /// Builds every shading pipeline for `bits`-bit volumes, specialised for
    /// `counts` = (iso surfaces, lights).
    fn new(ctx: &Arc<Context>, bits: u8, counts: (u32, u32)) -> GpuResult<ShadedPipelines> {
        let spec = [(0, counts.0), (1, counts.1)];
        let bits = format!("VOLUME_BITS={bits}");
        let mut attributes = Vec::new();
        let mut attribute_lists = Vec::new();
        for f in [TexFormat::R8, TexFormat::R16, TexFormat::R32f] {
            for (list, name, out) in [
                (0, "attributes", &mut attributes),
                (1, "attributes (work list)", &mut attribute_lists),
            ] {
                let key = format!("{bits},TS_FORMAT={},ATTR_LIST={list}", ts_key(f));
                let code = shader("attributes", &key)?;
                out.push((
                    f,
                    ComputePipeline::new(ctx, name, code, attributes::BINDINGS, &spec)?,
                ));
            }
        }
        let adaptive = |key: &str, name: &str| {
            ComputePipeline::new(
                ctx,
                name,
                shader("adaptive", &format!("{bits},NONEMPTY_SCR={key}"))?,
                raycast::BINDINGS,
                &spec,
            )
        };
        Ok(ShadedPipelines {
            counts,
            rsc: ComputePipeline::new(
                ctx,
                "raycast R(SC)",
                // Runs at every step (measured no slower at step 1 and up to
                // 3x faster at fine steps; see raycast::takes_runs).
                shader(
                    "raycast",
                    &format!("{bits},RAYCAST_METHOD={METHOD_RSC},RAYCAST_RUNS=1"),
                )?,
                &raycast::BINDINGS[..5],
                &spec,
            )?,
            adaptive: [
                adaptive("0", "adaptive (empty (SC)R regions)")?,
                adaptive("1", "adaptive")?,
            ],
            attributes,
            attribute_lists,
        })
    }

    /// The attribute pass's (first, work-list) pipelines for `format`.
    fn attributes(&self, format: TexFormat) -> (&ComputePipeline, &ComputePipeline) {
        (
            for_format(&self.attributes, format),
            for_format(&self.attribute_lists, format),
        )
    }
}

/// The pipeline built for tau/sigma texture `format` (one is built per format).
fn for_format(pipelines: &[(TexFormat, ComputePipeline)], format: TexFormat) -> &ComputePipeline {
    pipelines
        .iter()
        .find(|(f, _)| *f == format)
        .map(|(_, p)| p)
        .expect("a pipeline per format")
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

/// The SPIR-V of one built shader variant.
fn shader(stem: &str, key: &str) -> GpuResult<&'static [u8]> {
    spirv::get(stem, key)
        .ok_or_else(|| crate::gpu::GpuError::Spirv(format!("{stem} [{key}] was not built")))
}

/// The `TS_FORMAT` variant key of a tau/sigma texture format.
fn ts_key(f: TexFormat) -> &'static str {
    match f {
        TexFormat::R8 => "r8",
        TexFormat::R16 => "r16",
        TexFormat::R32f => "r32f",
    }
}

/// (iso surfaces, lights) of a transfer function: the specialisation of
/// the shading pipelines.
fn shading_counts(tf: &Transfer) -> (u32, u32) {
    (tf.surfaces.len() as u32, tf.shading.lights.len() as u32)
}

pub struct GpuRenderer {
    // Field order is drop order: resources before the context they hold.
    /// The pipelines that classify and shade, for the transfer function
    /// shape they were specialised for (built on first use).
    shaded: Option<ShadedPipelines>,
    /// Constant-step (SC)R, which reads shaded voxels and shades nothing,
    /// built on first use: keyed by (`RAYCAST_METHOD`: from the plain
    /// tau/sigma textures or the cell-gathered R8 ones, `RAYCAST_RUNS`).
    scr: Vec<((u32, bool), ComputePipeline)>,
    /// The cell gather (`scr_cells.comp`), built on first use.
    cell_gather: Option<ComputePipeline>,
    support: Vec<(TexFormat, ComputePipeline)>,
    params: Buffer,
    volume: Image,
    placeholder: Image,
    cached: Option<(AttrKey, AttributeTextures)>,
    output: Option<Image>,
    grid: Grid,
    bits: u8,
    /// How many times the attribute pass has run.
    pub attribute_passes: u32,
    /// Always use the adaptive variant with the (SC)R sampling path (tests
    /// compare the two variants' images).
    #[doc(hidden)]
    pub general_adaptive: bool,
    /// Voxels per submission of the attribute pass (default
    /// `attributes::SLAB_VOXELS`; tests shrink it to exercise slabbing).
    pub attribute_slab_voxels: u64,
    /// Workgroups per row of the attribute pass's work-list dispatch
    /// (default `layout::ATTR_LIST_ROW`; tests shrink it so long lists take
    /// several rows; clamped by `attributes::list_row`).
    #[doc(hidden)]
    pub attribute_list_row: u32,
    /// Ray-casting tile edge instead of `raycast::tile_edge`'s (tests set it
    /// to exercise tiling; clamped to `MIN_TILE ..= MAX_TILE`).
    #[doc(hidden)]
    pub tile_override: Option<u32>,
    /// Whether constant-step (SC)R takes runs, instead of
    /// `raycast::takes_runs`'s choice (tests set it to compare the two).
    #[doc(hidden)]
    pub runs_override: Option<bool>,
    ctx: Arc<Context>,
}

impl GpuRenderer {
    /// Uploads `volume` and builds the pipelines that do not shade ((SC)R,
    /// the RMF support pass); the shading ones are specialised per
    /// transfer-function shape and built by [`prepare_shading`] or the first
    /// render that needs them.
    ///
    /// [`prepare_shading`]: GpuRenderer::prepare_shading
    ///
    /// The voxel values live in an RGBA32_UINT 3D image whose texels are
    /// tiles of 4 x 4 voxels of a slice at 8 bits, 4 x 2 at 16
    /// ([`Volume::to_gpu_tiles`]; 1 or 2 bytes per voxel as the paper's
    /// Table 1, plus padding to whole tiles), read with `texelFetch`: R(SC)
    /// reads a 4^3 neighbourhood in 16 (24) texel fetches, which on llvmpipe
    /// costs half of the 32 (48) per-invocation word loads of a packed
    /// storage buffer (measured: Marschner-Lobb at step 1, 215 -> 105 ms),
    /// because a fetch is one gather per texel while a storage-buffer load
    /// is a loop over lanes per word. The 3D image limit applies to the
    /// voxel tau/sigma/attribute textures, which have the volume's size.
    pub fn new(ctx: &Arc<Context>, volume: &Volume) -> GpuResult<GpuRenderer> {
        let max3d = ctx.limits().max_image_dimension3_d;
        if volume.dims.iter().any(|&d| d > max3d) {
            return Err(crate::gpu::GpuError::Limit {
                what: format!(
                    "volume {}x{}x{}",
                    volume.dims[0], volume.dims[1], volume.dims[2]
                ),
                detail: format!("maxImageDimension3D is {max3d}"),
            });
        }
        let dims = format!(
            "volume {}x{}x{} ({}-bit)",
            volume.dims[0], volume.dims[1], volume.dims[2], volume.bits
        );
        let voxels = volume.voxel_count();
        let tile_extent = volume.gpu_tile_extent();
        // The tiled volume image, padding to whole tiles included.
        let volume_bytes = tile_extent.iter().map(|&e| u64::from(e)).product::<u64>()
            * u64::from(crate::layout::VOLUME_TILE_BYTES);
        // The smallest set a render needs beside the volume: R8 tau and sigma
        // and the R8 attribute image (1 B/voxel each); larger tau/sigma
        // formats are checked again when their textures are made.
        ctx.check_memory(&dims, volume_bytes + 3 * voxels)?;
        let tiles = sampled_3d(
            ctx,
            "volume tiles",
            tile_extent,
            vk::Format::R32G32B32A32_UINT,
            &volume.to_gpu_tiles(),
        )?;
        // Stand-in for the voxel tau/sigma bindings of R(SC), which reads none.
        let placeholder = sampled_3d(
            ctx,
            "placeholder texture",
            [1, 1, 1],
            vk::Format::R8_UNORM,
            &[0],
        )?;
        let mut support = Vec::new();
        for f in [TexFormat::R8, TexFormat::R16, TexFormat::R32f] {
            let code = shader("rmf_support", &format!("TS_FORMAT={}", ts_key(f)))?;
            support.push((
                f,
                ComputePipeline::new(ctx, "rmf support", code, attributes::SUPPORT_BINDINGS, &[])?,
            ));
        }
        Ok(GpuRenderer {
            shaded: None,
            scr: Vec::new(),
            cell_gather: None,
            support,
            params: Buffer::new(
                ctx,
                "params",
                std::mem::size_of::<Params>() as u64,
                vk::BufferUsageFlags::UNIFORM_BUFFER,
                MemoryLocation::CpuToGpu,
            )?,
            volume: tiles,
            placeholder,
            cached: None,
            output: None,
            grid: Grid::new(volume.dims, volume.spacing),
            bits: volume.bits,
            attribute_passes: 0,
            general_adaptive: false,
            attribute_slab_voxels: attributes::SLAB_VOXELS,
            attribute_list_row: crate::layout::ATTR_LIST_ROW,
            tile_override: None,
            runs_override: None,
            ctx: ctx.clone(),
        })
    }

    /// Regions of the cached attributes with RMF = (SC)R and a non-zero
    /// voxel tau or sigma (`None` before an adaptive attribute pass).
    pub fn nonempty_scr_regions(&self) -> Option<u32> {
        self.cached
            .as_ref()
            .and_then(|(_, t)| t.nonempty_scr_regions)
    }

    /// The largest RRL of the cached attributes (`None` before an adaptive
    /// attribute pass).
    pub fn max_rrl(&self) -> Option<u32> {
        self.cached.as_ref().and_then(|(_, t)| t.max_rrl)
    }

    /// Builds the shading pipelines for `tf`'s shape (its iso surface and
    /// light counts) unless built already. Rendering does this itself on
    /// first use; calling it beforehand keeps the build (about 1.5 s on
    /// llvmpipe) out of the first render's wall time.
    pub fn prepare_shading(&mut self, tf: &Transfer) -> GpuResult<()> {
        tf.validate().map_err(crate::gpu::GpuError::Usage)?;
        self.ensure_shaded(tf)
    }

    /// Builds the shading pipelines for `tf`'s shape unless built already.
    fn ensure_shaded(&mut self, tf: &Transfer) -> GpuResult<()> {
        let counts = shading_counts(tf);
        if self.shaded.as_ref().is_some_and(|p| p.counts == counts) {
            return Ok(());
        }
        self.shaded = None;
        self.shaded = Some(ShadedPipelines::new(&self.ctx, self.bits, counts)?);
        Ok(())
    }

    fn shaded(&self) -> &ShadedPipelines {
        self.shaded.as_ref().expect("ensure_shaded ran first")
    }

    pub fn context(&self) -> &Arc<Context> {
        &self.ctx
    }

    fn key(tf: &Transfer, opts: &RenderOptions, full: bool, with_d: bool) -> AttrKey {
        AttrKey {
            transfer: tf.clone(),
            format: opts.tau_sigma_format,
            adaptive: full.then(|| (opts.eb.to_bits(), opts.bits, opts.rmf_tolerance.to_bits())),
            with_d,
        }
    }

    /// Makes sure attribute textures for (`tf`, `opts`) exist; returns the
    /// GPU time of the pass if it ran now.
    fn ensure_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        full: bool,
        with_d: bool,
    ) -> GpuResult<Option<Option<f64>>> {
        if let Some((k, _)) = &self.cached {
            // A full (adaptive) set also serves (SC)R if the rest matches.
            let reusable = k.transfer == *tf
                && k.format == opts.tau_sigma_format
                && (!with_d || k.with_d)
                && match (full, &k.adaptive) {
                    (false, _) => true,
                    (true, Some(_)) => k.adaptive == Self::key(tf, opts, true, false).adaptive,
                    (true, None) => false,
                };
            if reusable {
                return Ok(None);
            }
        }
        self.ensure_shaded(tf)?;
        let params = self.attribute_params(camera, tf, opts, full as u32);
        self.params.write_bytes(0, bytemuck::bytes_of(&params))?;
        self.cached = None;
        let (first, list) = self.shaded().attributes(opts.tau_sigma_format);
        let tex = attributes::run(
            &self.ctx,
            first,
            list,
            for_format(&self.support, opts.tau_sigma_format),
            &self.params,
            &params,
            &self.volume,
            self.grid.dims,
            opts.tau_sigma_format,
            full,
            with_d,
            false,
            self.attribute_slab_voxels,
        )?;
        self.attribute_passes += 1;
        let ms = tex.gpu_ms;
        self.cached = Some((Self::key(tf, opts, full, with_d), tex));
        Ok(Some(ms))
    }

    /// The attribute pass's parameter block: `Params::counts.z` = `mode`
    /// (0 tau/sigma only, 1 full, 2 stop after the evaluation) and the
    /// work-list row in `tile.w` (`attributes::run` adds each slab's `tile.z`).
    fn attribute_params(
        &self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        mode: u32,
    ) -> Params {
        let mut params = Params::new(&self.grid, self.bits, camera, tf, opts);
        params.counts[2] = mode;
        params.tile[3] = attributes::list_row(&self.ctx, self.attribute_list_row);
        params
    }

    /// Builds the constant-step (SC)R pipeline for `key` = (`RAYCAST_METHOD`,
    /// `RAYCAST_RUNS`) unless built.
    fn ensure_scr(&mut self, key: (u32, bool)) -> GpuResult<()> {
        if self.scr.iter().any(|(k, _)| *k == key) {
            return Ok(());
        }
        let (method, runs) = key;
        let name = match (method == METHOD_SCR_CELLS, runs) {
            (false, false) => "raycast (SC)R",
            (false, true) => "raycast (SC)R, runs",
            (true, false) => "raycast (SC)R cells",
            (true, true) => "raycast (SC)R cells, runs",
        };
        let code = shader(
            "raycast",
            &format!(
                "VOLUME_BITS={},RAYCAST_METHOD={method},RAYCAST_RUNS={}",
                self.bits, runs as u32
            ),
        )?;
        let pipeline = ComputePipeline::new(&self.ctx, name, code, &raycast::BINDINGS[..5], &[])?;
        self.scr.push((key, pipeline));
        Ok(())
    }

    /// The cell-gathered (SC)R copy of the cached attributes, if made.
    fn cells(&self) -> Option<&Image> {
        self.cached.as_ref().and_then(|(_, t)| t.cells.as_ref())
    }

    /// Whether a render with `opts` reads the cell-gathered tau/sigma:
    /// constant-step (SC)R at R8 unless turned off (see `cpu::scr_cells`).
    fn uses_cells(opts: &RenderOptions) -> bool {
        opts.method == Method::Scr && opts.scr_cells && opts.tau_sigma_format == TexFormat::R8
    }

    /// Makes the cell-gathered copy of the cached R8 tau/sigma unless it
    /// exists; returns the GPU time of the gather if it ran now.
    fn ensure_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Option<Option<f64>>> {
        if self.cells().is_some() {
            return Ok(None);
        }
        if self.cell_gather.is_none() {
            self.cell_gather = Some(ComputePipeline::new(
                &self.ctx,
                "(SC)R cell gather",
                shader("scr_cells", "")?,
                scr_cells::BINDINGS,
                &[],
            )?);
        }
        let Some(gather) = self.cell_gather.as_ref() else {
            unreachable!("just built")
        };
        let params = Params::new(&self.grid, self.bits, camera, tf, opts);
        let Some((_, tex)) = self.cached.as_mut() else {
            unreachable!("attributes ensured before the cells")
        };
        let (cells, ms) = scr_cells::run(
            &self.ctx,
            gather,
            &self.params,
            &params,
            &tex.tau,
            &tex.sigma,
            self.grid.dims,
            self.attribute_slab_voxels,
        )?;
        tex.cells = Some(cells);
        Ok(Some(ms))
    }

    /// Renders one image.
    pub fn render(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Rendered> {
        // The parameter block holds a bounded number of surfaces and lights.
        tf.validate().map_err(crate::gpu::GpuError::Usage)?;
        opts.validate().map_err(crate::gpu::GpuError::Usage)?;
        let start = Instant::now();
        let mut attribute_ms = None;
        let mut reused = false;
        if opts.method != Method::Rsc {
            match self.ensure_attributes(
                camera,
                tf,
                opts,
                opts.method == Method::Adaptive,
                false,
            )? {
                Some(ms) => attribute_ms = ms,
                None => reused = true,
            }
        }
        let cells = Self::uses_cells(opts);
        if cells {
            // The gather is part of (SC)R's pre-pass: its time adds to the
            // attribute pass's, or is the pre-pass time if those were reused.
            if let Some(ms) = self.ensure_cells(camera, tf, opts)? {
                attribute_ms = if reused {
                    ms
                } else {
                    crate::gpu::timer::add_ms(attribute_ms, ms)
                };
                reused = false;
            }
        }
        if opts.method != Method::Scr {
            self.ensure_shaded(tf)?;
        }
        let scr_key = (
            if cells { METHOD_SCR_CELLS } else { METHOD_SCR },
            self.runs_override
                .unwrap_or_else(|| raycast::takes_runs(opts)),
        );
        if opts.method == Method::Scr {
            self.ensure_scr(scr_key)?;
        }
        let fits =
            matches!(&self.output, Some(img) if img.extent()[..2] == [opts.width, opts.height]);
        if !fits {
            self.output = None;
            self.output = Some(Image::new_2d(
                &self.ctx,
                "ray casting output",
                [opts.width, opts.height],
                vk::Format::R32G32B32A32_SFLOAT,
                vk::ImageUsageFlags::STORAGE | vk::ImageUsageFlags::TRANSFER_SRC,
            )?);
        }
        let Some(out) = self.output.as_ref() else {
            unreachable!("output image just created")
        };
        let pipeline = if opts.method == Method::Adaptive {
            // Without (SC)R regions that hold anything, the variant with no
            // (SC)R sampling path gives the same image, faster.
            match &self.cached {
                Some((_, tex)) if tex.nonempty_scr_regions == Some(0) && !self.general_adaptive => {
                    &self.shaded().adaptive[0]
                }
                _ => &self.shaded().adaptive[1],
            }
        } else if opts.method == Method::Scr {
            match self.scr.iter().find(|(k, _)| *k == scr_key) {
                Some((_, p)) => p,
                None => unreachable!("ensure_scr ran"),
            }
        } else {
            &self.shaded().rsc
        };
        pipeline.bind_sampled_image(1, &self.volume);
        // R(SC) reads no voxel tau/sigma; bind a 1^3 placeholder so
        // every binding is valid.
        match (&self.cached, self.cells()) {
            (_, Some(c)) if cells => {
                pipeline.bind_sampled_image(2, c);
                pipeline.bind_sampled_image(3, &self.placeholder);
            }
            (Some((_, tex)), _) if opts.method != Method::Rsc => {
                pipeline.bind_sampled_image(2, &tex.tau);
                pipeline.bind_sampled_image(3, &tex.sigma);
                if opts.method == Method::Adaptive {
                    pipeline.bind_sampled_image(5, &tex.attr);
                }
            }
            _ => {
                pipeline.bind_sampled_image(2, &self.placeholder);
                pipeline.bind_sampled_image(3, &self.placeholder);
            }
        }
        let params = Params::new(&self.grid, self.bits, camera, tf, opts);
        let max_rrl = self.max_rrl().filter(|_| opts.method == Method::Adaptive);
        let tile = self.tile_override.unwrap_or_else(|| {
            raycast::tile_edge(raycast::worst_samples_per_ray(&self.grid, opts, max_rrl))
        });
        let result = raycast::run(&self.ctx, pipeline, &self.params, &params, out, tile)?;
        let mut stats = RenderStats::new(opts, self.ctx.device_name());
        stats.backend = "gpu".into();
        stats.raycast_ms = result.gpu_ms;
        stats.attribute_ms = attribute_ms;
        stats.attributes_reused = reused;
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
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.finish();
        Ok(Rendered {
            image: FloatImage {
                width: opts.width,
                height: opts.height,
                data,
            },
            stats,
        })
    }

    /// GPU memory (bytes actually allocated) of the images `method` reads
    /// (for (SC)R, from the cell-gathered copy if `scr_cells`: 16 B/voxel).
    pub fn memory(&self, method: Method, scr_cells: bool) -> Memory {
        let voxels = self.grid.dims.iter().map(|&d| d as u64).product::<u64>();
        let volume = self.volume.allocation_size();
        let (ts, attr, ts_texel) = match &self.cached {
            Some((k, t)) => (
                t.tau_sigma_bytes(),
                if t.full { t.attr.allocation_size() } else { 0 },
                2.0 * k.format.bytes() as f64,
            ),
            None => (0, 0, 0.0),
        };
        let vol_texel = self.bits as f64 / 8.0;
        let cells = self
            .cells()
            .filter(|_| scr_cells)
            .map(Image::allocation_size);
        let (v, ts, a, texel) = match method {
            Method::Rsc => (volume, 0, 0, vol_texel),
            Method::Scr => match cells {
                Some(c) => (0, c, 0, scr_cells::CELL_BYTES as f64),
                None => (0, ts, 0, ts_texel),
            },
            Method::Adaptive => (volume, ts, attr, vol_texel + ts_texel + 1.0),
        };
        Memory {
            voxels,
            volume_bytes: v,
            tau_sigma_bytes: ts,
            attribute_bytes: a,
            texel_bytes_per_voxel: texel,
        }
    }

    /// Times the attribute pass in its parts (the paper's Table 2), without
    /// touching the cached attributes: the tau/sigma evaluation at the 4^3
    /// points per region (a run of the first dispatch that stops there), the
    /// Haar analysis, D(c) and RRL (the rest of the first dispatch), and the
    /// RMF support check (the second dispatch). Each the median of `reps`.
    pub fn time_attribute_parts(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        reps: usize,
    ) -> GpuResult<AttributeTiming> {
        self.ensure_shaded(tf)?;
        let (pipeline, list) = self.shaded().attributes(opts.tau_sigma_format);
        let support = for_format(&self.support, opts.tau_sigma_format);
        let mut eval = Vec::new();
        let mut first = Vec::new();
        let mut second = Vec::new();
        for _ in 0..reps.max(1) {
            for mode in [2u32, 1] {
                let params = self.attribute_params(camera, tf, opts, mode);
                self.params.write_bytes(0, bytemuck::bytes_of(&params))?;
                let t = attributes::run(
                    &self.ctx,
                    pipeline,
                    list,
                    support,
                    &self.params,
                    &params,
                    &self.volume,
                    self.grid.dims,
                    opts.tau_sigma_format,
                    true,
                    false,
                    mode == 2,
                    self.attribute_slab_voxels,
                )?;
                if let Some((a, b)) = t.split_ms {
                    if mode == 2 {
                        eval.push(a);
                    } else {
                        first.push(a);
                        second.push(b);
                    }
                }
            }
        }
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        let (e, f, s) = (median(eval), median(first), median(second));
        Ok(AttributeTiming {
            evaluation_ms: e,
            wavelet_ms: match (e, f) {
                (Some(e), Some(f)) => Some((f - e).max(0.0)),
                _ => None,
            },
            support_ms: s,
        })
    }

    /// The cell-gathered (SC)R texels for `opts` (made as a (SC)R render
    /// would make them), read back: for tests of the layout against
    /// `cpu::scr_cells::gather`.
    #[doc(hidden)]
    pub fn read_scr_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Vec<[u32; 4]>> {
        let o = RenderOptions {
            method: Method::Scr,
            tau_sigma_format: TexFormat::R8,
            ..opts.clone()
        };
        self.ensure_attributes(camera, tf, &o, false, false)?;
        self.ensure_cells(camera, tf, &o)?;
        let Some(c) = self.cells() else {
            unreachable!("cells just ensured")
        };
        let bytes = download_image(&self.ctx, c, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, [u32; 4]>(&bytes))
    }

    /// Runs (or reuses) the full attribute pass with D(c) and reads the
    /// images back.
    pub fn read_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<AttributeReadback> {
        let ms = self
            .ensure_attributes(camera, tf, opts, true, true)?
            .flatten();
        let (_, tex) = self.cached.as_ref().expect("attributes just ensured");
        let to_f32 = |img: &Image| -> GpuResult<Vec<f32>> {
            let bytes = download_image(&self.ctx, img, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
            Ok(match img.format() {
                vk::Format::R8_UNORM => bytes.iter().map(|&b| b as f32 / 255.0).collect(),
                vk::Format::R16_UNORM => bytemuck::pod_collect_to_vec::<u8, u16>(&bytes)
                    .iter()
                    .map(|&v| v as f32 / 65535.0)
                    .collect(),
                _ => bytemuck::pod_collect_to_vec::<u8, f32>(&bytes),
            })
        };
        Ok(AttributeReadback {
            tau: to_f32(&tex.tau)?,
            sigma: to_f32(&tex.sigma)?,
            attr: download_image(
                &self.ctx,
                &tex.attr,
                vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
            )?,
            d: match &tex.d {
                Some(d) => to_f32(d)?,
                None => Vec::new(),
            },
            gpu_ms: ms,
        })
    }
}
