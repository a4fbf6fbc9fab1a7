//! The ray-casting passes on the GPU: `raycast.comp` (constant-step R(SC) and
//! (SC)R) and `adaptive.comp` (the proposed method), one invocation per pixel.
//!
//! The image is dispatched in square tiles, one submission each, sized by
//! [`tile_edge`] so that no dispatch can take more than [`TILE_SAMPLES`]
//! samples (a bound on the work, not a guess; only a smallest tile,
//! `MIN_TILE`, can exceed it, when single rays are that heavy): no single dispatch runs long
//! enough to trip a desktop driver's watchdog or the fence timeout, and light
//! renders are one dispatch. A CPU device (llvmpipe) has no watchdog and
//! pays for every dispatch (a fixed several ms, and a tail in which its
//! threads wait for the slowest workgroups), so its budget is
//! [`TILE_SAMPLES_CPU`] (docs/performance.md, on sizing tiles by their
//! work). The tile origin travels in `Params::dispatch.tile_origin`.
//! Each tile is a one-dimensional dispatch of pixel blocks taken in a
//! golden-ratio stride order ([`block_stride`]), so that drivers which give
//! each thread a contiguous run of workgroups (llvmpipe) share a tile's work
//! evenly. Output texels are (intensity, samples, (SC)R samples, segments).
//! A refined render's second pass (`estimate::refine_list`) instead
//! dispatches its pixel list (binding 10, `Coverage::list`) in runs of at
//! most a tile's pixels, writing those pixels of the same images and
//! keeping the rest.

use std::sync::Arc;

use ash::vk;

use crate::attributes::decode_d;
use crate::gpu::vulkan::barrier::{record_fresh_for_storage, record_kept_for_storage};
use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::GpuResult;
use crate::gpu::vulkan::image::Image;
use crate::gpu::vulkan::pipeline::{BindingKind, ComputePipeline};
use crate::gpu::vulkan::timer::{add_ms, TimestampQueries};
use crate::gpu::vulkan::upload::download_image;
use crate::grid::Grid;
use crate::layout::{ATTR_D_SATURATED, MAX_RAY_SAMPLES, MAX_SEGMENT_SUBINTERVALS, RAYCAST_GROUP};
use crate::params::{Method, Params, RenderOptions};
use crate::subdivision::rrl_table;

/// Largest tile edge, pixels.
pub const MAX_TILE: u32 = 1024;

/// Smallest tile edge, pixels: 16 workgroups, so a dispatch still spreads
/// over a CPU device's threads (a one-workgroup dispatch runs on one core).
pub const MIN_TILE: u32 = 4 * RAYCAST_GROUP;

/// Most samples one tile's dispatch may take in the worst case on a GPU:
/// 2^27, about 0.1 s on a desktop GPU (1e9 samples/s and up); inside the
/// 60 s fence timeout and a 2 s display watchdog. (The bound is a worst
/// case: typical rays are much shorter than the volume's diagonal.)
pub const TILE_SAMPLES: f64 = 134_217_728.0;

/// Most samples one tile's dispatch may take in the worst case on a CPU
/// device: 2^32, about 3 minutes of R(SC) on llvmpipe with 2 cores (2.5e7
/// samples/s), inside the CPU devices' 600 s fence timeout
/// (`gpu::vulkan::submit`). A CPU implementation has no display watchdog, and each
/// dispatch costs llvmpipe a fixed several milliseconds and a tail in which
/// its threads wait for the dispatch's slowest workgroups, so it is given
/// the largest tiles the timeout allows (docs/performance.md, on sizing
/// tiles by their work).
pub const TILE_SAMPLES_CPU: f64 = 4_294_967_296.0;

/// Steps below which constant-step (SC)R takes its samples in runs per
/// voxel cell (`RAYCAST_RUNS=1`, reading a cell once per run) rather than
/// reading the cell at every sample. A cell's chord is 2/3 voxel on average,
/// so a run holds about 2 / (3 step) samples: 1.3 at step 0.5, 0.7 at step 1,
/// where the run loop's own overhead outweighs the reads it saves
/// (docs/performance.md). R(SC), whose cell read is 16 fetches, and the
/// adaptive caster take runs at every step.
pub const RUN_STEP: f64 = 0.5;

/// Whether the constant-step caster takes runs for `opts` (see [`RUN_STEP`]).
pub fn takes_runs(opts: &RenderOptions) -> bool {
    opts.method != Method::Scr || opts.step < RUN_STEP
}

