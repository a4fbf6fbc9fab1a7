//! The attribute pre-pass on the GPU: `shaders/attributes.comp`, one
//! dispatch over the voxels writing the voxel tau/sigma textures and, for
//! the adaptive method, the R8_UINT attribute texture and D(c) of the
//! regions known to be constant, listing the others; an indirect dispatch
//! of the same shader (`ATTR_LIST=1`) over that work list for their 4^3
//! reconstructions; then `shaders/rmf_support.comp`, a dispatch applying the
//! RMF support condition (see `cpu::rmf_support::rmf_support`).
//!
//! The work list is there for SIMD devices without real branches
//! (llvmpipe runs both sides of an `if` on every vector of lanes): in one
//! dispatch every region paid for the 64 reconstructions, which 53 % of the
//! jaw's regions skip.
//!
//! The outputs are created per run (they are small next to the volume) and
//! left in SHADER_READ_ONLY_OPTIMAL for the ray casters.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::gpu::vulkan::barrier::{record_fresh_for_storage, record_image_barrier};
use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::GpuResult;
use crate::gpu::vulkan::image::Image;
use crate::gpu::vulkan::pipeline::{BindingKind, ComputePipeline};
use crate::gpu::vulkan::timer::{add_ms, TimestampQueries};
use crate::layout::{ATTR_GROUP, ATTR_LIST_ROW, SUPPORT_RUN};
use crate::params::{Params, TexFormat};

/// Binding layout of `attributes.comp`.
pub const BINDINGS: &[BindingKind] = &[
    BindingKind::UniformBuffer, // 0 params
    BindingKind::SampledImage,  // 1 volume tiles
    BindingKind::StorageImage,  // 2 tau out
    BindingKind::StorageImage,  // 3 sigma out
    BindingKind::StorageImage,  // 4 attribute out
    BindingKind::StorageImage,  // 5 D(c) out
    BindingKind::StorageBuffer, // 6 work list (header + entries)
];

/// Bytes before the entries of the work list: the indirect dispatch size
/// (`VkDispatchIndirectCommand`, x y z) and the entry count, all u32.
pub const WORK_LIST_HEADER: u64 = 16;

/// The header the host writes before each slab: no groups (z = 1), no entries.
const EMPTY_WORK_LIST: [u32; 4] = [0, 0, 1, 0];

/// Vulkan format of the voxel tau/sigma textures: one component each, or
/// for a colour table (`colour`) one texture of tau red, green, blue and
/// sigma.
pub fn tau_sigma_format(f: TexFormat, colour: bool) -> vk::Format {
    match (f, colour) {
        (TexFormat::R8, false) => vk::Format::R8_UNORM,
        (TexFormat::R16, false) => vk::Format::R16_UNORM,
        (TexFormat::R32f, false) => vk::Format::R32_SFLOAT,
        (TexFormat::R8, true) => vk::Format::R8G8B8A8_UNORM,
        (TexFormat::R16, true) => vk::Format::R16G16B16A16_UNORM,
        (TexFormat::R32f, true) => vk::Format::R32G32B32A32_SFLOAT,
    }
}

/// Components per voxel of the tau/sigma textures: tau and sigma, or a
/// colour table's three tau components and sigma.
pub fn tau_sigma_components(colour: bool) -> u64 {
    if colour {
        4
    } else {
        2
    }
}

/// Binding layout of `rmf_support.comp`.
pub const SUPPORT_BINDINGS: &[BindingKind] = &[
    BindingKind::UniformBuffer, // 0 params
    BindingKind::SampledImage,  // 1 voxel tau (GENERAL)
    BindingKind::SampledImage,  // 2 voxel sigma (GENERAL)
    BindingKind::StorageImage,  // 3 attributes (read-modify-write)
    BindingKind::SampledImage,  // 4 D(c) (GENERAL)
    BindingKind::StorageBuffer, // 5 count of non-empty (SC)R regions, largest RRL (atomics)
];

