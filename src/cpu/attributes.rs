//! CPU mirror of `shaders/attributes.comp`: voxel tau/sigma (for (SC)R) and,
//! for the adaptive method, the attribute byte of every voxel region (its
//! RMF and log-quantised error measure, `attributes`).

use glam::DVec3;
use rayon::prelude::*;

use crate::attributes::{
    error_measure, haar_coefficients, haar_derivatives, is_constant, pack_attribute,
    pixel_error_measure,
};
use crate::cpu::{sample_rsc, VoxelTauSigma};
use crate::filter::{reconstruct_region, region_voxels};
use crate::grid::Grid;
use crate::layout::{ATTR_SCR, ERROR_MODEL_PIXEL};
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

/// The support condition of the RMF (mirrors `shaders/rmf_support.comp`): a
/// region keeps (SC)R only if the stored voxel tau/sigma of the 3^3 voxels
/// that trilinear interpolation inside it reads all equal its own (every
/// tau component: `voxels.tau` and `more_tau`). A region
/// demoted to R(SC) takes as its D(c) the largest of those 3^3 voxels:
/// its own samples are constant, so its own D is 0 and would give one
/// subinterval, while the field it now reconstructs comes from the
/// neighbours (docs/design.md, "RMF support condition").
///
/// In the per-pixel mode (`pixel_mode`) every R(SC) region takes the
/// largest D of its own and its six face neighbours': the Haar estimates
/// are local to a region's 4^3 sub-samples and miss a derivative that
/// grows just beyond them, which the neighbour's estimate sees. The whole
/// 3^3 neighbourhood covered the actual error at the same pixels (within 2
/// of 65,536) for 3-17 % more samples (docs/design.md, "Error model").
///
/// Why: Sano et al. set (SC)R where the region's own Haar coefficients vanish,
/// relying on Sec. 2.2.1's observation that (SC)R is exact where the field is
/// constant. But (SC)R at a point of the region interpolates the voxels
/// around it, and next to a surface those carry the surface's opacity: a
/// region just outside a Levoy shell, constant (zero) itself, would be given
/// up to half its neighbour's opacity. Measured on the shipped scenes at
/// 64x64, the literal rule leaves E_b = 0 at RMS 2.7 (Marschner) and 2.1
/// (jaw) against the step-0.01 reference, far worse than R(SC) at step 0.1
/// (0.16, 0.06); with this condition (SC)R is used only where it is exact,
/// which is the premise the paper states, and "any region touching a
/// non-constant tau or sigma" is R(SC).
pub fn rmf_support(
    voxels: &VoxelTauSigma,
    more_tau: &[Vec<f64>],
    d: &[f32],
    pixel_mode: bool,
    attr: &mut [u8],
) {
    let [nx, ny, nz] = voxels.dims.map(|d| d as i64);
    let index = |x: i64, y: i64, z: i64| {
        (x.clamp(0, nx - 1) + nx * (y.clamp(0, ny - 1) + ny * z.clamp(0, nz - 1))) as usize
    };
    // New attribute of every (SC)R region whose support is not constant.
    let demoted: Vec<Option<u8>> = (0..attr.len())
        .into_par_iter()
        .map(|i| {
            let scr = u32::from(attr[i]) == ATTR_SCR;
            if !scr && !pixel_mode {
                return None;
            }
            let (x, y, z) = (i as i64 % nx, (i as i64 / nx) % ny, i as i64 / (nx * ny));
            if !scr {
                // Per-pixel mode: an R(SC) region takes the largest D of
                // itself and its six face neighbours.
                let faces = [
                    (0, 0, 0),
                    (-1, 0, 0),
                    (1, 0, 0),
                    (0, -1, 0),
                    (0, 1, 0),
                    (0, 0, -1),
                    (0, 0, 1),
                ];
                let dface = faces
                    .iter()
                    .map(|&(dx, dy, dz)| d[index(x + dx, y + dy, z + dz)])
                    .fold(0.0f32, f32::max);
                return Some(pack_attribute(false, f64::from(dface)));
            }
            // An (SC)R region: demoted, with its 3^3 neighbourhood's largest
            // D, unless the voxels its trilinear support reads are its own.
            let (t0, s0) = (voxels.tau[i], voxels.sigma[i]);
            let mut same = true;
            let mut dmax = 0.0f32;
            for dz in -1..=1 {
                for dy in -1..=1 {
                    for dx in -1..=1 {
                        let j = index(x + dx, y + dy, z + dz);
                        same &= voxels.tau[j] == t0
                            && voxels.sigma[j] == s0
                            && more_tau.iter().all(|t| t[j] == t[i]);
                        dmax = dmax.max(d[j]);
                    }
                }
            }
            (!same).then(|| pack_attribute(false, f64::from(dmax)))
        })
        .collect();
    for (a, n) in attr.iter_mut().zip(demoted) {
        if let Some(n) = n {
            *a = n;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attributes::{decode_d, encode_d};

    /// A 5^3 volume whose D is 0 except at three neighbours of the centre
    /// voxel (2, 2, 2): a face neighbour (1), an edge neighbour (8) and a
    /// corner neighbour (64); sigma is 0 except at the corner neighbour.
    fn neighbours() -> (VoxelTauSigma, Vec<f32>, usize) {
        let n = 5usize;
        let at = |x: usize, y: usize, z: usize| x + n * (y + n * z);
        let mut d = vec![0.0f32; n * n * n];
        d[at(3, 2, 2)] = 1.0;
        d[at(3, 3, 2)] = 8.0;
        d[at(3, 3, 3)] = 64.0;
        let mut sigma = vec![0.0; n * n * n];
        sigma[at(3, 3, 3)] = 0.5;
        let voxels = VoxelTauSigma {
            dims: [n as u32; 3],
            tau: vec![0.0; n * n * n],
            sigma,
            tau_scale: 1.0,
            sigma_scale: 1.0,
        };
        (voxels, d, at(2, 2, 2))
    }

    /// In the per-pixel mode an R(SC) region takes the largest D of itself
    /// and its six face neighbours, not of its edge or corner neighbours;
    /// in the paper's mode it keeps its own.
    #[test]
    fn per_pixel_regions_take_their_face_neighbours_d() {
        let (voxels, d, c) = neighbours();
        for (pixel_mode, want) in [(true, 1.0), (false, 0.5)] {
            let mut attr = vec![ATTR_SCR as u8; d.len()];
            attr[c] = pack_attribute(false, 0.5);
            rmf_support(&voxels, &[], &d, pixel_mode, &mut attr);
            assert_eq!(
                decode_d(attr[c]),
                decode_d(encode_d(want)),
                "pixel mode {pixel_mode}"
            );
        }
    }

    /// A (SC)R region whose trilinear support is not constant (the corner
    /// neighbour's sigma) is demoted to R(SC) with the largest D of its
    /// whole 3^3 neighbourhood, in either mode.
    #[test]
    fn demoted_regions_take_their_3x3x3_neighbourhoods_d() {
        let (voxels, d, c) = neighbours();
        for pixel_mode in [true, false] {
            let mut attr = vec![ATTR_SCR as u8; d.len()];
            rmf_support(&voxels, &[], &d, pixel_mode, &mut attr);
            let (scr, dc) = crate::attributes::unpack_attribute(attr[c]);
            assert!(!scr, "pixel mode {pixel_mode}: demoted");
            assert_eq!(dc, decode_d(encode_d(64.0)), "pixel mode {pixel_mode}");
        }
    }
}