/// An upper bound on the midpoint samples of any one ray of `opts` through
/// `grid` (rays are clipped to the volume box, whose diagonal `diag` in
/// ray-length units is the longest chord):
/// - constant step h: ceil(diag / h), capped at `MAX_RAY_SAMPLES`;
/// - adaptive, the paper's mode: a ray crosses at most nx + ny + nz
///   regions, and with the largest level L present (the RRL of the largest
///   attribute byte, `max_code`, from the attribute pass; the top level
///   2^n - 1 if unknown) and segments of at most the cell diagonal t_max,
///   sum ceil(sqrt(t_s^3 2^L)) <= sqrt(2^L t_max) sum t_s + segments
///   (Eq. 12);
/// - adaptive, the per-pixel mode: the allocation scale never falls below
///   its value at the ray's start, c = sqrt(24 E_q / W) with W <= diag
///   D^(1/3) (see `subdivision::pixel_subintervals`), so with the largest D
///   present, sum ceil(t_s (T D)^(1/3) / c) <= diag sqrt(D diag / (24
///   E_q)) + segments;
///
/// each segment capped at `MAX_SEGMENT_SUBINTERVALS`.
/// The most samples a ray of the projections' pixel budget takes, where
/// no region's second-derivative bound exceeds `m2_max` (raw units of a
/// volume of `scale` gray levels per raw value): the chord's two ends, one
/// per region in the first walk, and in the second the budget's
/// subintervals over the whole diagonal plus one per region.
pub fn worst_projection_samples(grid: &Grid, opts: &RenderOptions, m2_max: f64, scale: f64) -> f64 {
    let diag = (grid.dims_f() * grid.ratio()).length();
    let segments = grid.dims.iter().map(|&d| f64::from(d)).sum::<f64>() + 1.0;
    let e_raw = opts.pixel_error.unwrap_or(1.0) / scale;
    let k = crate::blend::error_constant(opts.blend);
    let per_length = (m2_max / (k * e_raw)).sqrt();
    let cap = segments * f64::from(MAX_SEGMENT_SUBINTERVALS);
    (2.0 + 2.0 * segments + diag * per_length).min(cap + segments + 2.0)
}

pub fn worst_samples_per_ray(grid: &Grid, opts: &RenderOptions, max_code: Option<u8>) -> f64 {
    let diag = (grid.dims_f() * grid.ratio()).length();
    match opts.method {
        Method::Rsc | Method::Scr => (diag / opts.step)
            .ceil()
            .clamp(1.0, f64::from(MAX_RAY_SAMPLES)),
        Method::Adaptive => {
            let segments = grid.dims.iter().map(|&d| f64::from(d)).sum::<f64>() + 1.0;
            let cap = segments * f64::from(MAX_SEGMENT_SUBINTERVALS);
            let code = max_code.unwrap_or(ATTR_D_SATURATED as u8);
            let bound = match opts.pixel_error {
                None => {
                    let top_level = (1u32 << opts.bits.min(7)) - 1;
                    let level = rrl_table(opts.eb, opts.bits)[code as usize];
                    let top = 2f64.powi(u32::from(level).min(top_level) as i32);
                    let t_max = grid.ratio().length();
                    (top * t_max).sqrt() * diag + segments
                }
                Some(e_q) => {
                    if u32::from(code) == ATTR_D_SATURATED || e_q.is_nan() || e_q <= 0.0 {
                        cap
                    } else {
                        diag * (decode_d(code) * diag / (24.0 * e_q)).sqrt() + segments
                    }
                }
            };
            bound.min(cap)
        }
    }
}

/// The worst-case samples one ray-casting dispatch may take on a device:
/// `TILE_SAMPLES_CPU` on a CPU device (no display watchdog), else
/// `TILE_SAMPLES`.
pub fn tile_budget(cpu_device: bool) -> f64 {
    if cpu_device {
        TILE_SAMPLES_CPU
    } else {
        TILE_SAMPLES
    }
}

/// The edge of the square tiles for rays of at most `per_ray` samples: the
/// largest multiple of `RAYCAST_GROUP` whose square takes at most `budget`
/// samples ([`tile_budget`]), within `MIN_TILE ..= MAX_TILE`.
pub fn tile_edge(per_ray: f64, budget: f64) -> u32 {
    let edge = (budget / per_ray.max(1.0)).sqrt();
    let blocks = (edge / f64::from(RAYCAST_GROUP)).floor() as u32;
    (blocks * RAYCAST_GROUP).clamp(MIN_TILE, MAX_TILE)
}