/// Textures produced by one run of the pass.
pub struct AttributeTextures {
    /// Voxel tau; for a colour table (`colour()`) tau red, green, blue and
    /// sigma, with a view of its alpha (`Image::alpha_view`).
    pub tau: Image,
    /// Voxel sigma (`None` for a colour table: `tau`'s alpha).
    pub sigma: Option<Image>,
    /// Attribute bytes (a 1^3 placeholder when only tau/sigma were asked for).
    pub attr: Image,
    /// D(c), if asked for.
    pub d: Option<Image>,
    /// The (SC)R cell-gathered copy of R8 tau/sigma, made on first use
    /// (`gpu::passes::scr_cells`).
    pub cells: Option<Image>,
    pub full: bool,
    pub with_d: bool,
    /// GPU time of both dispatches.
    pub gpu_ms: Option<f64>,
    /// (tau/sigma evaluation, Haar analysis and D(c); RMF support check).
    pub split_ms: Option<(f64, f64)>,
    /// Regions whose final RMF is (SC)R and whose voxel tau or sigma is not
    /// 0, counted by the RMF support dispatch (`None` when it did not run).
    /// When 0, every (SC)R region is empty and the adaptive ray caster's
    /// `NONEMPTY_SCR=0` variant renders the same image.
    pub nonempty_scr_regions: Option<u32>,
    /// The largest final attribute byte (D) of any region, found by the same dispatch
    /// (`None` when it did not run): bounds the adaptive caster's work per
    /// ray for its tile size (`gpu::passes::raycast::worst_samples_per_ray`).
    pub max_code: Option<u8>,
}

impl AttributeTextures {
    /// Whether these are a colour table's (one RGBA tau/sigma texture).
    pub fn colour(&self) -> bool {
        self.sigma.is_none()
    }

    /// Bytes of GPU memory the ray casters read from these textures.
    pub fn tau_sigma_bytes(&self) -> u64 {
        self.tau.allocation_size() + self.sigma.as_ref().map_or(0, Image::allocation_size)
    }

    /// Binds voxel tau and sigma as sampled images in `layout`: for a
    /// colour table the whole RGBA texture (tau red, green, blue, sigma)
    /// as tau and its alpha as sigma.
    pub fn bind_tau_sigma(
        &self,
        p: &ComputePipeline,
        (tau_binding, sigma_binding): (u32, u32),
        layout: vk::ImageLayout,
    ) {
        p.bind_sampled_image_in_layout(tau_binding, &self.tau, layout);
        match &self.sigma {
            Some(sigma) => p.bind_sampled_image_in_layout(sigma_binding, sigma, layout),
            None => p.bind_sampled_alpha(sigma_binding, &self.tau, layout),
        }
    }

    /// Bytes of GPU memory all of them hold.
    pub fn allocation_bytes(&self) -> u64 {
        self.tau_sigma_bytes()
            + self.attr.allocation_size()
            + self.d.as_ref().map_or(0, Image::allocation_size)
            + self.cells.as_ref().map_or(0, Image::allocation_size)
    }
}

/// Voxels per submission of the pass.
pub const SLAB_VOXELS: u64 = 1 << 20;

/// The z slabs of a voxel dispatch of `groups` workgroups (edge
/// `ATTR_GROUP`) over `dims`: whole workgroup layers, at most `slab_voxels`
/// voxels each (at least one layer), as (first layer, layers). One
/// submission per slab, so no submission runs long (desktop watchdogs, the
/// fence timeout); used by this pass and the (SC)R cell gather.
pub fn slabs(dims: [u32; 3], groups: [u32; 3], slab_voxels: u64) -> Vec<(u32, u32)> {
    let layer = u64::from(dims[0]) * u64::from(dims[1]) * u64::from(ATTR_GROUP);
    let slab = (slab_voxels / layer.max(1)).clamp(1, u64::from(groups[2].max(1))) as u32;
    (0..groups[2])
        .step_by(slab as usize)
        .map(|z0| (z0, slab.min(groups[2] - z0)))
        .collect()
}

/// The parameter block of the slab starting at workgroup layer `z0`: `base`
/// with the slab's first slice in `Params::dispatch.slab_first_slice`, where the
/// slabbed shaders (`attributes.comp`, `rmf_support.comp`, `scr_cells.comp`)
/// read it.
pub fn slab_params(base: &Params, z0: u32) -> Params {
    let mut p = *base;
    p.dispatch.slab_first_slice = z0 * ATTR_GROUP;
    p
}

