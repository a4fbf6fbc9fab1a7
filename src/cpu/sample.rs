//! CPU mirror of `shaders/include/sample.glsl`: an R(SC) sample, the
//! reconstruction of value and gradient at the sample point, then
//! classification and shading. The shader loads a cell's 4^3 voxels once per
//! run of samples in it; the arithmetic of each sample is this one.

use glam::DVec3;

use crate::filter;
use crate::grid::Grid;
use crate::transfer::{tau_sigma, Transfer};
use crate::volume::Volume;

/// R(SC) at index-space point `p`: reconstruct value and gradient
/// (`filter::reconstruct`), convert the gradient to ray-length units, then
/// classify and shade. Mirrors `sample_rsc` in `sample.glsl`.
pub fn sample_rsc(vol: &Volume, grid: &Grid, tf: &Transfer, p: DVec3) -> (f64, f64) {
    let (f, g_index) = filter::reconstruct(vol, p);
    tau_sigma(f, g_index / grid.ratio(), tf)
}