/// Binding layout shared by `raycast.comp` and `adaptive.comp` (the
/// adaptive shader adds bindings 5 and 6).
pub const BINDINGS: &[BindingKind] = &[
    BindingKind::UniformBuffer, // 0 params
    BindingKind::SampledImage,  // 1 volume tiles
    BindingKind::SampledImage,  // 2 voxel tau
    BindingKind::SampledImage,  // 3 voxel sigma
    BindingKind::StorageImage,  // 4 output
    BindingKind::SampledImage,  // 5 attributes (adaptive only)
    BindingKind::StorageImage,  // 6 per-pixel error bound (adaptive only)
    BindingKind::StorageImage,  // 7 transmittance, depth, brick entry (RGBA32F)
    BindingKind::StorageImage,  // 8 budget and weight of a bricked per-pixel render (adaptive only)
    BindingKind::StorageImage,  // 9 green and blue intensity (RG32F; a colour table's casters only)
    BindingKind::StorageBuffer, // 10 a refinement round's pixel list (adaptive only)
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
    /// The error image, row-major, if one was bound: (a priori bound, a
    /// posteriori estimate).
    pub errors: Option<Vec<[f32; 2]>>,
    /// A colour table's green and blue intensity, row-major, if bound (red
    /// is the texels' intensity).
    pub green_blue: Option<Vec<[f32; 2]>>,
    /// Per pixel (transmittance, depth, brick entry; the last two in
    /// ray-length units, >= 1e38 for none), row-major.
    pub aux: Vec<[f32; 4]>,
    /// Sum of the tiles' GPU times.
    pub gpu_ms: Option<f64>,
}

/// How [`run`] covers the image.
#[derive(Clone, Copy, Debug)]
pub struct Coverage {
    /// Tile edge (see [`tile_edge`]).
    pub tile: u32,
    /// `output` and `aux` keep what the previous call left there (a
    /// bricked render's bricks continue it; see `layout::BRICK_CARRY`).
    pub carry: bool,
    /// Only the tiles over these pixels `[x0, y0, x1, y1)`, the rest kept
    /// (with `carry`).
    pub rect: Option<[u32; 4]>,
    /// Read the images back (a bricked render's last brick only).
    pub readback: bool,
    /// Instead of tiles, the first this many pixels of the pixel list
    /// bound at binding 10 (a refinement round; the images keep the
    /// other pixels, as with `carry`).
    pub list: Option<u32>,
}