/// Workgroups per row of the work-list dispatch for a requested `row`:
/// 1 ..= `ATTR_LIST_ROW` and within the device's `maxComputeWorkGroupCount[0]`.
pub fn list_row(ctx: &Context, row: u32) -> u32 {
    row.clamp(
        1,
        ATTR_LIST_ROW.min(ctx.limits().max_compute_work_group_count[0]),
    )
}

/// What one run of the pass computes, with the pipelines that needs
/// beyond the first dispatch's. The mode is also the shader's
/// `Params::dispatch.attribute_mode` (`code`).
#[derive(Clone, Copy)]
pub enum AttributeMode<'a> {
    /// Voxel tau/sigma only: all that (SC)R reads.
    TauSigma,
    /// tau/sigma, RMF and RRL (the adaptive method); D(c) is kept for
    /// read-back if `keep_d`.
    Full {
        list: &'a ComputePipeline,
        support: &'a ComputePipeline,
        keep_d: bool,
    },
    /// Timing (the paper's Table 2): the first dispatch and the listed
    /// regions' tau/sigma evaluation, stopping before their Haar analysis.
    EvaluateOnly { list: &'a ComputePipeline },
}

impl AttributeMode<'_> {
    /// The mode as `attributes.comp` reads it from `Params::dispatch.attribute_mode`.
    pub fn code(&self) -> u32 {
        match self {
            AttributeMode::TauSigma => 0,
            AttributeMode::Full { .. } => 1,
            AttributeMode::EvaluateOnly { .. } => 2,
        }
    }
}

/// One run of the pass: its pipelines, parameter block and volume.
pub struct AttributeJob<'a> {
    /// `attributes.comp` with `ATTR_LIST=0` (the first dispatch).
    pub voxels: &'a ComputePipeline,
    pub mode: AttributeMode<'a>,
    /// The uniform buffer the slabs' parameter blocks are written to.
    pub params: &'a Buffer,
    /// The render's parameter block; its `list_row` must hold a `list_row()`
    /// (`run` sets the mode and each slab's first slice).
    pub base: &'a Params,
    pub volume: &'a Image,
    pub dims: [u32; 3],
    pub format: TexFormat,
    /// A colour table's pass (`attributes.comp` with `ATTR_COLOUR=1`).
    pub colour: bool,
    /// Voxels per submission (`SLAB_VOXELS`; tests shrink it).
    pub slab_voxels: u64,
    /// A bar a large pass (`PROGRESS_SLABS` slabs or more) advances once
    /// per submission.
    pub progress: Option<&'a indicatif::ProgressBar>,
}

/// Slabs from which a pass shows its progress (16 of `SLAB_VOXELS`: a
/// 256^3 volume, seconds on a CPU device; the shipped scenes have fewer).
pub const PROGRESS_SLABS: usize = 16;

/// Device bytes one run of the pass over textures of `dims` allocates
/// (`full`: the adaptive method's attributes too), and of those the work
/// list's: tau + sigma (`colour`: tau's three components and sigma), and
/// (adaptive) the R8 attributes, the f32 D(c) and the work list (the last
/// two only while the pass runs), which holds up to one entry per voxel of
/// the largest slab.
pub fn need_bytes(
    dims: [u32; 3],
    format: TexFormat,
    colour: bool,
    full: bool,
    slab_voxels: u64,
) -> (u64, u64) {
    let voxels: u64 = dims.iter().map(|&d| u64::from(d)).product();
    let texel = format.bytes() as u64;
    let groups = dims.map(|n| n.div_ceil(ATTR_GROUP));
    let slab_plane = u64::from(dims[0]) * u64::from(dims[1]);
    let list_entries = slabs(dims, groups, slab_voxels)
        .iter()
        .map(|&(z0, n)| slab_plane * u64::from((n * ATTR_GROUP).min(dims[2] - z0 * ATTR_GROUP)))
        .max()
        .unwrap_or(1);
    let list_bytes = WORK_LIST_HEADER + 4 * if full { list_entries } else { 1 };
    (
        voxels * (tau_sigma_components(colour) * texel + if full { 1 + 4 } else { 0 }) + list_bytes,
        list_bytes,
    )
}

