//! The f64 CPU reference renderer: the same three methods and the same
//! attribute caching as `gpu::GpuRenderer`, pixel by pixel in parallel
//! (`cpu::render_pixels`).

use std::time::Instant;

use glam::DVec3;

use crate::attributes::AttributeKey;
use crate::blend::{colour_projection, gray_scale};
use crate::camera::{pixel_ray, Camera};
use crate::cpu::adaptive::Precision;
use crate::cpu::sample::sample_rsc;
use crate::cpu::{self, attributes::AttributeVolume, project};
use crate::estimate::refine_list;
use crate::extrema::{region_bounds, RegionBounds};
use crate::grid::Grid;
use crate::params::{Method, RenderOptions};
use crate::stats::{RenderStats, Rendered};
use crate::transfer::Transfer;
use crate::volume::Volume;

/// CPU reference renderer with the same attribute caching as the GPU one.
pub struct CpuRenderer {
    volume: Volume,
    /// The attributes last computed, with the key they were made for.
    cached: Option<(AttributeKey, AttributeVolume)>,
    /// How many times the attribute pass has run.
    pub attribute_passes: u32,
    /// The regions' value bounds of the projections' pixel budget
    /// (`extrema`), made by the first render that needs them.
    extrema: Option<RegionBounds>,
}

impl CpuRenderer {
    pub fn new(volume: &Volume) -> CpuRenderer {
        CpuRenderer {
            volume: volume.clone(),
            cached: None,
            attribute_passes: 0,
            extrema: None,
        }
    }

    /// The attribute volume a render with `opts` reads (the whole set for
    /// `full`), recomputed only when the cached one does not serve it
    /// ([`AttributeKey::serves`]); the time of the pass if it ran.
    pub fn attributes(
        &mut self,
        tf: &Transfer,
        opts: &RenderOptions,
        full: bool,
    ) -> (&AttributeVolume, Option<f64>) {
        ensure_attributes(
            &mut self.cached,
            &mut self.attribute_passes,
            &self.volume,
            tf,
            opts,
            full,
        )
    }

