//! CPU mirror of `shaders/attributes.comp`: voxel tau/sigma (for (SC)R) and,
//! for the adaptive method, the RMF/RRL attribute of every voxel region.

use glam::DVec3;
use rayon::prelude::*;

use crate::attributes::{
    error_measure, haar_coefficients, haar_derivatives, is_constant, pack, rrl_from_d,
    sample_index, sample_offset,
};
use crate::cpu::{sample_rsc, VoxelTauSigma};
use crate::grid::Grid;
use crate::params::{RenderOptions, TexFormat};
use crate::transfer::Transfer;
use crate::volume::Volume;

/// Everything the attribute pass produces.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeVolume {
    pub voxels: VoxelTauSigma,
    /// Attribute byte per voxel (layout in `attributes`); empty if only the
    /// voxel tau/sigma were asked for.
    pub attr: Vec<u8>,
    /// D(c) per voxel (same condition).
    pub d: Vec<f32>,
}

/// Output of one voxel of the pass. Mirrors `main` of `attributes.comp`.
pub struct VoxelResult {
    pub tau: f64,
    pub sigma: f64,
    pub attr: u8,
    pub d: f64,
}

/// The pass for one voxel `(x, y, z)`.
pub fn attribute_voxel(
    vol: &Volume,
    grid: &Grid,
    tf: &Transfer,
    opts: &RenderOptions,
    full: bool,
    v: [u32; 3],
) -> VoxelResult {
    let c = DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
    let (tau, sigma) = sample_rsc(vol, grid, tf, c);
    if !full {
        return VoxelResult {
            tau,
            sigma,
            attr: 0,
            d: 0.0,
        };
    }
    let mut ct = [0.0; 64];
    let mut cs = [0.0; 64];
    for k in 0..4 {
        for j in 0..4 {
            for i in 0..4 {
                let p = c + DVec3::new(sample_offset(i), sample_offset(j), sample_offset(k));
                let (t, s) = sample_rsc(vol, grid, tf, p);
                ct[sample_index(i, j, k)] = t;
                cs[sample_index(i, j, k)] = s;
            }
        }
    }
    let (ht, hs) = (haar_coefficients(&ct), haar_coefficients(&cs));
    let delta = (grid.ratio() * 0.25).to_array();
    let d = error_measure(
        tau,
        sigma,
        &haar_derivatives(&ht, delta),
        &haar_derivatives(&hs, delta),
    );
    let scr = is_constant(&ht, opts.rmf_tolerance) && is_constant(&hs, opts.rmf_tolerance);
    VoxelResult {
        tau,
        sigma,
        attr: pack(scr, rrl_from_d(d, opts.eb, opts.bits)),
        d,
    }
}

/// Runs the pass over the whole volume. `full = false` computes only the
/// voxel tau/sigma that (SC)R needs.
pub fn compute(vol: &Volume, tf: &Transfer, opts: &RenderOptions, full: bool) -> AttributeVolume {
    let grid = Grid::new(vol.dims, vol.spacing);
    let [nx, ny, nz] = vol.dims;
    let (tau_scale, sigma_scale) = (tf.tau_max(), tf.sigma_max());
    let fmt: TexFormat = opts.tau_sigma_format;
    let norm = |v: f64, scale: f64| {
        if scale > 0.0 {
            fmt.quantize(v / scale)
        } else {
            0.0
        }
    };
    let results: Vec<VoxelResult> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|i| {
            let v = [i % nx, (i / nx) % ny, i / (nx * ny)];
            attribute_voxel(vol, &grid, tf, opts, full, v)
        })
        .collect();
    let voxels = VoxelTauSigma {
        dims: vol.dims,
        tau: results.iter().map(|r| norm(r.tau, tau_scale)).collect(),
        sigma: results.iter().map(|r| norm(r.sigma, sigma_scale)).collect(),
        tau_scale,
        sigma_scale,
    };
    let (attr, d) = if full {
        (
            results.iter().map(|r| r.attr).collect(),
            results.iter().map(|r| r.d as f32).collect(),
        )
    } else {
        (Vec::new(), Vec::new())
    };
    AttributeVolume { voxels, attr, d }
}