/// Runs the pass.
pub fn run(ctx: &Arc<Context>, job: &AttributeJob<'_>) -> GpuResult<AttributeTextures> {
    let (pipeline, params, volume, dims, format) =
        (job.voxels, job.params, job.volume, job.dims, job.format);
    let (list_pipeline, support, with_d) = match job.mode {
        AttributeMode::TauSigma => (None, None, false),
        AttributeMode::Full {
            list,
            support,
            keep_d,
        } => (Some(list), Some(support), keep_d),
        AttributeMode::EvaluateOnly { list } => (Some(list), None, false),
    };
    let full = list_pipeline.is_some();
    let evaluate_only = support.is_none();
    let mut base = *job.base;
    base.dispatch.attribute_mode = job.mode.code();
    let base = &base;
    let slab_voxels = job.slab_voxels;
    let usage = vk::ImageUsageFlags::STORAGE
        | vk::ImageUsageFlags::SAMPLED
        | vk::ImageUsageFlags::TRANSFER_SRC;
    let colour = job.colour;
    let fmt = tau_sigma_format(format, colour);
    let groups = dims.map(|n| n.div_ceil(ATTR_GROUP));
    ctx.check_workgroups(groups)?;
    let slabs = slabs(dims, groups, slab_voxels);
    let (need, list_bytes) = need_bytes(dims, format, colour, full, slab_voxels);
    ctx.check_memory(
        &format!(
            "attribute textures for {}x{}x{} ({format:?} {})",
            dims[0],
            dims[1],
            dims[2],
            if colour {
                "RGB tau, sigma"
            } else {
                "tau/sigma"
            }
        ),
        need,
    )?;
    let (tau, sigma) = if colour {
        let mut tau = Image::new_3d(ctx, "voxel tau RGB and sigma", dims, fmt, usage)?;
        tau.add_alpha_view()?;
        (tau, None)
    } else {
        (
            Image::new_3d(ctx, "voxel tau", dims, fmt, usage)?,
            Some(Image::new_3d(ctx, "voxel sigma", dims, fmt, usage)?),
        )
    };
    let attr_dims = if full { dims } else { [1, 1, 1] };
    let attr = Image::new_3d(
        ctx,
        "voxel attributes",
        attr_dims,
        vk::Format::R8_UINT,
        usage,
    )?;
    // D(c) is needed by the second dispatch; kept afterwards only if asked for.
    let d_dims = if full { dims } else { [1, 1, 1] };
    let d = Image::new_3d(ctx, "voxel D(c)", d_dims, vk::Format::R32_SFLOAT, usage)?;
    let counts = Buffer::new(
        ctx,
        "RMF support counts",
        8,
        vk::BufferUsageFlags::STORAGE_BUFFER,
        MemoryLocation::GpuToCpu,
    )?;
    counts.write_bytes(0, &[0u8; 8])?;
    let list = Buffer::new(
        ctx,
        "attribute work list",
        list_bytes,
        vk::BufferUsageFlags::STORAGE_BUFFER
            | vk::BufferUsageFlags::INDIRECT_BUFFER
            | vk::BufferUsageFlags::TRANSFER_DST,
        MemoryLocation::GpuOnly,
    )?;

    // Both dispatches of attributes.comp share BINDINGS.
    for p in std::iter::once(pipeline).chain(list_pipeline) {
        p.bind_buffer(0, params);
        p.bind_sampled_image(1, volume);
        p.bind_storage_image(2, &tau);
        // (The colour pass does not read binding 3.)
        p.bind_storage_image(3, sigma.as_ref().unwrap_or(&tau));
        p.bind_storage_image(4, &attr);
        p.bind_storage_image(5, &d);
        p.bind_buffer(6, &list);
    }
    // The support dispatch's invocations take SUPPORT_RUN voxels along x each.
    let support_groups_x = dims[0].div_ceil(ATTR_GROUP * SUPPORT_RUN);
    if let Some(support) = support {
        support.bind_buffer(0, params);
        // All of tau (red, green, blue) and sigma (rmf_support.comp).
        support.bind_sampled_image_in_layout(1, &tau, vk::ImageLayout::GENERAL);
        match &sigma {
            Some(s) => support.bind_sampled_image_in_layout(2, s, vk::ImageLayout::GENERAL),
            None => support.bind_sampled_alpha(2, &tau, vk::ImageLayout::GENERAL),
        }
        support.bind_storage_image(3, &attr);
        support.bind_sampled_image_in_layout(4, &d, vk::ImageLayout::GENERAL);
        support.bind_buffer(5, &counts);
    }
    // One submission per slab (`slabs`, `slab_params`).
    let mut steps: Vec<(bool, u32, u32)> = slabs.iter().map(|&(z, n)| (false, z, n)).collect();
    if full && !evaluate_only {
        steps.extend(slabs.iter().map(|&(z, n)| (true, z, n)));
    }
    let timer = TimestampQueries::new(ctx, "attribute pass timestamps", 2)?;
    let outputs: Vec<&Image> = [Some(&tau), sigma.as_ref(), Some(&attr), Some(&d)]
        .into_iter()
        .flatten()
        .collect();
    let (mut first_ms, mut support_ms) = (Some(0.0), Some(0.0));
    let last = steps.len() - 1;
    let bar = job.progress.filter(|_| slabs.len() >= PROGRESS_SLABS);
    if let Some(b) = bar {
        b.set_length(steps.len() as u64);
        b.set_position(0);
        b.set_message("attribute pass");
    }
    for (k, &(is_support, z0, n)) in steps.iter().enumerate() {
        params.write_bytes(0, bytemuck::bytes_of(&slab_params(base, z0)))?;
        ctx.run_commands("attribute pass", |cmd| {
            timer.record_reset(cmd);
            if k == 0 {
                for &img in &outputs {
                    record_fresh_for_storage(ctx, cmd, img);
                }
            } else {
                // earlier slabs' tau/sigma/attribute/D writes -> this dispatch's reads (RAW)
                crate::gpu::vulkan::barrier::record_compute_barrier(ctx, cmd);
            }
            let listing = full && !is_support;
            if listing {
                if k > 0 {
                    // the previous slab's list reads -> this slab's header reset (WAR)
                    crate::gpu::vulkan::barrier::record_memory_barrier(
                        ctx,
                        cmd,
                        (
                            vk::PipelineStageFlags::COMPUTE_SHADER
                                | vk::PipelineStageFlags::DRAW_INDIRECT,
                            vk::AccessFlags::SHADER_READ | vk::AccessFlags::INDIRECT_COMMAND_READ,
                        ),
                        (
                            vk::PipelineStageFlags::TRANSFER,
                            vk::AccessFlags::TRANSFER_WRITE,
                        ),
                    );
                }
                // SAFETY: cmd is recording; the list buffer is live, has
                // TRANSFER_DST usage and holds at least the 16-byte header.
                unsafe {
                    ctx.device().cmd_update_buffer(
                        cmd,
                        list.raw(),
                        0,
                        bytemuck::cast_slice(&EMPTY_WORK_LIST),
                    );
                }
                // header reset -> the first dispatch's atomics on it (RAW/WAW)
                crate::gpu::vulkan::barrier::record_memory_barrier(
                    ctx,
                    cmd,
                    (
                        vk::PipelineStageFlags::TRANSFER,
                        vk::AccessFlags::TRANSFER_WRITE,
                    ),
                    (
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
                    ),
                );
            }
            timer.record_write(cmd, 0, vk::PipelineStageFlags::TOP_OF_PIPE);
            if let (true, Some(support)) = (is_support, support) {
                support.record_dispatch(cmd, [support_groups_x, groups[1], n]);
            } else {
                pipeline.record_dispatch(cmd, [groups[0], groups[1], n]);
            }
            if let (true, Some(list_pipeline)) = (listing, list_pipeline) {
                // work list and its dispatch size -> the list dispatch's indirect
                // and shader reads (RAW)
                crate::gpu::vulkan::barrier::record_memory_barrier(
                    ctx,
                    cmd,
                    (
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::AccessFlags::SHADER_WRITE,
                    ),
                    (
                        vk::PipelineStageFlags::DRAW_INDIRECT
                            | vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::AccessFlags::INDIRECT_COMMAND_READ | vk::AccessFlags::SHADER_READ,
                    ),
                );
                list_pipeline.record_dispatch_indirect(cmd, &list, 0);
            }
            timer.record_write(cmd, 1, vk::PipelineStageFlags::BOTTOM_OF_PIPE);
            if k == last {
                for &img in &outputs {
                    // attribute-pass writes -> ray-caster sampled reads (RAW) and read-only layout
                    record_image_barrier(
                        ctx,
                        cmd,
                        img,
                        vk::ImageLayout::GENERAL,
                        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                        (
                            vk::PipelineStageFlags::COMPUTE_SHADER,
                            vk::AccessFlags::SHADER_WRITE,
                        ),
                        (
                            vk::PipelineStageFlags::COMPUTE_SHADER
                                | vk::PipelineStageFlags::TRANSFER,
                            vk::AccessFlags::SHADER_READ | vk::AccessFlags::TRANSFER_READ,
                        ),
                    );
                }
                // support-pass atomic count -> host read after the fence (RAW)
                crate::gpu::vulkan::barrier::record_memory_barrier(
                    ctx,
                    cmd,
                    (
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::AccessFlags::SHADER_WRITE,
                    ),
                    (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
                );
            }
            Ok(())
        })?;
        let dt = timer.elapsed_ms(0, 1)?;
        let acc = if is_support {
            &mut support_ms
        } else {
            &mut first_ms
        };
        *acc = add_ms(*acc, dt);
        if let Some(b) = bar {
            b.inc(1);
        }
    }
    let split_ms = match (first_ms, support_ms) {
        (Some(a), Some(b)) => Some((a, b)),
        _ => None,
    };
    let gpu_ms = split_ms.map(|(a, b)| a + b);
    let d = with_d.then_some(d);
    // (non-empty (SC)R regions, largest RRL), as the support dispatch counted them.
    let (nonempty_scr_regions, max_code) = if full && !evaluate_only {
        let b = counts.read_bytes()?;
        let word = |k: usize| {
            b.get(4 * k..4 * k + 4)
                .and_then(|w| <[u8; 4]>::try_from(w).ok())
                .map(u32::from_le_bytes)
        };
        (word(0), word(1))
    } else {
        (None, None)
    };
    Ok(AttributeTextures {
        tau,
        sigma,
        attr,
        d,
        cells: None,
        full,
        with_d,
        gpu_ms,
        split_ms,
        nonempty_scr_regions,
        max_code: max_code.map(|c| c.min(255) as u8),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Slabs cover every workgroup layer once, in order, each within the
    /// voxel budget unless it is a single layer; a budget beyond u32 does
    /// not wrap.
    #[test]
    fn slabs_cover_the_layers_within_budget() {
        for (dims, budget) in [
            ([13, 13, 13], 13 * 13 * 4),
            ([64, 64, 64], 1 << 20),
            ([64, 64, 64], 1),
            ([512, 512, 300], SLAB_VOXELS),
            ([64, 64, 64], u64::MAX),
        ] {
            let groups = dims.map(|n: u32| n.div_ceil(ATTR_GROUP));
            let s = slabs(dims, groups, budget);
            let mut next = 0;
            for &(z0, n) in &s {
                assert_eq!(z0, next, "{dims:?} {budget}");
                assert!(n >= 1);
                let voxels = u64::from(dims[0]) * u64::from(dims[1]) * u64::from(n * ATTR_GROUP);
                assert!(n == 1 || voxels <= budget, "{dims:?} {budget}: {n} layers");
                next = z0 + n;
            }
            assert_eq!(next, groups[2]);
        }
        assert_eq!(slabs([64, 64, 64], [16, 16, 16], u64::MAX), vec![(0, 16)]);
    }
}
