//! The images a `GpuRenderer` keeps between renders, and the `ensure_*`
//! functions that make them when the next render cannot reuse them: the
//! attribute textures (under the [`AttributeKey`] they were made for),
//! their cell-gathered (SC)R copy, and the ray casters' output images (at
//! the last render's size). Each `ensure_*` returns what it ensured, so a
//! caller never looks the image up again in an `Option` it knows is full.
//!
//! `Output::ensure` takes the renderer's `output` field rather than the
//! renderer, so that a pass can hold the output images and borrow the
//! renderer's other fields (context, parameter buffer, pipelines) beside
//! them.

use super::*;

/// Why the cell gather cannot run without attribute textures.
const GATHER_NEEDS_TEXTURES: &str = "the (SC)R cell gather needs the voxel tau/sigma first";

/// What a render's pre-pass step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Prepass {
    /// The cached textures served the render.
    Reused,
    /// It ran now; its GPU time (`None` without timestamps).
    Ran(Option<f64>),
}

impl Prepass {
    /// The pre-pass of this step followed by `next`: what ran, its times
    /// added (reused when neither ran).
    pub(super) fn then(self, next: Prepass) -> Prepass {
        match (self, next) {
            (p, Prepass::Reused) => p,
            (Prepass::Reused, ran) => ran,
            (Prepass::Ran(a), Prepass::Ran(b)) => {
                Prepass::Ran(crate::gpu::vulkan::timer::add_ms(a, b))
            }
        }
    }
}

/// The ray casters' output images at one size.
pub(super) struct Output {
    /// Intensity and counters (RGBA32F).
    pub intensity: Image,
    /// Error bound and estimate (RG32F).
    pub error: Image,
    /// Transmittance, depth and brick entry (RGBA32F).
    pub aux: Image,
    /// A bricked per-pixel render's budget and weight (RG32F).
    pub budget: Image,
    /// A colour table's casters' green and blue intensity (RG32F), made
    /// by the first colour render at this size.
    pub green_blue: Option<Image>,
    /// A refined render's second-pass pixel list (row-major u32 indices,
    /// host-written), grown to the longest list yet; one entry until a
    /// render refines.
    pub list: Buffer,
}

/// Usage of every output image: written by the casters, cleared by a
/// bricked render, read back.
const OUTPUT_USAGE: vk::ImageUsageFlags = vk::ImageUsageFlags::from_raw(
    vk::ImageUsageFlags::STORAGE.as_raw()
        | vk::ImageUsageFlags::TRANSFER_SRC.as_raw()
        | vk::ImageUsageFlags::TRANSFER_DST.as_raw(),
);

impl Output {
    /// The output images `slot` holds if they are `width` x `height`.
    pub(super) fn at_size(slot: &Option<Output>, width: u32, height: u32) -> Option<&Output> {
        slot.as_ref()
            .filter(|o| o.intensity.extent()[..2] == [width, height])
    }

    /// Makes the output images unless `slot` holds them at the render's
    /// size, and a colour table's green and blue (`colour`) unless they
    /// are there.
    pub(super) fn ensure<'a>(
        slot: &'a mut Option<Output>,
        ctx: &Arc<Context>,
        opts: &RenderOptions,
        colour: bool,
    ) -> GpuResult<&'a mut Output> {
        let size = [opts.width, opts.height];
        let output = match slot.take() {
            Some(o) if o.intensity.extent()[..2] == size => slot.insert(o),
            old => {
                // The old images go before the new ones are allocated.
                drop(old);
                let image = |name: &str, format: vk::Format| {
                    Image::new_2d(ctx, name, size, format, OUTPUT_USAGE)
                };
                slot.insert(Output {
                    intensity: image("ray casting output", vk::Format::R32G32B32A32_SFLOAT)?,
                    error: image("error bound and estimate", vk::Format::R32G32_SFLOAT)?,
                    aux: image(
                        "transmittance, depth and brick entry",
                        vk::Format::R32G32B32A32_SFLOAT,
                    )?,
                    budget: image("per-pixel budget and weight", vk::Format::R32G32_SFLOAT)?,
                    green_blue: None,
                    list: pixel_list(ctx, 1)?,
                })
            }
        };
        if colour && output.green_blue.is_none() {
            output.green_blue = Some(Image::new_2d(
                ctx,
                "green and blue intensity",
                size,
                vk::Format::R32G32_SFLOAT,
                OUTPUT_USAGE,
            )?);
        }
        Ok(output)
    }
}

/// A host-written storage buffer for a pixel list of `len` entries.
fn pixel_list(ctx: &Arc<Context>, len: usize) -> GpuResult<Buffer> {
    Buffer::new(
        ctx,
        "refinement pixel list",
        4 * len.max(1) as u64,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::CpuToGpu,
    )
}

