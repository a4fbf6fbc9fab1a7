//! Bricked rendering on one device: a volume larger than the device's
//! memory budget or `maxImageDimension3D` is cut into a grid of bricks
//! (`brick::grid`), and each brick's voxel box (the brick with
//! `layout::GHOST` ghost layers) is uploaded, attribute-passed and
//! ray-cast in turn, the device holding one at a time.
//!
//! Why the image is the whole render's:
//! - Every pass indexes the volume, not the brick (`Params::volume.vox_lo`
//!   subtracts on each texel fetch), so a brick's regions see exactly the
//!   voxels, tau/sigma, D(c) and attribute bytes of the whole-volume pass
//!   (the ghost layers hold everything they read): the attribute bytes of a
//!   brick's regions are the whole pass's, bit for bit.
//! - The casters keep the whole chord: constant-step samples stay anchored
//!   to the ray's entry into the volume (a brick takes those whose midpoint
//!   lies in it), and the adaptive walk crosses the same regions with the
//!   same ray parameters (a brick integrates its own).
//! - Bricks go in a visibility order valid for every pixel at once
//!   (`brick::view_order`), and each continues the accumulation the output
//!   images hold (`layout::BRICK_CARRY`; the images start cleared to
//!   intensity 0, transmittance 1, no depth): intensity, transmittance,
//!   counters and depth carry from brick to brick, so every pixel composites
//!   its samples front to back in the whole render's order and arithmetic,
//!   and early ray termination stops where it would.
//! - A brick's pass covers only the tiles over its screen rectangle
//!   (`brick::screen_rect`); the adaptive walk starts where a ray enters
//!   the brick and ends where it leaves.
//!
//! The per-pixel mode takes two sweeps: the first sums each ray's
//! allocation weight brick by brick (`layout::BRICK_WEIGHT`; the whole
//! render's `weight_ahead`, in the ray's order), the second renders,
//! carrying the budget and weight left and the error bound with the rest
//! of the accumulation. Each brick's attribute pass runs in both.
//!
//! The host holds the whole volume (`GpuRenderer::host`, shared with the
//! scene, not copied) and crops one brick's box at a time (`Volume::crop`),
//! so host memory is the volume plus one brick; a streamed volume
//! (`source`) is read from its file one brick's box at a time, so host
//! memory is one brick, within the host budget the plan keeps to.
//! A bricked render reruns each brick's attribute pass (the budget that
//! forced bricks cannot hold all of their attributes).

use super::*;
use crate::brick::{self, Brick};
use crate::gpu::vulkan::timer::add_ms;
use crate::gpu::vulkan::upload::clear_images;
use crate::layout::GHOST;

/// Bytes of the tiled volume image of a box of `dims` voxels at `bits`
/// (`Volume::gpu_tile_extent`).
pub(crate) fn tile_bytes(dims: [u32; 3], bits: u8) -> u64 {
    crate::volume::tile_extent(dims, bits)
        .iter()
        .map(|&e| u64::from(e))
        .product::<u64>()
        * u64::from(crate::layout::VOLUME_TILE_BYTES)
}

/// Output images of a render of `width` x `height`: the RGBA32F intensity
/// and counters, the R32F error bounds, the RGBA32F transmittance, depth
/// and entry, and the RG32F budget and weight.
fn output_bytes(width: u32, height: u32) -> u64 {
    u64::from(width) * u64::from(height) * (16 + 4 + 16 + 8)
}

/// What a render with `opts` allocates for its output: the images unless
/// they exist at its size, and the readback staging of one of them.
pub(super) fn outputs_needed(r: &GpuRenderer, opts: &RenderOptions) -> u64 {
    let pixels = u64::from(opts.width) * u64::from(opts.height);
    let held = Output::at_size(&r.output, opts.width, opts.height);
    let mut images = if held.is_some() {
        0
    } else {
        output_bytes(opts.width, opts.height)
    };
    if r.colour && held.is_none_or(|o| o.green_blue.is_none()) {
        // A colour table's green and blue intensity (RG32F).
        images += 8 * pixels;
    }
    images + u64::from(opts.width) * u64::from(opts.height) * 16
}

