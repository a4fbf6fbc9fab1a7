//! What a render reports besides its image: statistics, timings and the
//! memory a method reads. Below both backends (`cpu`, `gpu`), which fill it,
//! and the front door (`render`), which hands it out; `--json` prints it.

use crate::params::{Method, RenderOptions};
use crate::picture::FloatImage;

/// GPU memory a method reads (the paper's Table 1, measured).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Memory {
    pub voxels: u64,
    pub volume_bytes: u64,
    pub tau_sigma_bytes: u64,
    pub attribute_bytes: u64,
    /// Bytes per voxel of the texel formats alone (allocations of small
    /// images are padded to the allocator's granularity).
    pub texel_bytes_per_voxel: f64,
}

impl Memory {
    pub fn total(&self) -> u64 {
        self.volume_bytes + self.tau_sigma_bytes + self.attribute_bytes
    }
    pub fn bytes_per_voxel(&self) -> f64 {
        self.total() as f64 / self.voxels.max(1) as f64
    }
}

/// The luma (Rec. 709 weights) of a colour render's red, green and blue
/// intensity: the gray image of a colour render.
pub fn luma(rgb: &[FloatImage; 3]) -> FloatImage {
    let [r, g, b] = rgb;
    FloatImage {
        width: g.width,
        height: g.height,
        data: (0..g.data.len())
            .map(|i| 0.2126 * r.data[i] + 0.7152 * g.data[i] + 0.0722 * b.data[i])
            .collect(),
    }
}

impl Rendered {
    /// Writes the PNG `render` writes without `--alpha`: gray (16-bit
    /// with `sixteen`), or for a colour render RGBA with straight alpha
    /// (`picture::save_colour_png`).
    pub fn save_png(
        &self,
        path: &std::path::Path,
        sixteen: bool,
    ) -> Result<(), crate::error::Error> {
        self.write_png(crate::picture::PngOut::File(path), sixteen)
    }

    /// Writes the image as `render -o PATH` does: OpenEXR for a name
    /// ending in `.exr` (`picture::save_exr`), else a PNG, 16-bit with
    /// `sixteen`; a gray render with `alpha` as gray + alpha
    /// (`picture::save_png_alpha`), a colour one always as RGBA.
    pub fn save(
        &self,
        path: &std::path::Path,
        sixteen: bool,
        alpha: bool,
    ) -> Result<(), crate::error::Error> {
        let exr = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("exr"));
        if exr {
            crate::picture::save_exr(
                path,
                &self.image,
                self.colour.as_deref(),
                &self.transmittance,
                &self.depth,
            )
        } else if alpha && self.colour.is_none() {
            crate::picture::save_png_alpha(path, &self.image, &self.transmittance, sixteen)
        } else {
            self.save_png(path, sixteen)
        }
    }

    /// [`save_png`](Self::save_png) to a file or to memory.
    pub fn write_png(
        &self,
        out: crate::picture::PngOut,
        sixteen: bool,
    ) -> Result<(), crate::error::Error> {
        match &self.colour {
            Some(rgb) => crate::picture::write_colour_png(out, rgb, &self.transmittance, sixteen),
            None => self.image.write_png(out, sixteen),
        }
    }

    /// A colour render from the renders of its red, green and blue
    /// components (`Transfer::channel`; the CPU reference renders them one
    /// by one, the GPU in one walk): each channel's intensity, the luma as
    /// `image`, the largest channel error bound per pixel, and the green
    /// render's transmittance, depth and entry, samples and counts (the
    /// components share sigma and one attribute set, so their walks take
    /// the same samples: a colour render counts them once, as the GPU's
    /// one walk does), with the three renders' times summed.
    pub fn from_channels(parts: [Rendered; 3]) -> Rendered {
        let [r, g, b] = parts;
        let rgb = [r.image, g.image, b.image];
        let largest = |x: &Option<FloatImage>, y: &Option<FloatImage>, z: &Option<FloatImage>| {
            match (x, y, z) {
                (Some(x), Some(y), Some(z)) => Some(FloatImage {
                    width: y.width,
                    height: y.height,
                    data: (0..y.data.len())
                        .map(|i| x.data[i].max(y.data[i]).max(z.data[i]))
                        .collect(),
                }),
                _ => None,
            }
        };
        let error_map = largest(&r.error_map, &g.error_map, &b.error_map);
        let error_estimate = largest(&r.error_estimate, &g.error_estimate, &b.error_estimate);
        let mut stats = g.stats.clone();
        let add = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => Some(a + b),
            (a, b) => a.or(b),
        };
        for o in [&r.stats, &b.stats] {
            stats.attribute_ms = add(stats.attribute_ms, o.attribute_ms);
            stats.raycast_ms = add(stats.raycast_ms, o.raycast_ms);
            stats.wall_ms += o.wall_ms;
            stats.pipeline_ms += o.pipeline_ms;
            stats.pipelines.extend(o.pipelines.iter().cloned());
            stats.attributes_reused &= o.attributes_reused;
            stats.first_use |= o.first_use;
        }
        stats.finish(error_map.as_ref(), error_estimate.as_ref());
        Rendered {
            image: luma(&rgb),
            colour: Some(Box::new(rgb)),
            error_map,
            error_estimate,
            transmittance: g.transmittance,
            depth: g.depth,
            entry: g.entry,
            stats,
        }
    }

    /// Composites rendered parts (`RenderOptions::brick`) pixel by pixel,
    /// front to back by entry (`brick::composite_planes`): the intensity
    /// of each pixel.
    pub fn composite_parts(parts: &[Rendered]) -> Vec<f64> {
        let planes: Vec<[&[f32]; 3]> = parts
            .iter()
            .map(|p| {
                [
                    &p.image.data[..],
                    &p.transmittance.data[..],
                    &p.entry.data[..],
                ]
            })
            .collect();
        crate::brick::composite_planes(&planes).0
    }
}

