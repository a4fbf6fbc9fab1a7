//! CPU mirror of `shaders/rmf_support.comp`, the attribute pass's second
//! dispatch: the support condition of the RMF.

use rayon::prelude::*;

use crate::attributes::pack_attribute;
use crate::cpu::sample_scr::VoxelTauSigma;
use crate::layout::ATTR_SCR;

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
