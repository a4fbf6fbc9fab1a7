//! CPU mirror of `shaders/attributes.comp`: voxel tau/sigma (for (SC)R) and,
//! for the adaptive method, the attribute byte of every voxel region (its
//! RMF and log-quantised error measure, `attributes`), then the support
//! condition of the RMF over them (`cpu::rmf_support`, the pass's second
//! dispatch).

use glam::DVec3;
use rayon::prelude::*;

use crate::attributes::{
    error_measure, haar_coefficients, haar_derivatives, is_constant, pack_attribute,
    pixel_error_measure,
};
use crate::cpu::rmf_support::rmf_support;
use crate::cpu::sample::sample_rsc;
use crate::cpu::sample_scr::VoxelTauSigma;
use crate::filter::{reconstruct_region, region_voxels};
use crate::grid::Grid;
use crate::layout::ERROR_MODEL_PIXEL;
use crate::params::{RenderOptions, TexFormat};
use crate::transfer::{tau_sigma, Transfer};
use crate::volume::Volume;

/// Everything the attribute pass produces.
#[derive(Clone, Debug, PartialEq)]
pub struct AttributeVolume {
    /// Voxel tau/sigma; for a colour table tau is its red component ...
    pub voxels: VoxelTauSigma,
    /// ... and these its green and blue (empty for a gray transfer
    /// function), on the same scale (`Transfer::tau_max`).
    pub more_tau: Vec<Vec<f64>>,
    /// Attribute byte per voxel (layout in `attributes`); empty if only the
    /// voxel tau/sigma were asked for. For a colour table one byte serves
    /// every component: D(c) the largest component's, (SC)R only where all
    /// are constant.
    pub attr: Vec<u8>,
    /// D(c) per voxel (same condition).
    pub d: Vec<f32>,
}

impl AttributeVolume {
    /// Voxel tau of colour component `c` (the only tau of a gray transfer
    /// function for `c = 0`).
    pub fn tau_of(&self, c: usize) -> &[f64] {
        match c {
            0 => &self.voxels.tau,
            _ => &self.more_tau[c - 1],
        }
    }

    /// (SC)R of colour component `c` at index-space `p`
    /// (`VoxelTauSigma::sample_scr` with that component's tau).
    pub fn sample_scr(&self, c: usize, p: DVec3) -> (f64, f64) {
        self.voxels.sample_scr_with(self.tau_of(c), p)
    }
}

/// Output of one voxel of the pass. Mirrors `main` of `attributes.comp`.
pub struct VoxelResult {
    /// tau of each component: `tau[0]` for a gray transfer function, red,
    /// green and blue for a colour table (the rest 0).
    pub tau: [f64; 3],
    pub sigma: f64,
    pub attr: u8,
    pub d: f64,
}

/// The transfer functions of the tau components the pass computes: `tf`,
/// or a colour table's three components (`Transfer::channel`), whatever
/// component `tf` renders.
pub fn components(tf: &Transfer) -> Vec<Transfer> {
    if tf.is_colour() {
        (0..3).map(|c| tf.channel(c)).collect()
    } else {
        vec![tf.clone()]
    }
}

/// The pass for one voxel `(x, y, z)` and the tau components `tfs`
/// (`components`, which share sigma: one to three).
pub fn attribute_voxel(
    vol: &Volume,
    grid: &Grid,
    tfs: &[Transfer],
    opts: &RenderOptions,
    full: bool,
    v: [u32; 3],
) -> VoxelResult {
    let c = DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
    let tfs = &tfs[..tfs.len().min(3)];
    let (mut tau, mut sigma) = ([0.0; 3], 0.0);
    for (k, tf) in tfs.iter().enumerate() {
        (tau[k], sigma) = sample_rsc(vol, grid, tf, c);
    }
    if !full {
        return VoxelResult {
            tau,
            sigma,
            attr: 0,
            d: 0.0,
        };
    }
    let mut ct = tau.map(|t| [t; 64]);
    let mut cs = [sigma; 64];
    // The 4^3 sub-samples read the 5^3 voxels v - 2 ..= v + 2. If those are
    // all equal, every sub-sample has that value and a zero gradient, i.e.
    // the centre's tau and sigma (and round-off cannot make a constant region
    // look non-constant); if no iso surface is reachable from their value
    // range, every sub-sample has sigma = 0, as the centre has. Either way,
    // skip the 64 reconstructions.
    let vox = region_voxels(vol, v.map(i64::from));
    let lo = vox.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = vox.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let skip = hi == lo || tfs[0].transparent_over(lo, hi);
    if !skip {
        // The 4^3 reconstructions at c + (sample_offset(i), .., ..), shared
        // along each axis (filter::reconstruct_region).
        let (value, grad) = reconstruct_region(&vox);
        for s in 0..64 {
            for (k, tf) in tfs.iter().enumerate() {
                (ct[k][s], cs[s]) = tau_sigma(value[s], grad[s] / grid.ratio(), tf);
            }
        }
    }
    let hs = haar_coefficients(&cs);
    let delta = (grid.ratio() * 0.25).to_array();
    let ds = haar_derivatives(&hs, delta);
    let mut scr = is_constant(&hs, opts.rmf_tolerance);
    let mut d = f64::NEG_INFINITY;
    for (k, ct) in ct.iter().enumerate().take(tfs.len()) {
        let ht = haar_coefficients(ct);
        let dt = haar_derivatives(&ht, delta);
        // The error model the render asks for (attributes::AttributeKey);
        // the emission bound is the largest of all components'
        // (`Transfer::shade_max`).
        let dk = if opts.error_model() == ERROR_MODEL_PIXEL {
            pixel_error_measure(tau[k], sigma, &dt, &ds, tfs[k].shade_max())
        } else {
            error_measure(tau[k], sigma, &dt, &ds)
        };
        d = if k == 0 { dk } else { d.max(dk) };
        scr &= is_constant(&ht, opts.rmf_tolerance);
    }
    VoxelResult {
        tau,
        sigma,
        attr: pack_attribute(scr, d),
        d,
    }
}

/// Runs the pass over the whole volume. `full = false` computes only the
/// voxel tau/sigma that (SC)R needs. For a colour table it computes all
/// three components whichever `tf` renders (`components`).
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
    let tfs = components(tf);
    let results: Vec<VoxelResult> = (0..nx * ny * nz)
        .into_par_iter()
        .map(|i| {
            let v = [i % nx, (i / nx) % ny, i / (nx * ny)];
            attribute_voxel(vol, &grid, &tfs, opts, full, v)
        })
        .collect();
    let tau_of =
        |k: usize| -> Vec<f64> { results.iter().map(|r| norm(r.tau[k], tau_scale)).collect() };
    let voxels = VoxelTauSigma {
        dims: vol.dims,
        tau: tau_of(0),
        sigma: results.iter().map(|r| norm(r.sigma, sigma_scale)).collect(),
        tau_scale,
        sigma_scale,
    };
    let more_tau: Vec<Vec<f64>> = (1..tfs.len()).map(tau_of).collect();
    let (attr, d) = if full {
        let mut attr: Vec<u8> = results.iter().map(|r| r.attr).collect();
        let d: Vec<f32> = results.iter().map(|r| r.d as f32).collect();
        rmf_support(
            &voxels,
            &more_tau,
            &d,
            opts.error_model() == ERROR_MODEL_PIXEL,
            &mut attr,
        );
        (attr, d)
    } else {
        (Vec::new(), Vec::new())
    };
    AttributeVolume {
        voxels,
        more_tau,
        attr,
        d,
    }
}