/// The largest voxel box of `bricks` per axis: the one texture extent all
/// of them use (the plan's memory estimate is of this box already). With
/// a texture size per brick, the attribute passes of a 64^3 volume in 18
/// bricks took 2578 ms on llvmpipe; with one size, 240 ms (the whole
/// volume's: 113 ms). The likely cause is the driver compiling a shader
/// variant per set of image sizes.
fn box_extent(bricks: &[Brick]) -> [u32; 3] {
    let mut e = [1u32; 3];
    for b in bricks {
        let (lo, hi) = b.voxel_box();
        for a in 0..3 {
            e[a] = e[a].max(hi[a] - lo[a]);
        }
    }
    e
}

/// One brick's ray-casting pass.
pub(super) struct BrickPass {
    pub brick: Brick,
    /// The pixels whose rays can meet it (`brick::screen_rect`).
    pub rect: [u32; 4],
    /// The last brick: the images are read back after it.
    pub last: bool,
    /// The per-pixel mode's first sweep (`layout::BRICK_WEIGHT`).
    pub weights: bool,
}

impl GpuRenderer {
    /// Device bytes a render with `opts` allocates at its peak for a voxel
    /// box of `dims`, beyond the output images: the tiles and (`upload`)
    /// their upload staging, which goes before the attribute textures come,
    /// or the tiles and the pre-pass textures.
    pub(crate) fn box_bytes(&self, dims: [u32; 3], opts: &RenderOptions, upload: bool) -> u64 {
        // Padded sizes from the driver (a failed query counts as unbounded,
        // so the plan cuts finer or reports the budget too small).
        let max3d = self.ctx.limits().max_image_dimension3_d;
        let image = |extent: [u32; 3], format: vk::Format| {
            if extent.iter().any(|&e| e > max3d) {
                // Not an image this device can make (and not one to probe).
                return u64::MAX / 16;
            }
            Image::memory_bytes_3d(&self.ctx, extent, format).unwrap_or(u64::MAX / 16)
        };
        let tiles = image(
            crate::volume::tile_extent(dims, self.bits),
            vk::Format::R32G32B32A32_UINT,
        );
        // Its upload staging (a buffer of the tiles' texel bytes).
        let staging = if upload {
            tile_bytes(dims, self.bits)
        } else {
            0
        };
        let slab = self.knobs.attribute_slab_voxels;
        let f = opts.tau_sigma_format;
        let c = self.colour;
        let ts = if c { 1 } else { 2 } * image(dims, attributes::tau_sigma_format(f, c));
        let pre = match opts.method {
            // (A projection reads the volume alone; under a pixel budget
            // also the regions' and blocks' value bounds, `extrema`.)
            _ if opts.blend.projects() && opts.pixel_error.is_some() => {
                let blocks = dims.map(|n| n.div_ceil(crate::layout::PROJECT_BLOCK));
                image(dims, vk::Format::R32G32B32A32_SFLOAT)
                    + image(blocks, vk::Format::R32G32B32A32_SFLOAT)
            }
            _ if opts.blend.projects() => 0,
            Method::Rsc => 0,
            Method::Scr => {
                ts + image([1; 3], vk::Format::R8_UINT)
                    + image([1; 3], vk::Format::R32_SFLOAT)
                    + attributes::need_bytes(dims, f, c, false, slab).1
                    + if self.uses_cells(opts) {
                        image(dims, vk::Format::R32G32B32A32_UINT)
                    } else {
                        0
                    }
            }
            Method::Adaptive => {
                ts + image(dims, vk::Format::R8_UINT)
                    + image(dims, vk::Format::R32_SFLOAT)
                    + attributes::need_bytes(dims, f, c, true, slab).1
            }
        };
        // Small buffers of the passes (counters, timestamps' readback) and
        // the allocator's rounding of buffers.
        let slack = 64 << 10;
        tiles + staging.max(pre) + slack
    }

    /// Host bytes a brick of voxel box `dims` holds at its peak when the
    /// volume is streamed (0 when it is in host memory, which crops from
    /// it): the file samples and their conversion (`source::host_bytes`),
    /// the converted values and their copy padded to the render's one
    /// extent (at most `dims`, the plan's largest box), or the padded values
    /// and their tiles.
    pub fn brick_host_bytes(&self, dims: [u32; 3]) -> u64 {
        if self.host.resident().is_some() {
            return 0;
        }
        let n = dims.iter().map(|&d| u64::from(d)).product::<u64>();
        self.host
            .box_host_bytes(dims)
            .max(4 * n)
            .max(2 * n + tile_bytes(dims, self.bits))
    }

