//! One render, in named steps. `render` runs what the device holds whole
//! or in bricks (and again in smaller bricks, `retry`, when the driver's
//! loop limit cut rays short); `render_pass` is one pass over what the
//! device holds: `prepass` (the attribute pass and, for constant-step
//! (SC)R, the cell gather, each reused while cached), `cast` (the ray
//! caster's pipeline, inputs, parameters, tile size and outputs),
//! `check_loop_limit`, then `stats` and `images` from what the caster
//! read back.

use super::bricked::BrickPass;
use super::*;
use crate::estimate::refine_list;
use crate::gpu::passes::raycast::RaycastOutput;

impl GpuRenderer {
    /// Renders one image (in bricks if the renderer is bricked).
    pub fn render(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Rendered> {
        // The parameter block holds a bounded number of surfaces and lights.
        tf.validate().map_err(GpuError::Usage)?;
        opts.validate().map_err(GpuError::Usage)?;
        self.use_transfer(tf);
        let saved = self.apply_budget(opts);
        let start = Instant::now();
        self.last_box_edge = None;
        let whole = self.renders_whole(opts);
        if opts.blend.projects() && opts.pixel_error.is_some() && !whole {
            self.restore_budget(saved);
            return Err(GpuError::Usage(format!(
                "a {} under a pixel budget renders the volume whole, which does not fit the \
                 device (or its memory budget) here: give a larger --memory-budget, or \
                 render it at a constant step (method rsc or scr)",
                opts.blend.name()
            )));
        }
        let first = if whole {
            self.ensure_whole()
                .and_then(|()| self.render_pass(camera, tf, opts, None))
        } else {
            self.render_bricked(camera, tf, opts)
        };
        let mut out = self.retry_loop_limit(first, camera, tf, opts, start);
        self.restore_budget(saved);
        if let (Ok(r), Some(t)) = (&mut out, tf.table.as_ref()) {
            if opts.blend.projects() && t.is_colour() {
                crate::blend::colour_projection(r, t, crate::blend::gray_scale(self.bits));
            }
        }
        out
    }

    /// Renders what the device holds: the whole volume, or (`brick`) one
    /// brick's samples in a mode of `layout::BRICK_*`.
    pub(super) fn render_pass(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        brick: Option<&BrickPass>,
    ) -> GpuResult<Rendered> {
        let start = Instant::now();
        self.first_dispatch = false;
        let (prepass, cells) = self.prepass(camera, tf, opts)?;
        // Refinement (a whole render in the per-pixel mode): a first pass
        // at the looser budget, then the pixels its estimate puts over
        // the budget again, as a list, at the budget itself.
        let refine = opts
            .pixel_error
            .filter(|_| opts.refines() && brick.is_none());
        let first = refine.map(|e| opts.at_budget(e * opts.refine));
        let mut result = self.cast(
            camera,
            tf,
            first.as_ref().unwrap_or(opts),
            brick,
            cells,
            None,
        )?;
        self.check_loop_limit(opts, &result)?;
        // The first pass's counters at the pixels the second renders
        // again, which it overwrites.
        let mut earlier = [0u64; 3];
        let mut refined = None;
        if let Some(e) = refine {
            let estimates: Vec<f32> = result
                .errors
                .as_ref()
                .map(|m| m.iter().map(|v| v[1]).collect())
                .unwrap_or_default();
            let list = refine_list(&estimates, e);
            if !list.is_empty() {
                for &i in &list {
                    let t = result.texels[i as usize];
                    for (c, v) in earlier.iter_mut().zip(&t[1..]) {
                        *c += *v as u64;
                    }
                }
                let ms = result.gpu_ms;
                result = self.cast(camera, tf, opts, None, cells, Some(&list))?;
                self.check_loop_limit(opts, &result)?;
                result.gpu_ms = match (ms, result.gpu_ms) {
                    (Some(a), Some(b)) => Some(a + b),
                    _ => None,
                };
            }
            refined = Some(list.len());
        }
        let mut stats = self.stats(opts, prepass, cells, &result);
        stats.samples += earlier[0];
        stats.scr_samples += earlier[1];
        stats.segments += earlier[2];
        if let Some(n) = refined {
            stats.note_refinement(opts, n);
        }
        let plane = |v: &Option<Vec<[f32; 2]>>, k: usize| {
            v.as_ref()
                .filter(|_| opts.pixel_error.is_some())
                .map(|e| FloatImage {
                    width: opts.width,
                    height: opts.height,
                    data: e.iter().map(|x| x[k]).collect(),
                })
        };
        let error_map = plane(&result.errors, 0);
        // Bricked renders make no estimate (its state would have to
        // travel from brick to brick).
        let error_estimate =
            plane(&result.errors, 1).filter(|_| self.renders_whole(opts) && opts.estimates());
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.finish(error_map.as_ref(), error_estimate.as_ref());
        Ok(self.images(opts, result, error_map, error_estimate, stats))
    }

    /// The pre-pass a render with `opts` reads, made unless cached: the
    /// attribute pass (none for R(SC)) and, where constant-step (SC)R
    /// reads them, the gathered cells. Returns what it did and whether
    /// the caster reads the cells.
    fn prepass(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<(Prepass, bool)> {
        let mut prepass = Prepass::Reused;
        if opts.blend.projects() && opts.pixel_error.is_some() && self.extrema.is_none() {
            // The projections' pixel budget reads the regions' value
            // bounds, made on the host from the whole volume (the renders
            // that use them run whole).
            let t = Instant::now();
            let vol = self
                .host
                .whole()
                .map_err(|e| GpuError::Usage(e.to_string()))?;
            let b = crate::extrema::region_bounds(vol);
            // (Each block holds its regions' largest m2.)
            self.extrema_m2_max = b.blocks.iter().map(|t| f64::from(t[2])).fold(0.0, f64::max);
            self.extrema = Some((
                sampled_3d(
                    &self.ctx,
                    "region value bounds",
                    b.dims,
                    vk::Format::R32G32B32A32_SFLOAT,
                    &b.bytes(),
                )?,
                sampled_3d(
                    &self.ctx,
                    "block value bounds",
                    b.block_dims,
                    vk::Format::R32G32B32A32_SFLOAT,
                    &b.block_bytes(),
                )?,
            ));
            prepass = Prepass::Ran(Some(t.elapsed().as_secs_f64() * 1e3));
        }
        if opts.method != Method::Rsc && !opts.blend.projects() {
            let need = AttributeKey::for_render(tf, opts);
            prepass = self.ensure_attributes(camera, tf, opts, need, false)?.0;
        }
        let cells = self.uses_cells(opts);
        if cells {
            // The gather is part of (SC)R's pre-pass: its time adds to the
            // attribute pass's, or is the pre-pass time if those were reused.
            prepass = prepass.then(self.ensure_cells(camera, tf, opts)?.0);
        }
        Ok((prepass, cells))
    }

    /// Runs the ray caster a render with `opts` dispatches over the image
    /// (over a brick's screen rectangle for `brick`) and reads back what
    /// it wrote.
    fn cast(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        brick: Option<&BrickPass>,
        cells: bool,
        list: Option<&[u32]>,
    ) -> GpuResult<RaycastOutput> {
        let key = self.pipeline(self.raycast_pass(opts, brick.is_some()), tf)?;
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
            let per_ray = if opts.blend.projects() && opts.pixel_error.is_some() {
                let scale = crate::blend::gray_scale(self.bits);
                raycast::worst_projection_samples(&self.grid, opts, self.extrema_m2_max, scale)
            } else {
                raycast::worst_samples_per_ray(&self.grid, opts, max_code)
            };
            raycast::tile_edge(per_ray, raycast::tile_budget(self.ctx.is_cpu()))
        });
        let output = Output::ensure(&mut self.output, &self.ctx, opts, self.colour)?;
        if let Some(l) = list {
            output.write_list(&self.ctx, l)?;
        }
        let output: &Output = output;
        if opts.method == Method::Adaptive {
            pipeline.bind_buffer(10, &output.list);
        }
        let error = (opts.method == Method::Adaptive).then_some((&output.error, &output.budget));
        // (A projection is cast in gray and coloured on the host.)
        let green_blue = output
            .green_blue
            .as_ref()
            .filter(|_| self.colour && !opts.blend.projects());
        raycast::run(
            &self.ctx,
            pipeline,
            &self.params,
            &params,
            &output.intensity,
            &output.aux,
            error,
            green_blue,
            raycast::Coverage {
                tile,
                carry: brick.is_some(),
                rect: brick.map(|b| b.rect),
                readback: brick.is_none_or(|b| b.last && !b.weights),
                list: list.map(|l| l.len() as u32),
            },
        )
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
        if opts.blend.projects() {
            pipeline.bind_sampled_image(3, &self.placeholder);
            if opts.pixel_error.is_some() {
                let (regions, blocks) = self.extrema.as_ref().ok_or_else(|| {
                    GpuError::Usage("the region value bounds were not made".into())
                })?;
                pipeline.bind_sampled_image(5, regions);
                pipeline.bind_sampled_image(2, blocks);
            } else {
                pipeline.bind_sampled_image(2, &self.placeholder);
            }
            return Ok(());
        }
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

    /// An error if the driver's loop limit cut rays short where what they
    /// left out could show (the casters flag them in the auxiliary
    /// image's w: raycast 1, adaptive + 2, judged at the cut: at most T
    /// times the largest emission, the bound early termination uses, over
    /// 1/256 gray level, the 16-bit PNG's resolution).
    fn check_loop_limit(&self, opts: &RenderOptions, result: &RaycastOutput) -> GpuResult<()> {
        let flag = if opts.method == Method::Adaptive && !opts.blend.projects() {
            2.0
        } else {
            1.0
        };
        let cut = result.aux.iter().filter(|a| a[3] >= flag).count();
        if cut > 0 {
            return Err(GpuError::LoopLimit {
                cut,
                rays: result.aux.len(),
                edge: self.max_brick_edge,
            });
        }
        Ok(())
    }

    /// The statistics of a pass (all but its wall time and what
    /// `RenderStats::finish` derives); takes the pipeline build log.
    fn stats(
        &mut self,
        opts: &RenderOptions,
        prepass: Prepass,
        cells: bool,
        result: &RaycastOutput,
    ) -> RenderStats {
        let mut stats = RenderStats::new(opts, self.ctx.device_name());
        stats.backend = "gpu".into();
        stats.raycast_ms = result.gpu_ms;
        (stats.attribute_ms, stats.attributes_reused) = match prepass {
            Prepass::Ran(ms) => (ms, false),
            Prepass::Reused => (
                None,
                (opts.method != Method::Rsc && !opts.blend.projects())
                    || opts.pixel_error.is_some(),
            ),
        };
        for t in &result.texels {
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
        stats
    }

    /// The rendered images from what the caster read back: intensity (a
    /// colour table's luma, its components beside), transmittance, and
    /// depth and entry in world units.
    fn images(
        &self,
        opts: &RenderOptions,
        result: RaycastOutput,
        error_map: Option<FloatImage>,
        error_estimate: Option<FloatImage>,
        stats: RenderStats,
    ) -> Rendered {
        let plane = |data: Vec<f32>| FloatImage {
            width: opts.width,
            height: opts.height,
            data,
        };
        let data = result.texels.iter().map(|t| t[0]).collect();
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
        Rendered {
            colour,
            image,
            error_map,
            error_estimate,
            transmittance: plane(result.aux.iter().map(|a| a[0]).collect()),
            depth: plane(depth),
            entry: plane(entry),
            stats,
        }
    }
}
