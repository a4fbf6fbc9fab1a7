//! The f64 CPU reference renderer: one module per shader it mirrors
//! (`attributes` <-> `shaders/attributes.comp`, `raycast` <-> `shaders/raycast.comp`,
//! `adaptive` <-> `shaders/adaptive.comp`, `scr_cells` <-> `shaders/scr_cells.comp`),
//! plus the per-sample functions of `shaders/include/sample.glsl` here. Rows are rendered in parallel with
//! rayon; every pixel is a pure function of its ray, so the result does not
//! depend on the thread count.

pub mod adaptive;
pub mod attributes;
pub mod raycast;
pub mod renderer;
pub mod scr_cells;

use glam::DVec3;
use rayon::prelude::*;

use crate::camera::Camera;
use crate::filter;
use crate::grid::Grid;
use crate::picture::FloatImage;
use crate::transfer::{tau_sigma, Transfer};
use crate::volume::Volume;

/// Per-pixel counters, summed into `RenderStats`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RayStats {
    /// Subintervals (midpoint samples) taken.
    pub samples: u64,
    /// Of which reconstructed by (SC)R.
    pub scr_samples: u64,
    /// Voxel segments visited (adaptive only).
    pub segments: u64,
}

impl std::ops::AddAssign for RayStats {
    fn add_assign(&mut self, o: RayStats) {
        self.samples += o.samples;
        self.scr_samples += o.scr_samples;
        self.segments += o.segments;
    }
}

/// R(SC) at index-space point `p`: reconstruct value and gradient
/// (`filter::reconstruct`), convert the gradient to ray-length units, then
/// classify and shade. Mirrors `sample_rsc` in `sample.glsl`.
pub fn sample_rsc(vol: &Volume, grid: &Grid, tf: &Transfer, p: DVec3) -> (f64, f64) {
    let (f, g_index) = filter::reconstruct(vol, p);
    tau_sigma(f, g_index / grid.ratio(), tf)
}

/// Voxel tau and sigma as stored in the GPU textures: normalised by
/// `scale` and rounded to the texture format.
#[derive(Clone, Debug, PartialEq)]
pub struct VoxelTauSigma {
    pub dims: [u32; 3],
    /// Normalised tau (texel values, in [0, 1]).
    pub tau: Vec<f64>,
    /// Normalised sigma (texel values, in [0, 1]).
    pub sigma: Vec<f64>,
    pub tau_scale: f64,
    pub sigma_scale: f64,
}

impl VoxelTauSigma {
    fn at(&self, data: &[f64], x: i64, y: i64, z: i64) -> f64 {
        let [nx, ny, nz] = self.dims.map(|d| d as i64);
        let (x, y, z) = (x.clamp(0, nx - 1), y.clamp(0, ny - 1), z.clamp(0, nz - 1));
        data[(x + nx * (y + ny * z)) as usize]
    }
    /// (SC)R at index-space `p`: trilinear interpolation of the voxel
    /// textures (clamp to edge). Mirrors `sample_scr` and `sample_scr_cell`
    /// in `sample_scr.glsl`.
    pub fn sample_scr(&self, p: DVec3) -> (f64, f64) {
        self.sample_scr_with(&self.tau, p)
    }

    /// `sample_scr` with the voxel tau `tau` (of another colour component,
    /// on the same scale and grid).
    pub fn sample_scr_with(&self, tau: &[f64], p: DVec3) -> (f64, f64) {
        let tau = filter::trilinear(|x, y, z| self.at(tau, x, y, z), p);
        let sigma = filter::trilinear(|x, y, z| self.at(&self.sigma, x, y, z), p);
        (tau * self.tau_scale, sigma * self.sigma_scale)
    }
}

/// Index-space ray of pixel `(px, py)`. Mirrors `pixel_ray` in `camera.glsl`.
pub fn pixel_ray(camera: &Camera, grid: &Grid, px: u32, py: u32, w: u32, h: u32) -> (DVec3, DVec3) {
    let (o, d) = camera.ray(px, py, w, h);
    grid.index_ray(o, d)
}

/// The per-pixel results of a CPU render.
pub struct Pixels {
    pub image: FloatImage,
    pub errors: FloatImage,
    pub transmittance: FloatImage,
    /// Ray parameter of the half-opacity crossing (ray-length units from
    /// the ray's origin; infinite where there is none).
    pub depth: FloatImage,
    /// Where a brick part's samples begin (ray-length units; 0 for a whole
    /// render, infinite for none).
    pub entry: FloatImage,
    pub stats: RayStats,
}

/// Renders every pixel with `shade(px, py)` in parallel rows, reporting
/// each finished row to `progress`.
pub fn render_pixels(
    width: u32,
    height: u32,
    progress: Option<&indicatif::ProgressBar>,
    shade: impl Fn(u32, u32) -> adaptive::RayResult + Sync,
) -> Pixels {
    let rows: Vec<([Vec<f32>; 5], RayStats)> = (0..height)
        .into_par_iter()
        .map(|py| {
            let mut row: [Vec<f32>; 5] = Default::default();
            let mut st = RayStats::default();
            for px in 0..width {
                let r = shade(px, py);
                for (v, x) in row.iter_mut().zip([
                    r.intensity,
                    r.error_bound,
                    r.transmittance,
                    r.depth,
                    r.entry,
                ]) {
                    v.push(x as f32);
                }
                st += r.stats;
            }
            if let Some(p) = progress {
                p.inc(1);
            }
            (row, st)
        })
        .collect();
    let mut planes: [Vec<f32>; 5] = Default::default();
    let mut total = RayStats::default();
    for (row, st) in rows {
        for (p, r) in planes.iter_mut().zip(row) {
            p.extend(r);
        }
        total += st;
    }
    let [image, errors, transmittance, depth, entry] = planes.map(|data| FloatImage {
        width,
        height,
        data,
    });
    Pixels {
        image,
        errors,
        transmittance,
        depth,
        entry,
        stats: total,
    }
}