    /// The bricks of a render with `opts` on this device: the coarsest grid
    /// (splitting the axis whose voxel boxes are longest, one cut at a
    /// time) whose largest voxel box fits `maxImageDimension3D` (and the
    /// edge a render retried for the driver's loop limit asks for) and, with
    /// what else is in use and the output images, the memory budget, and
    /// for a streamed volume the host memory budget. (It
    /// does not count the voxel box on the device now: a bricked render
    /// frees it first.) The order is the grid's, not yet the view's.
    pub fn plan_bricks(&self, opts: &RenderOptions) -> GpuResult<Vec<Brick>> {
        let dims = self.grid.dims;
        // A `--brick` part is cut within its slab.
        let area = opts.brick.unwrap_or(Brick::whole(dims));
        let ext = area.extent();
        // maxImageDimension3D, and the edge a retry for the driver's loop
        // limit asks for.
        let max3d = self
            .ctx
            .limits()
            .max_image_dimension3_d
            .min(self.max_brick_edge.unwrap_or(u32::MAX));
        let budget = self.ctx.device_memory_budget();
        let host_budget = self.host.host_budget().unwrap_or(u64::MAX);
        let fixed = self.in_use_beside_volume() + outputs_needed(self, opts);
        let largest = |counts: [u32; 3]| {
            [0, 1, 2].map(|a| {
                if counts[a] == 1 && ext[a] == dims[a] {
                    dims[a]
                } else {
                    (ext[a].div_ceil(counts[a]) + 2 * GHOST).min(dims[a])
                }
            })
        };
        let mut counts = [1u32; 3];
        loop {
            let b = largest(counts);
            if b.iter().all(|&n| n <= max3d)
                && fixed.saturating_add(self.box_bytes(b, opts, true)) <= budget
                && self.brick_host_bytes(b) <= host_budget
            {
                return Ok(brick::grid_in(&area, counts));
            }
            // Cut the axis with the longest boxes that still can be.
            let axis = (0..3)
                .filter(|&a| counts[a] < ext[a])
                .max_by_key(|&a| (b[a], a));
            match axis {
                Some(a) => counts[a] += 1,
                None => {
                    let one = [0, 1, 2].map(|a| (1 + 2 * GHOST).min(dims[a]));
                    let mib = |v: u64| v as f64 / (1u64 << 20) as f64;
                    let host = self.brick_host_bytes(one);
                    if host > host_budget {
                        let show = crate::bytes::show;
                        return Err(GpuError::HostBudget {
                            budget: show(host_budget),
                            detail: format!(
                                "reading a brick of one region with its {GHOST} ghost layers \
                                 ({}x{}x{} voxels) from {} takes {} (give \
                                 --host-memory-budget at least {host})",
                                one[0],
                                one[1],
                                one[2],
                                self.host
                                    .path()
                                    .map_or(String::new(), |p| p.display().to_string()),
                                show(host),
                            ),
                        });
                    }
                    return Err(GpuError::Budget {
                        budget_mib: mib(budget),
                        detail: format!(
                            "a brick of one region with its {GHOST} ghost layers ({}x{}x{} \
                             voxels) needs {:.2} MiB for {} beside {:.2} MiB in use and for the \
                             {}x{} output images (give --memory-budget at least {:.2} MiB)",
                            one[0],
                            one[1],
                            one[2],
                            mib(self.box_bytes(one, opts, true)),
                            opts.method.name(),
                            mib(fixed),
                            opts.width,
                            opts.height,
                            mib(fixed + self.box_bytes(one, opts, true))
                        ),
                    });
                }
            }
        }
    }

    /// The largest memory budget (in steps of 5 % down from what the whole
    /// render needs) under which a render with `opts` plans at least `min`
    /// bricks, if one does before the budget is too small for any brick:
    /// for benchmarks and tests that force bricking. The context's budget
    /// is left as it was.
    pub fn budget_for_bricks(&self, opts: &RenderOptions, min: usize) -> Option<u64> {
        let saved = self.ctx.device_memory_budget();
        let fixed = self.in_use_beside_volume() + outputs_needed(self, opts);
        let mut b = fixed + self.box_bytes(self.grid.dims, opts, true);
        let mut found = None;
        while b > fixed {
            self.ctx.limit_device_memory(b);
            match self.plan_bricks(opts) {
                Ok(p) if p.len() >= min => {
                    found = Some(b);
                    break;
                }
                Ok(_) => b -= (b - fixed) / 20 + 1,
                Err(_) => break,
            }
        }
        self.ctx.limit_device_memory(saved);
        found
    }

    /// Frees the voxel box on the device and the attributes made from it.
    pub(super) fn unload(&mut self) {
        self.cached = None;
        self.volume = None;
    }