/// Statistics of one render (the CLI's `--json` line).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct RenderStats {
    pub method: String,
    /// What the rays did with their samples: "composite", "mip", "minip"
    /// or "average" (`blend::Blend`).
    pub blend: String,
    pub backend: String,
    pub device: String,
    pub width: u32,
    pub height: u32,
    pub step: Option<f64>,
    /// The paper's mode of the adaptive method: E_b and RRL bits.
    pub eb: Option<f64>,
    pub bits: Option<u32>,
    /// The per-pixel mode: the budget (gray levels).
    pub pixel_error: Option<f64>,
    /// The fixed early-termination residual used (gray levels; 0: none).
    pub ert_residual: f64,
    /// The per-pixel mode stops a ray once what could still reach its
    /// pixel is at most the budget it has left.
    pub ert_on_budget: bool,
    /// Midpoint samples (subintervals) taken over the whole image.
    pub samples: u64,
    /// Of which by (SC)R.
    pub scr_samples: u64,
    /// Voxel segments sampled (adaptive; the segments of empty (SC)R
    /// regions, which the walk skips or leaps, are not counted).
    pub segments: u64,
    /// Mean subintervals per pixel.
    pub mean_samples_per_ray: f64,
    /// Fraction of samples taken by (SC)R.
    pub scr_fraction: f64,
    /// GPU time of the attribute pass if it ran for this render.
    pub attribute_ms: Option<f64>,
    /// True when cached attributes were reused.
    pub attributes_reused: bool,
    /// GPU time of ray casting (timestamp queries).
    pub raycast_ms: Option<f64>,
    /// Wall time of the whole call.
    pub wall_ms: f64,
    pub memory: Option<Memory>,
    /// Bricks of a bricked render (the volume did not fit the device as a
    /// whole; `memory` is then its largest brick's), `None` otherwise.
    pub bricks: Option<u32>,
    /// Of those, the bricks some ray of the view meets (the others are
    /// skipped).
    pub bricks_rendered: Option<u32>,
    /// The attempts at this render that the driver's loop limit cut short
    /// (GPU; llvmpipe has one), in order: the longest voxel box of each,
    /// ghost layers included (for a render planned whole, first the
    /// volume's longest axis plus its ghost layers), each retry's bricks
    /// about half as long as the last. Empty when none was cut.
    pub loop_limit_cuts: Vec<u32>,
    /// A bricked render's peak of device memory allocated at once (bytes,
    /// everything on the context included).
    pub device_bytes_peak: Option<u64>,
    /// A bricked render of a streamed volume (`source`): the peak of host
    /// bytes one brick's read, conversion and upload held at once.
    pub host_bytes_peak: Option<u64>,
    /// (SC)R on the GPU: "cells" (the cell-gathered R8 tau/sigma) or "plain".
    pub scr_layout: Option<String>,
    /// Pipelines built for this render (each is built once per renderer,
    /// when a render first needs it), with their build times.
    pub pipelines: Vec<PipelineBuild>,
    /// Sum of `pipelines`' build times, ms.
    pub pipeline_ms: f64,
    /// Whether a pass of this render was the first dispatch of its pipeline.
    /// Drivers may finish compiling a pipeline there (llvmpipe does), so
    /// such a pass's GPU time includes a one-time cost.
    pub first_use: bool,
    /// The persistent pipeline cache (GPU): `off`, `new`, `loaded (N bytes)`
    /// or `ignored (why)`.
    pub pipeline_cache: Option<String>,
    /// Per-pixel mode: the largest and mean estimated error bound of a
    /// pixel, and the fraction of pixels whose bound exceeds the budget
    /// (where a segment hit its subinterval cap, or (SC)R's texture
    /// quantisation alone exceeds it).
    pub error_bound_max: Option<f64>,
    pub error_bound_mean: Option<f64>,
    pub error_bound_over: Option<f64>,
    /// Per-pixel mode: the largest and mean a posteriori error estimate
    /// of a pixel (`estimate::Estimate`), where the render made one.
    pub error_estimate_max: Option<f64>,
    pub error_estimate_mean: Option<f64>,
    /// Per-pixel mode with refinement: the first pass's factor, the
    /// passes made (1, or 2 where any pixel was refined), and the pixels
    /// the second rendered again (count and share).
    pub refine_factor: Option<f64>,
    pub rounds: Option<u32>,
    pub refined_pixels: Option<u64>,
    pub refined_share: Option<f64>,
}