    pub fn render(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Rendered {
        if opts.blend.projects() {
            return self.project(camera, tf, opts, progress);
        }
        let start = Instant::now();
        let (w, h) = (opts.width, opts.height);
        let mut stats = RenderStats::new(opts, "cpu (f64 reference)");
        stats.backend = "cpu".into();
        // What each method reads: the attributes, filled or reused here,
        // for (SC)R and adaptive.
        let source = match opts.method {
            Method::Rsc => Source::Rsc,
            method => {
                let full = method == Method::Adaptive;
                let (a, ms) = ensure_attributes(
                    &mut self.cached,
                    &mut self.attribute_passes,
                    &self.volume,
                    tf,
                    opts,
                    full,
                );
                stats.attribute_ms = ms;
                stats.attributes_reused = ms.is_none();
                if full {
                    Source::Adaptive(a)
                } else {
                    Source::Scr(a)
                }
            }
        };
        let vol = &self.volume;
        let grid = Grid::new(vol.dims, vol.spacing);
        let precision = Precision::new(opts, tf);
        // The colour component tau carries (a colour table's attributes
        // hold all three).
        let comp = tf.table.as_ref().and_then(|t| t.component()).unwrap_or(0);
        let mut bounds = opts.clip.bounds(&grid);
        bounds.brick = opts.brick;
        let px: cpu::Pixels = match source {
            Source::Rsc => cpu::render_pixels(w, h, progress, |px, py| {
                let (o, d) = pixel_ray(camera, &grid, px, py, w, h);
                cpu::raycast::march(o, d, &bounds, opts.step, false, &precision, |p| {
                    sample_rsc(vol, &grid, tf, p)
                })
            }),
            Source::Scr(a) => cpu::render_pixels(w, h, progress, |px, py| {
                let (o, d) = pixel_ray(camera, &grid, px, py, w, h);
                cpu::raycast::march(o, d, &bounds, opts.step, true, &precision, |p| {
                    a.sample_scr(comp, p)
                })
            }),
            Source::Adaptive(a) => {
                let [nx, ny, _] = vol.dims;
                let tau = a.tau_of(comp);
                let shade = |precision: &Precision, px: u32, py: u32| {
                    let (o, d) = pixel_ray(camera, &grid, px, py, w, h);
                    cpu::adaptive::march(
                        o,
                        d,
                        vol.dims,
                        &bounds,
                        precision,
                        |c| a.attr[(c[0] as u32 + nx * (c[1] as u32 + ny * c[2] as u32)) as usize],
                        |c| {
                            let i = (c[0] as u32 + nx * (c[1] as u32 + ny * c[2] as u32)) as usize;
                            tau[i] == 0.0 && a.voxels.sigma[i] == 0.0
                        },
                        |p| sample_rsc(vol, &grid, tf, p),
                        |p| a.sample_scr(comp, p),
                    )
                };
                match opts.pixel_error.filter(|_| opts.refines()) {
                    Some(e) => {
                        // Refinement: a first pass at the looser budget,
                        // then the pixels whose estimate is over the
                        // budget again at the budget itself.
                        let loose = Precision::new(&opts.at_budget(e * opts.refine), tf);
                        let mut px = cpu::render_pixels(w, h, progress, |x, y| shade(&loose, x, y));
                        let list = refine_list(&px.estimates.data, e);
                        cpu::rerender(&mut px, &list, |x, y| shade(&precision, x, y));
                        stats.note_refinement(opts, list.len());
                        px
                    }
                    None => cpu::render_pixels(w, h, progress, |x, y| shade(&precision, x, y)),
                }
            }
        };
        stats.samples = px.stats.samples;
        stats.scr_samples = px.stats.scr_samples;
        stats.segments = px.stats.segments;
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.raycast_ms = Some(stats.wall_ms - stats.attribute_ms.unwrap_or(0.0));
        let error_map = opts.pixel_error.map(|_| px.errors);
        let error_estimate = Some(px.estimates).filter(|_| opts.estimates());
        stats.finish(error_map.as_ref(), error_estimate.as_ref());
        let (mut depth, mut entry) = (px.depth, px.entry);
        for v in depth.data.iter_mut().chain(entry.data.iter_mut()) {
            *v *= grid.unit() as f32;
        }
        Rendered {
            colour: None,
            image: px.image,
            error_map,
            error_estimate,
            transmittance: px.transmittance,
            depth,
            entry,
            stats,
        }
    }

    /// A value projection (`blend`): R(SC) or (SC)R values at the constant
    /// step, from the volume alone (no attribute pass), coloured through a
    /// colour table on the host.
    fn project(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        progress: Option<&indicatif::ProgressBar>,
    ) -> Rendered {
        let start = Instant::now();
        let (w, h) = (opts.width, opts.height);
        let mut stats = RenderStats::new(opts, "cpu (f64 reference)");
        stats.backend = "cpu".into();
        let vol = &self.volume;
        let grid = Grid::new(vol.dims, vol.spacing);
        let mut bounds = opts.clip.bounds(&grid);
        bounds.brick = opts.brick;
        let scale = gray_scale(vol.bits);
        let scr = opts.method == Method::Scr;
        let px = match opts.pixel_error {
            // The adaptive method's projection: the pixel budget.
            Some(e) => {
                if self.extrema.is_none() {
                    let t = Instant::now();
                    self.extrema = Some(region_bounds(vol));
                    stats.attribute_ms = Some(t.elapsed().as_secs_f64() * 1e3);
                }
                let b = self
                    .extrema
                    .as_ref()
                    .unwrap_or_else(|| unreachable!("made above"));
                stats.attributes_reused = stats.attribute_ms.is_none();
                cpu::render_pixels(w, h, progress, |x, y| {
                    let (o, d) = pixel_ray(camera, &grid, x, y, w, h);
                    project::march_pixel(
                        o,
                        d,
                        &bounds,
                        vol.dims,
                        opts.blend,
                        scale,
                        e,
                        |c| b.at(c),
                        |c| b.block(c),
                        |p| project::value_rsc(vol, p),
                    )
                })
            }
            None => cpu::render_pixels(w, h, progress, |x, y| {
                let (o, d) = pixel_ray(camera, &grid, x, y, w, h);
                let march = |value: &dyn Fn(DVec3) -> f64| {
                    project::march(o, d, &bounds, opts.step, opts.blend, scale, scr, value)
                };
                if scr {
                    march(&|p| project::value_scr(vol, p))
                } else {
                    march(&|p| project::value_rsc(vol, p))
                }
            }),
        };
        stats.samples = px.stats.samples;
        stats.scr_samples = px.stats.scr_samples;
        stats.segments = px.stats.segments;
        stats.wall_ms = start.elapsed().as_secs_f64() * 1e3;
        stats.raycast_ms = Some(stats.wall_ms - stats.attribute_ms.unwrap_or(0.0));
        let error_map = opts.pixel_error.map(|_| px.errors);
        stats.finish(error_map.as_ref(), None);
        let (mut depth, mut entry) = (px.depth, px.entry);
        for v in depth.data.iter_mut().chain(entry.data.iter_mut()) {
            *v *= grid.unit() as f32;
        }
        let mut out = Rendered {
            colour: None,
            image: px.image,
            error_map,
            error_estimate: None,
            transmittance: px.transmittance,
            depth,
            entry,
            stats,
        };
        if let Some(t) = tf.table.as_ref().filter(|t| t.is_colour()) {
            colour_projection(&mut out, t, scale);
        }
        out
    }
}

/// What a render's caster reads besides the volume.
enum Source<'a> {
    /// R(SC): the volume alone.
    Rsc,
    /// (SC)R: the voxel tau/sigma of the attribute pass.
    Scr(&'a AttributeVolume),
    /// The adaptive method: the whole attribute set.
    Adaptive(&'a AttributeVolume),
}

/// The cache fill behind [`CpuRenderer::attributes`], over the fields it
/// touches, so that a render holds the attributes beside the volume.
fn ensure_attributes<'a>(
    cached: &'a mut Option<(AttributeKey, AttributeVolume)>,
    passes: &mut u32,
    volume: &Volume,
    tf: &Transfer,
    opts: &RenderOptions,
    full: bool,
) -> (&'a AttributeVolume, Option<f64>) {
    let need = if full {
        AttributeKey::full(tf, opts)
    } else {
        AttributeKey {
            adaptive: None,
            ..AttributeKey::full(tf, opts)
        }
    };
    // (The pass's output depends on the error model, never on E_b, the
    // RRL bits or a pixel budget, which the caster applies.)
    if !cached.as_ref().is_some_and(|(key, _)| key.serves(&need)) {
        *cached = None;
    }
    let mut ms = None;
    let (_, a) = cached.get_or_insert_with(|| {
        let t = Instant::now();
        let a = cpu::attributes::compute(volume, tf, opts, full);
        ms = Some(t.elapsed().as_secs_f64() * 1e3);
        *passes += 1;
        (need, a)
    });
    (a, ms)
}
