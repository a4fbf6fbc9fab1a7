//! The ray-casting passes on the GPU: `raycast.comp` (constant-step R(SC) and
//! (SC)R) and `adaptive.comp` (the proposed method), one invocation per pixel.
//!
//! The image is dispatched in tiles of at most `TILE` x `TILE` pixels, one
//! submission each, so that no single dispatch runs long enough to trip a
//! desktop driver's watchdog; the tile origin travels in `Params::tile`.
//! Output texels are (intensity, samples, (SC)R samples, segments).

use std::sync::Arc;

use ash::vk;

use crate::gpu::buffer::Buffer;
use crate::gpu::context::Context;
use crate::gpu::error::GpuResult;
use crate::gpu::image::{download_image, record_fresh_for_storage, Image};
use crate::gpu::pipeline::{BindingKind, ComputePipeline};
use crate::gpu::timer::{add_ms, TimestampQueries};
use crate::layout::RAYCAST_GROUP;
use crate::params::Params;

/// Largest tile edge, pixels.
pub const TILE: u32 = 128;

/// Binding layout shared by `raycast.comp` and `adaptive.comp` (the
/// adaptive shader adds binding 5).
pub const BINDINGS: &[BindingKind] = &[
    BindingKind::UniformBuffer, // 0 params
    BindingKind::SampledImage,  // 1 volume tiles
    BindingKind::SampledImage,  // 2 voxel tau
    BindingKind::SampledImage,  // 3 voxel sigma
    BindingKind::StorageImage,  // 4 output
    BindingKind::SampledImage,  // 5 attributes (adaptive only)
];

/// What one ray-casting run returns.
pub struct RaycastOutput {
    /// RGBA32F texels, row-major.
    pub texels: Vec<[f32; 4]>,
    /// Sum of the tiles' GPU times.
    pub gpu_ms: Option<f64>,
}

/// Renders all tiles into `output` (RGBA32F, GENERAL layout after the call)
/// and reads it back. `params` is rewritten per tile from `base`.
pub fn run(
    ctx: &Arc<Context>,
    pipeline: &ComputePipeline,
    params: &Buffer,
    base: &Params,
    output: &Image,
) -> GpuResult<RaycastOutput> {
    let [w, h, _] = output.extent();
    pipeline.bind_buffer(0, params);
    pipeline.bind_storage_image(4, output);
    let timer = TimestampQueries::new(ctx, "ray casting timestamps", 2)?;
    let mut total_ms = Some(0.0);
    let mut first = true;
    for y0 in (0..h).step_by(TILE as usize) {
        for x0 in (0..w).step_by(TILE as usize) {
            let mut p = *base;
            p.tile = [x0, y0, 0, 0];
            params.write_bytes(0, bytemuck::bytes_of(&p))?;
            let groups = [
                TILE.min(w - x0).div_ceil(RAYCAST_GROUP),
                TILE.min(h - y0).div_ceil(RAYCAST_GROUP),
                1,
            ];
            ctx.check_workgroups(groups)?;
            let is_first = first;
            ctx.run_commands("ray casting", |cmd| {
                timer.record_reset(cmd);
                if is_first {
                    record_fresh_for_storage(ctx, cmd, output);
                }
                timer.record_write(cmd, 0, vk::PipelineStageFlags::TOP_OF_PIPE);
                pipeline.record_dispatch(cmd, groups);
                timer.record_write(cmd, 1, vk::PipelineStageFlags::BOTTOM_OF_PIPE);
                Ok(())
            })?;
            first = false;
            total_ms = add_ms(total_ms, timer.elapsed_ms(0, 1)?);
        }
    }
    let bytes = download_image(ctx, output, vk::ImageLayout::GENERAL)?;
    let texels = bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&bytes);
    Ok(RaycastOutput {
        texels,
        gpu_ms: total_ms,
    })
}