    /// Puts voxels `lo .. hi` of the host volume on the device, in voxel
    /// textures of `extent` (at least the box; see [`box_extent`]).
    pub(super) fn load_box(
        &mut self,
        lo: [u32; 3],
        hi: [u32; 3],
        extent: [u32; 3],
    ) -> GpuResult<()> {
        self.unload();
        let size = [0, 1, 2].map(|a| hi[a] - lo[a]);
        let brick_err =
            |e: crate::volume::VolumeError| GpuError::Usage(format!("brick {lo:?}..{hi:?}: {e}"));
        let tiles = match self.host.resident() {
            Some(v) if size == v.dims && extent == size => v.to_gpu_tiles(),
            _ => {
                // Host bytes at the peak of each step, the buffers alive
                // together (the read's own peak is the source's).
                let part = self.host.read_box(lo, size).map_err(brick_err)?;
                let part = if extent == size {
                    part
                } else {
                    let padded = part.padded(extent).map_err(brick_err)?;
                    self.host_peak = self
                        .host_peak
                        .max(2 * (part.data.len() + padded.data.len()) as u64);
                    padded
                };
                let tiles = part.to_gpu_tiles();
                self.host_peak = self.host_peak.max(
                    2 * part.data.len() as u64 + std::mem::size_of_val(tiles.as_slice()) as u64,
                );
                tiles
            }
        };
        self.volume = Some(sampled_3d(
            &self.ctx,
            if size == self.grid.dims {
                "volume tiles"
            } else {
                "brick volume tiles"
            },
            crate::volume::tile_extent(extent, self.bits),
            vk::Format::R32G32B32A32_UINT,
            &tiles,
        )?);
        self.voxel_box = (lo, hi);
        self.extent = extent;
        Ok(())
    }