impl Output {
    /// Writes `list` into the pixel list buffer, growing it if needed
    /// (nothing reads the buffer between renders: every submission has
    /// completed when a render returns).
    pub(super) fn write_list(&mut self, ctx: &Arc<Context>, list: &[u32]) -> GpuResult<()> {
        let bytes = std::mem::size_of_val(list) as u64;
        if bytes > self.list.size() {
            self.list = pixel_list(ctx, list.len())?;
        }
        self.list.write_bytes(0, bytemuck::cast_slice(list))
    }
}

impl GpuRenderer {
    /// Makes sure attribute textures serving `need` exist (with D(c) if
    /// `keep_d`); returns what the step did and the textures.
    pub(super) fn ensure_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        need: AttributeKey,
        keep_d: bool,
    ) -> GpuResult<(Prepass, &AttributeTextures)> {
        self.use_transfer(tf);
        let (prepass, entry) = match self.cached.take() {
            Some((k, t)) if k.serves(&need) && (!keep_d || t.with_d) => (Prepass::Reused, (k, t)),
            old => {
                // Kept until the new pass is about to run.
                self.cached = old;
                let tex = self.run_attributes(camera, tf, opts, &need, keep_d)?;
                (Prepass::Ran(tex.gpu_ms), (need, tex))
            }
        };
        let (_, tex) = self.cached.insert(entry);
        Ok((prepass, tex))
    }

    /// Runs the attribute pass for `need` (freeing the cached textures
    /// once its pipelines are built).
    fn run_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        need: &AttributeKey,
        keep_d: bool,
    ) -> GpuResult<AttributeTextures> {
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
        let job = self.attribute_job(self.pipelines.get(voxels)?, mode, &params, f)?;
        let tex = attributes::run(&self.ctx, &job)?;
        self.attribute_passes += 1;
        Ok(tex)
    }

    /// A run of the attribute pass over the voxel box on the device, at
    /// tau/sigma `format`, for the transfer function rendered with.
    pub(super) fn attribute_job<'a>(
        &'a self,
        voxels: &'a ComputePipeline,
        mode: AttributeMode<'a>,
        base: &'a Params,
        format: TexFormat,
    ) -> GpuResult<AttributeJob<'a>> {
        Ok(AttributeJob {
            voxels,
            mode,
            params: &self.params,
            base,
            volume: self.volume_image()?,
            dims: self.extent,
            format,
            colour: self.colour,
            slab_voxels: self.knobs.attribute_slab_voxels,
            // A whole volume's pass (a bricked render's bar counts bricks).
            progress: self
                .progress
                .as_ref()
                .filter(|_| self.extent == self.grid.dims),
        })
    }

    /// The cell-gathered (SC)R copy of the cached attributes, if made.
    pub(super) fn cells(&self) -> Option<&Image> {
        self.cached.as_ref().and_then(|(_, t)| t.cells.as_ref())
    }

    /// Makes the cell-gathered copy of the cached R8 tau/sigma unless it
    /// exists; returns what the step did and the cells.
    pub(super) fn ensure_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<(Prepass, &Image)> {
        let (prepass, cells) = match self.cached.as_mut().and_then(|(_, t)| t.cells.take()) {
            Some(cells) => (Prepass::Reused, cells),
            None => {
                let (cells, ms) = self.gather_cells(camera, tf, opts)?;
                (Prepass::Ran(ms), cells)
            }
        };
        let tex = self.textures_for_cells()?;
        Ok((prepass, tex.cells.insert(cells)))
    }

    /// The cached attribute textures the cell gather reads.
    fn textures_for_cells(&mut self) -> GpuResult<&mut AttributeTextures> {
        match self.cached.as_mut() {
            Some((_, tex)) => Ok(tex),
            None => Err(GpuError::Usage(String::from(GATHER_NEEDS_TEXTURES))),
        }
    }

    /// Runs the (SC)R cell gather over the cached R8 tau/sigma.
    fn gather_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<(Image, Option<f64>)> {
        let gather = self.pipeline(Pass::CellGather, tf)?;
        let params = self.params_for(camera, tf, opts);
        let gather = self.pipelines.get(gather)?;
        let dims = self.extent;
        let Some((_, tex)) = self.cached.as_ref() else {
            return Err(GpuError::Usage(String::from(GATHER_NEEDS_TEXTURES)));
        };
        let Some(sigma) = tex.sigma.as_ref() else {
            return Err(GpuError::Usage(String::from(
                "the (SC)R cell gather reads gray tau/sigma textures",
            )));
        };
        scr_cells::run(
            &self.ctx,
            gather,
            &self.params,
            &params,
            &tex.tau,
            sigma,
            dims,
            self.knobs.attribute_slab_voxels,
        )
    }
}
