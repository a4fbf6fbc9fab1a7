//! The (SC)R cell gather on the GPU: `shaders/scr_cells.comp`, one dispatch
//! over the voxels turning the attribute pass's R8 tau/sigma textures into
//! the cell-gathered RGBA32_UINT image the constant-step (SC)R ray caster
//! reads (layout and rationale in `cpu::scr_cells`). Made on first use and
//! kept with the attribute textures it was made from.

use std::sync::Arc;

use ash::vk;

use crate::gpu::vulkan::barrier::{record_fresh_for_storage, record_image_barrier};
use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::GpuResult;
use crate::gpu::vulkan::image::Image;
use crate::gpu::vulkan::pipeline::{BindingKind, ComputePipeline};
use crate::gpu::vulkan::timer::{add_ms, TimestampQueries};
use crate::layout::ATTR_GROUP;
use crate::params::Params;

/// Binding layout of `scr_cells.comp`.
pub const BINDINGS: &[BindingKind] = &[
    BindingKind::UniformBuffer, // 0 params
    BindingKind::SampledImage,  // 1 voxel tau (R8)
    BindingKind::SampledImage,  // 2 voxel sigma (R8)
    BindingKind::StorageImage,  // 3 cells out
];

/// Bytes per voxel of the gathered image.
pub const CELL_BYTES: u64 = 16;

/// Runs the gather over `dims` voxels from the R8 `tau` and `sigma`
/// (SHADER_READ_ONLY_OPTIMAL); returns the cells (left in
/// SHADER_READ_ONLY_OPTIMAL) and the GPU time. `params` is rewritten per
/// slab of at most `slab_voxels` voxels from `base`.
#[allow(clippy::too_many_arguments)]
pub fn run(
    ctx: &Arc<Context>,
    pipeline: &ComputePipeline,
    params: &Buffer,
    base: &Params,
    tau: &Image,
    sigma: &Image,
    dims: [u32; 3],
    slab_voxels: u64,
) -> GpuResult<(Image, Option<f64>)> {
    let voxels: u64 = dims.iter().map(|&d| u64::from(d)).product();
    ctx.check_memory(
        &format!(
            "(SC)R cell-gathered tau/sigma for {}x{}x{} ({CELL_BYTES} B/voxel; \
             RenderOptions::scr_cells = false, or --scr-plain, reads the plain textures)",
            dims[0], dims[1], dims[2]
        ),
        voxels * CELL_BYTES,
    )?;
    let cells = Image::new_3d(
        ctx,
        "(SC)R cells",
        dims,
        vk::Format::R32G32B32A32_UINT,
        vk::ImageUsageFlags::STORAGE
            | vk::ImageUsageFlags::SAMPLED
            | vk::ImageUsageFlags::TRANSFER_SRC,
    )?;
    pipeline.bind_buffer(0, params);
    pipeline.bind_sampled_image(1, tau);
    pipeline.bind_sampled_image(2, sigma);
    pipeline.bind_storage_image(3, &cells);
    let groups = dims.map(|n| n.div_ceil(ATTR_GROUP));
    ctx.check_workgroups(groups)?;
    // One submission per slab, as the attribute pass.
    let slabs = crate::gpu::passes::attributes::slabs(dims, groups, slab_voxels);
    let timer = TimestampQueries::new(ctx, "(SC)R cell gather timestamps", 2)?;
    let mut total = Some(0.0);
    for (k, &(z0, n)) in slabs.iter().enumerate() {
        let p = crate::gpu::passes::attributes::slab_params(base, z0);
        params.write_bytes(0, bytemuck::bytes_of(&p))?;
        ctx.run_commands("(SC)R cell gather", |cmd| {
            timer.record_reset(cmd);
            if k == 0 {
                record_fresh_for_storage(ctx, cmd, &cells);
            }
            // (Slabs write disjoint texels and read only tau/sigma: no
            // barrier between them; each submission waits on its fence.)
            timer.record_write(cmd, 0, vk::PipelineStageFlags::TOP_OF_PIPE);
            pipeline.record_dispatch(cmd, [groups[0], groups[1], n]);
            timer.record_write(cmd, 1, vk::PipelineStageFlags::BOTTOM_OF_PIPE);
            if k + 1 == slabs.len() {
                // gather writes -> ray-caster sampled reads (RAW) and read-only layout
                record_image_barrier(
                    ctx,
                    cmd,
                    &cells,
                    vk::ImageLayout::GENERAL,
                    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                    (
                        vk::PipelineStageFlags::COMPUTE_SHADER,
                        vk::AccessFlags::SHADER_WRITE,
                    ),
                    (
                        vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
                        vk::AccessFlags::SHADER_READ | vk::AccessFlags::TRANSFER_READ,
                    ),
                );
            }
            Ok(())
        })?;
        total = add_ms(total, timer.elapsed_ms(0, 1)?);
    }
    Ok((cells, total))
}
