//! CPU mirror of `shaders/include/sample_scr.glsl`: an (SC)R sample, the
//! trilinear interpolation of the voxel tau and sigma the attribute pass
//! stored, as the GPU textures hold them (normalised and rounded to the
//! texture format).

use glam::DVec3;

use crate::filter;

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