/// One pipeline build: which, and its wall time.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PipelineBuild {
    pub name: String,
    pub ms: f64,
}

impl RenderStats {
    /// Records a refined render: `refined` pixels of the image rendered
    /// again after the first pass.
    pub fn note_refinement(&mut self, opts: &RenderOptions, refined: usize) {
        let n = (u64::from(opts.width) * u64::from(opts.height)).max(1);
        self.refine_factor = Some(opts.refine);
        self.rounds = Some(if refined > 0 { 2 } else { 1 });
        self.refined_pixels = Some(refined as u64);
        self.refined_share = Some(refined as f64 / n as f64);
    }

    pub fn new(opts: &RenderOptions, device: &str) -> RenderStats {
        let adaptive = opts.method == Method::Adaptive;
        RenderStats {
            method: opts.method.name().into(),
            blend: opts.blend.name().into(),
            device: device.into(),
            width: opts.width,
            height: opts.height,
            step: (!adaptive).then_some(opts.step),
            eb: (adaptive && opts.pixel_error.is_none()).then_some(opts.eb),
            bits: (adaptive && opts.pixel_error.is_none()).then_some(opts.bits),
            pixel_error: opts.pixel_error,
            ert_residual: opts.ert_residual_used(),
            ert_on_budget: opts.ert_on_budget(),
            ..Default::default()
        }
    }
    /// Fills the derived means, and the error summaries from the
    /// per-pixel mode's `error_map` (the bound) and `estimate`.
    pub fn finish(&mut self, error_map: Option<&FloatImage>, estimate: Option<&FloatImage>) {
        // A map's largest and mean value.
        let summary = |map: &FloatImage| {
            let n = map.data.len().max(1) as f64;
            let max = map.data.iter().fold(0.0f64, |m, &v| m.max(f64::from(v)));
            (max, map.data.iter().map(|&v| f64::from(v)).sum::<f64>() / n)
        };
        if let (Some(map), Some(_)) = (estimate, self.pixel_error) {
            let (max, mean) = summary(map);
            (self.error_estimate_max, self.error_estimate_mean) = (Some(max), Some(mean));
        }
        if let (Some(map), Some(budget)) = (error_map, self.pixel_error) {
            let n = map.data.len().max(1) as f64;
            let (max, mean) = summary(map);
            (self.error_bound_max, self.error_bound_mean) = (Some(max), Some(mean));
            // The bound is computed in f32 on the GPU: allow its rounding.
            let over = map
                .data
                .iter()
                .filter(|&&v| f64::from(v) > budget * (1.0 + 1e-5))
                .count();
            self.error_bound_over = Some(over as f64 / n);
        }
        let pixels = (self.width as u64 * self.height as u64).max(1);
        self.mean_samples_per_ray = self.samples as f64 / pixels as f64;
        self.scr_fraction = if self.samples > 0 {
            self.scr_samples as f64 / self.samples as f64
        } else {
            0.0
        };
    }
}

/// An image and how it was made.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// Intensity; for a colour render its luma (Rec. 709: 0.2126 R +
    /// 0.7152 G + 0.0722 B), which the gray metrics read.
    pub image: FloatImage,
    /// A colour render's red, green and blue intensities.
    pub colour: Option<Box<[FloatImage; 3]>>,
    /// Per-pixel mode: each pixel's a priori error bound (gray levels).
    pub error_map: Option<FloatImage>,
    /// Per-pixel mode: each pixel's a posteriori error estimate (gray
    /// levels; `estimate::Estimate`), where the render made one.
    pub error_estimate: Option<FloatImage>,
    /// Transmittance T left at the end of each ray (alpha = 1 - T).
    pub transmittance: FloatImage,
    /// Where each ray's accumulated opacity first passes 1/2: world units
    /// from the eye (from the image plane through the eye, orthographic),
    /// infinite where it never does.
    pub depth: FloatImage,
    /// A brick part: where its samples begin along each ray (world units
    /// from the eye, infinite where it has none), its place in the ray's
    /// front-to-back order; 0 for a whole render.
    pub entry: FloatImage,
    pub stats: RenderStats,
}

/// The median of `v` (the upper one of an even count), `None` if empty.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}
