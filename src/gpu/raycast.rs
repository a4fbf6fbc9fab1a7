//! The ray-casting passes on the GPU: `raycast.comp` (constant-step R(SC) and
//! (SC)R) and `adaptive.comp` (the proposed method), one invocation per pixel.
//!
//! The image is dispatched in tiles of at most `TILE` x `TILE` pixels, one
//! submission each, so that no single dispatch runs long enough to trip a
//! desktop driver's watchdog; the tile origin travels in `Params::tile`.
//! Each tile is a one-dimensional dispatch of pixel blocks taken in a
//! golden-ratio stride order ([`block_stride`]), so that drivers which give
//! each thread a contiguous run of workgroups (llvmpipe) share a tile's work
//! evenly. Output texels are (intensity, samples, (SC)R samples, segments).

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

/// The stride by which workgroup g of a tile's one-dimensional dispatch takes
/// pixel block (g * stride) mod `blocks` (see `invocation_pixel` in
/// shaders/include/camera.glsl): the integer nearest `blocks` / phi (phi the
/// golden ratio) that is coprime to `blocks`, so the map is a permutation and
/// any run of consecutive workgroups is spread evenly over the tile (the
/// Fibonacci-hashing property of the golden ratio, Knuth TAOCP 6.4).
pub fn block_stride(blocks: u32) -> u32 {
    if blocks <= 2 {
        return 1;
    }
    let gcd = |mut a: u32, mut b: u32| {
        while b != 0 {
            (a, b) = (b, a % b);
        }
        a
    };
    let start = (f64::from(blocks) * 0.618_033_988_749_895).round() as u32;
    (start..blocks)
        .chain(1..start)
        .find(|&k| gcd(k, blocks) == 1)
        .unwrap_or(1)
}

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
            let blocks_x = TILE.min(w - x0).div_ceil(RAYCAST_GROUP);
            let blocks = blocks_x * TILE.min(h - y0).div_ceil(RAYCAST_GROUP);
            let mut p = *base;
            p.tile = [x0, y0, block_stride(blocks), blocks_x];
            params.write_bytes(0, bytemuck::bytes_of(&p))?;
            let groups = [blocks, 1, 1];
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Every tile size gives a permutation of its blocks (each block drawn
    /// once), and the first half of the workgroups, which llvmpipe's thread
    /// pool hands to one of two threads, covers each half of the tile's rows
    /// about equally: within 10 % of half of them, where the row-major order
    /// gives all of the top half to one thread and none of the bottom.
    #[test]
    fn block_stride_permutes_and_spreads_runs() {
        let max_blocks = (TILE / RAYCAST_GROUP).pow(2);
        for blocks in 1..=max_blocks {
            let k = block_stride(blocks);
            let mut seen = vec![false; blocks as usize];
            for g in 0..blocks {
                let b = (g * k) % blocks;
                assert!(
                    !seen[b as usize],
                    "{blocks} blocks, stride {k}: block {b} twice"
                );
                seen[b as usize] = true;
            }
        }
        let side = TILE / RAYCAST_GROUP;
        let blocks = side * side;
        let k = block_stride(blocks);
        let top = (0..blocks / 2)
            .filter(|g| (g * k) % blocks / side < side / 2)
            .count() as f64;
        let half = f64::from(blocks / 4);
        assert!(
            (top - half).abs() <= 0.1 * half,
            "{top} of the first half in the top rows"
        );
    }
}