/// Renders all tiles (of edge `tile`, see [`tile_edge`]) into `output`
/// (RGBA32F), `aux` (RGBA32F: transmittance, depth, brick entry), `error` (R32F, the
/// adaptive caster's error bounds, if given) and `green_blue` (RG32F, a
/// colour table's casters'), GENERAL layout after the call, and reads them
/// back. `params` is rewritten per tile from `base`.
/// `coverage` says which tiles, and whether the images continue.
#[allow(clippy::too_many_arguments)]
pub fn run(
    ctx: &Arc<Context>,
    pipeline: &ComputePipeline,
    params: &Buffer,
    base: &Params,
    output: &Image,
    aux: &Image,
    error: Option<(&Image, &Image)>,
    green_blue: Option<&Image>,
    coverage: Coverage,
) -> GpuResult<RaycastOutput> {
    let Coverage {
        tile,
        carry,
        rect,
        readback,
        list,
    } = coverage;
    let carry = carry || list.is_some();
    let [w, h, _] = output.extent();
    pipeline.bind_buffer(0, params);
    pipeline.bind_storage_image(4, output);
    pipeline.bind_storage_image(7, aux);
    if let Some((e, b)) = error {
        pipeline.bind_storage_image(6, e);
        pipeline.bind_storage_image(8, b);
    }
    if let Some(c) = green_blue {
        pipeline.bind_storage_image(9, c);
    }
    let timer = TimestampQueries::new(ctx, "ray casting timestamps", 2)?;
    let mut total_ms = Some(0.0);
    let mut first = true;
    // Whole workgroups per tile: a tile's last workgroup column must not
    // reach into the next tile (with `carry`, a pixel done twice would
    // composite twice).
    let tile = tile.clamp(MIN_TILE, MAX_TILE) / RAYCAST_GROUP * RAYCAST_GROUP;
    let [rx0, ry0, rx1, ry1] = rect.unwrap_or([0, 0, w, h]);
    let (rx1, ry1) = (rx1.min(w), ry1.min(h));
    // The dispatches: the tiles over the rectangle, or runs of the pixel
    // list of at most a tile's pixels each.
    let mut dispatches = Vec::new();
    match list {
        Some(len) => {
            let per = tile * tile;
            for start in (0..len).step_by(per as usize) {
                let mut p = *base;
                p.dispatch.pixel_list_start = start;
                p.dispatch.pixel_list_len = len;
                let groups = per.min(len - start).div_ceil(RAYCAST_GROUP * RAYCAST_GROUP);
                dispatches.push((p, groups));
            }
        }
        None => {
            for y0 in (ry0..ry1).step_by(tile as usize) {
                for x0 in (rx0..rx1).step_by(tile as usize) {
                    let blocks_x = tile.min(rx1 - x0).div_ceil(RAYCAST_GROUP);
                    let blocks = blocks_x * tile.min(ry1 - y0).div_ceil(RAYCAST_GROUP);
                    let mut p = *base;
                    p.dispatch.tile_origin = [x0, y0];
                    p.dispatch.block_stride = block_stride(blocks);
                    p.dispatch.tile_blocks_x = blocks_x;
                    dispatches.push((p, blocks));
                }
            }
        }
    }
    for (p, blocks) in dispatches {
        params.write_bytes(0, bytemuck::bytes_of(&p))?;
        let groups = [blocks, 1, 1];
        ctx.check_workgroups(groups)?;
        let is_first = first;
        ctx.run_commands("ray casting", |cmd| {
            timer.record_reset(cmd);
            if is_first && carry {
                record_kept_for_storage(ctx, cmd, output);
                record_kept_for_storage(ctx, cmd, aux);
                if let Some((e, b)) = error {
                    record_kept_for_storage(ctx, cmd, e);
                    record_kept_for_storage(ctx, cmd, b);
                }
                if let Some(c) = green_blue {
                    record_kept_for_storage(ctx, cmd, c);
                }
            } else if is_first {
                record_fresh_for_storage(ctx, cmd, output);
                record_fresh_for_storage(ctx, cmd, aux);
                if let Some((e, b)) = error {
                    record_fresh_for_storage(ctx, cmd, e);
                    record_fresh_for_storage(ctx, cmd, b);
                }
                if let Some(c) = green_blue {
                    record_fresh_for_storage(ctx, cmd, c);
                }
            }
            timer.record_write(cmd, 0, vk::PipelineStageFlags::TOP_OF_PIPE);
            pipeline.record_dispatch(cmd, groups);
            timer.record_write(cmd, 1, vk::PipelineStageFlags::BOTTOM_OF_PIPE);
            Ok(())
        })?;
        first = false;
        total_ms = add_ms(total_ms, timer.elapsed_ms(0, 1)?);
    }
    if first && !carry {
        // No tile ran (an empty rectangle): the images are still fresh.
        return Err(crate::gpu::GpuError::Usage(String::from(
            "a ray-casting run without carry must cover some pixels",
        )));
    }
    if !readback {
        return Ok(RaycastOutput {
            texels: Vec::new(),
            errors: None,
            green_blue: None,
            aux: Vec::new(),
            gpu_ms: total_ms,
        });
    }
    let bytes = download_image(ctx, output, vk::ImageLayout::GENERAL)?;
    let texels = bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&bytes);
    let aux = bytemuck::pod_collect_to_vec::<u8, [f32; 4]>(&download_image(
        ctx,
        aux,
        vk::ImageLayout::GENERAL,
    )?);
    let errors = match error {
        Some((e, _)) => Some(bytemuck::pod_collect_to_vec::<u8, [f32; 2]>(
            &download_image(ctx, e, vk::ImageLayout::GENERAL)?,
        )),
        None => None,
    };
    let green_blue = match green_blue {
        Some(c) => Some(bytemuck::pod_collect_to_vec::<u8, [f32; 2]>(
            &download_image(ctx, c, vk::ImageLayout::GENERAL)?,
        )),
        None => None,
    };
    Ok(RaycastOutput {
        texels,
        errors,
        green_blue,
        aux,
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
        let max_blocks = (MAX_TILE / RAYCAST_GROUP).pow(2);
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
        for side in [8, 16, 32, 64, MAX_TILE / RAYCAST_GROUP] {
            let blocks = side * side;
            let k = block_stride(blocks);
            let top = (0..blocks / 2)
                .filter(|g| (g * k) % blocks / side < side / 2)
                .count() as f64;
            let half = f64::from(blocks / 4);
            assert!(
                (top - half).abs() <= 0.1 * half,
                "{side}^2 blocks: {top} of the first half in the top rows"
            );
        }
    }

    /// The tile bound holds: a tile of the chosen edge times the worst case
    /// per ray stays within TILE_SAMPLES unless the edge is already the
    /// smallest; and the worst case per ray is a bound, checked against the
    /// exact count of Eq. (12) subintervals summed over the regions of the
    /// volume's diagonal ray at the top level (the longest chord, cut into
    /// the regions an exact walk gives).
    #[test]
    fn tiles_bound_the_work_per_dispatch() {
        assert_eq!(tile_budget(false), TILE_SAMPLES);
        assert_eq!(tile_budget(true), TILE_SAMPLES_CPU);
        for (cpu, budget) in [(false, TILE_SAMPLES), (true, TILE_SAMPLES_CPU)] {
            for per_ray in [1.0, 55.0, 554.0, 5540.0, 1e5, 1e7, 1e9] {
                let e = tile_edge(per_ray, budget);
                assert_eq!(e % RAYCAST_GROUP, 0);
                assert!(
                    e == MIN_TILE || f64::from(e * e) * per_ray <= budget,
                    "edge {e} for {per_ray} (cpu {cpu})"
                );
                assert!(
                    e == MAX_TILE || f64::from((e + RAYCAST_GROUP).pow(2)) * per_ray > budget,
                    "edge {e} for {per_ray} (cpu {cpu}) is not the largest"
                );
            }
        }
        // A CPU device's tiles are never smaller than a GPU's.
        for per_ray in [1.0, 3e4, 1e6] {
            assert!(
                tile_edge(per_ray, tile_budget(true)) >= tile_edge(per_ray, tile_budget(false))
            );
        }
        let grid = Grid::new([13, 7, 5], [1.0, 1.0, 2.0]);
        // Corner-to-corner ray through the integration box [-1/2, n - 1/2].
        let lo = glam::DVec3::splat(-0.5);
        let hi = grid.dims_f() - 0.5;
        let len = ((hi - lo) * grid.ratio()).length();
        let dir = (hi - lo) / len;
        // Exact Eq. (12) subintervals along it at RRL `level` everywhere.
        let exact = |level: u32| {
            let mut n = 0.0;
            crate::grid::walk(lo, dir, grid.dims, 0.0, len, |_, t0, t1| {
                let ts: f64 = t1 - t0;
                let k = (ts.powi(3) * 2f64.powi(level as i32)).sqrt().ceil();
                n += k.min(f64::from(MAX_SEGMENT_SUBINTERVALS));
            });
            n
        };
        for bits in 1..=7u32 {
            let opts = RenderOptions {
                method: Method::Adaptive,
                bits,
                ..RenderOptions::default()
            };
            let bound = worst_samples_per_ray(&grid, &opts, None);
            let level = (1u32 << bits) - 1;
            assert!(
                exact(level) <= bound,
                "bits {bits}: {} > bound {bound}",
                exact(level)
            );
            // Knowing the largest attribute byte present tightens the bound,
            // which still holds at its level.
            let table = rrl_table(opts.eb, bits);
            for code in (0..=255u8).step_by(3).chain([255]) {
                let max = u32::from(table[code as usize]);
                let b = worst_samples_per_ray(&grid, &opts, Some(code));
                assert!(b <= bound);
                assert!(
                    exact(max) <= b,
                    "bits {bits}, byte {code} (RRL {max}): {} > {b}",
                    exact(max)
                );
            }
        }
        // The per-pixel mode, at the worst transmittance (1) along the
        // whole chord with every segment at the largest D present.
        for e in [0.25, 1.0, 4.0] {
            let opts = RenderOptions {
                method: Method::Adaptive,
                pixel_error: Some(e),
                ..RenderOptions::default()
            };
            use crate::subdivision::{
                allocation_scale, allocation_weight, pixel_subintervals, segment_error,
            };
            for code in [2u8, 60, 120, 180, 230] {
                let mut budget = e;
                let mut weight = 0.0;
                crate::grid::walk(lo, dir, grid.dims, 0.0, len, |_, t0, t1| {
                    weight += allocation_weight(t1 - t0, 1.0, code);
                });
                let mut n = 0.0;
                crate::grid::walk(lo, dir, grid.dims, 0.0, len, |_, t0, t1| {
                    let w = allocation_weight(t1 - t0, 1.0, code);
                    let c = allocation_scale(budget, weight, w);
                    let k = pixel_subintervals(t1 - t0, 1.0, code, c);
                    budget -= segment_error(t1 - t0, k, 1.0, decode_d(code));
                    weight -= w;
                    n += f64::from(k);
                });
                let b = worst_samples_per_ray(&grid, &opts, Some(code));
                assert!(n <= b, "E {e}, byte {code}: {n} > {b}");
            }
        }
        let step = RenderOptions {
            method: Method::Rsc,
            step: 0.01,
            ..RenderOptions::default()
        };
        let chord = (grid.dims_f() * grid.ratio()).length();
        assert!(worst_samples_per_ray(&grid, &step, None) >= chord / 0.01);
    }
}