    /// Renders in bricks (see the module notes).
    pub(super) fn render_bricked(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Rendered> {
        let start = Instant::now();
        self.unload();
        self.ctx.reset_peak();
        self.host.reset_peak();
        self.host_peak = 0;
        let mut bricks = self.plan_bricks(opts)?;
        let (eye, _) = self.grid.index_ray(camera.eye, camera.basis().forward);
        let forward = camera.basis().forward / self.grid.spacing;
        let eye = matches!(
            camera.projection,
            crate::camera::Projection::Perspective { .. }
        )
        .then_some(eye);
        let extent = box_extent(&bricks);
        self.last_box_edge = extent.into_iter().max();
        brick::view_order(&mut bricks, eye, forward);
        let output = Output::ensure(&mut self.output, &self.ctx, opts, self.colour)?;
        // What a ray in front of every brick has: no intensity, full
        // transmittance, no depth or entry yet (the shaders' INF), no
        // error; in the per-pixel mode its whole quadrature budget (as the
        // shader forms it, in f32) and no weight yet.
        let full = opts.pixel_error.unwrap_or(0.0) as f32;
        clear_images(
            &self.ctx,
            "bricked render start",
            &[
                (&output.intensity, [0.0; 4]),
                (&output.aux, [1.0, 3.0e38, 3.0e38, 0.0]),
                (&output.error, [0.0; 4]),
                (&output.budget, [full, 0.0, 0.0, 0.0]),
            ],
        )?;
        if let Some(gb) = output.green_blue.as_ref().filter(|_| self.colour) {
            // A colour table's green and blue: no intensity yet either.
            clear_images(&self.ctx, "bricked render start", &[(gb, [0.0; 4])])?;
        }
        let mut raycast_ms = Some(0.0);
        let mut attribute_ms = Some(0.0);
        let mut pipelines = Vec::new();
        let mut pipeline_ms = 0.0;
        let mut first_use = false;
        let mut memory: Option<Memory> = None;
        let mut result = None;
        // Each brick's screen rectangle; a brick no ray meets is skipped,
        // and the last one rendered reads the images back (if none is, the
        // last brick runs on no pixels for that).
        let mut work: Vec<(Brick, [u32; 4])> = bricks
            .iter()
            .filter_map(|b| {
                brick::screen_rect(camera, &self.grid, b, opts.width, opts.height).map(|r| (*b, r))
            })
            .collect();
        if work.is_empty() {
            work.extend(bricks.last().map(|b| (*b, [0, 0, 0, 0])));
        }
        let count = work.len();
        // The per-pixel mode first sums each ray's allocation weight over
        // the bricks (the whole render's walk ahead), then renders.
        let sweeps: &[bool] = if opts.pixel_error.is_some() {
            &[true, false]
        } else {
            &[false]
        };
        let passes = sweeps
            .iter()
            .flat_map(|&w| work.iter().enumerate().map(move |(k, b)| (w, k, b)));
        if let Some(bar) = &self.progress {
            bar.set_length((sweeps.len() * count) as u64);
            bar.set_position(0);
        }
        for (weights, k, &(b, rect)) in passes {
            if let Some(bar) = &self.progress {
                bar.set_message(format!("brick {} of {count}", k + 1));
            }
            let last = k + 1 == count;
            let (lo, hi) = b.voxel_box();
            self.load_box(lo, hi, extent)?;
            let pass = BrickPass {
                brick: b,
                rect,
                last,
                weights,
            };
            let r = self.render_pass(camera, tf, opts, Some(&pass))?;
            if let Some(bar) = &self.progress {
                bar.inc(1);
            }
            raycast_ms = add_ms(raycast_ms, r.stats.raycast_ms);
            attribute_ms = match opts.method {
                _ if opts.blend.projects() => None,
                Method::Rsc => None,
                _ => add_ms(attribute_ms, r.stats.attribute_ms),
            };
            pipeline_ms += r.stats.pipeline_ms;
            pipelines.extend(r.stats.pipelines.iter().cloned());
            first_use |= r.stats.first_use;
            if memory.as_ref().is_none_or(|m| {
                r.stats
                    .memory
                    .as_ref()
                    .is_some_and(|n| n.total() > m.total())
            }) {
                memory = r.stats.memory;
            }
            if !weights {
                result = Some(r);
            }
        }
        self.unload();
        let Some(mut out) = result else {
            unreachable!("a grid has at least one brick")
        };
        // A whole render's entry (where a part's samples begin) is 0; a
        // part keeps where its first sample is (the bricks' least).
        if opts.brick.is_none() {
            out.entry.data.iter_mut().for_each(|v| *v = 0.0);
        }
        let s = &mut out.stats;
        s.raycast_ms = raycast_ms;
        s.attribute_ms = attribute_ms;
        s.attributes_reused = false;
        s.pipelines = pipelines;
        s.pipeline_ms = pipeline_ms;
        s.first_use = first_use;
        s.memory = memory;
        s.bricks = Some(bricks.len() as u32);
        s.bricks_rendered = Some(count as u32);
        s.device_bytes_peak = Some(self.ctx.reset_peak());
        s.host_bytes_peak = self
            .host
            .host_budget()
            .map(|_| self.host_peak.max(self.host.host_bytes_peak()));
        s.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        Ok(out)
    }

    /// The attribute pass over the bricks of a render with `opts`, each
    /// brick's regions read back into whole-volume arrays (as
    /// [`read_attributes`](Self::read_attributes) gives for a whole
    /// volume): for tests that a bricked pass equals the whole one.
    pub(super) fn read_attributes_bricked(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<AttributeReadback> {
        let dims = self.grid.dims;
        let n = dims.iter().map(|&v| v as usize).product::<usize>();
        let mut all = AttributeReadback {
            tau: vec![0.0; n],
            sigma: vec![0.0; n],
            attr: vec![0; n],
            d: vec![0.0; n],
            gpu_ms: Some(0.0),
        };
        self.unload();
        let bricks = self.plan_bricks(opts)?;
        let extent = box_extent(&bricks);
        for b in &bricks {
            let (lo, hi) = b.voxel_box();
            self.load_box(lo, hi, extent)?;
            let part = self.read_loaded_attributes(camera, tf, opts)?;
            all.gpu_ms = add_ms(all.gpu_ms, part.gpu_ms);
            let bd = self.extent;
            for z in b.lo[2]..b.hi[2] {
                for y in b.lo[1]..b.hi[1] {
                    for x in b.lo[0]..b.hi[0] {
                        let g = x as usize
                            + dims[0] as usize * (y as usize + dims[1] as usize * z as usize);
                        let (lx, ly, lz) = (x - lo[0], y - lo[1], z - lo[2]);
                        let l = lx as usize
                            + bd[0] as usize * (ly as usize + bd[1] as usize * lz as usize);
                        all.tau[g] = part.tau[l];
                        all.sigma[g] = part.sigma[l];
                        all.attr[g] = part.attr[l];
                        all.d[g] = part.d.get(l).copied().unwrap_or(0.0);
                    }
                }
            }
        }
        self.unload();
        Ok(all)
    }
}
