//! Mirror of `shaders/scr_cells.comp`: the cell-gathered copy of the 8-bit
//! voxel tau/sigma that the constant-step (SC)R ray caster reads.
//!
//! Trilinear interpolation reads the 2^3 voxels of one cell. Stored as two
//! R8 textures those are 16 texel fetches per cell, which on llvmpipe is
//! most of an (SC)R sample's cost; gathered here, a cell is one 16-byte texel.
//! The price is memory: 16 bytes per voxel on top of the 2 of the R8 textures
//! it is made from (the paper's Table 1 counts 2 for (SC)R), which is why the gathered copy is made only for
//! constant-step (SC)R, only at R8 tau/sigma, and can be turned off
//! (`RenderOptions::scr_cells`). It changes no value: the bytes are the R8
//! textures' bytes, interpolated the same way (up to the order of the f32
//! sums).

/// The cell texel of every voxel (x fastest), as the GPU pass writes it:
/// texel (x, y, z) describes the cell whose lowest corner is voxel (x, y, z),
/// its corners clamped to the volume (so the cells on the far faces repeat
/// their last voxels). Word k (0 or 1) holds the tau bytes of the corners at
/// z + k and word 2 + k their sigma bytes; corner (x + i, y + j) is byte
/// i + 2 j (bits 8 (i + 2 j) ..), so `unpackUnorm4x8` of a word gives the
/// four corners in the (v00, v10, v01, v11) order `trilinear_coefficients`
/// takes (`scr_cells_load` in sample_scr.glsl).
pub fn gather(tau: &[u8], sigma: &[u8], dims: [u32; 3]) -> Vec<[u32; 4]> {
    let [nx, ny, nz] = dims.map(|d| d as usize);
    let at = |x: usize, y: usize, z: usize| x + nx * (y + ny * z);
    let mut out = Vec::with_capacity(nx * ny * nz);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let mut cell = [0u32; 4];
                for k in 0..2 {
                    for j in 0..2 {
                        for i in 0..2 {
                            let c = at(
                                (x + i).min(nx - 1),
                                (y + j).min(ny - 1),
                                (z + k).min(nz - 1),
                            );
                            let shift = 8 * (i + 2 * j);
                            cell[k] |= u32::from(tau[c]) << shift;
                            cell[2 + k] |= u32::from(sigma[c]) << shift;
                        }
                    }
                }
                out.push(cell);
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Written from the layout's description alone: corner (i, j, k) of cell
    /// (x, y, z) is byte i + 2 j of word k (tau) and 2 + k (sigma), clamped
    /// at the far faces; checked on a volume whose every voxel differs.
    #[test]
    fn corners_sit_where_documented() {
        let dims = [3u32, 2, 2];
        let n = 12;
        let tau: Vec<u8> = (0..n).map(|v| v as u8 + 1).collect();
        let sigma: Vec<u8> = (0..n).map(|v| 200 - v as u8).collect();
        let cells = gather(&tau, &sigma, dims);
        let idx = |x: u32, y: u32, z: u32| (x + 3 * (y + 2 * z)) as usize;
        let byte = |w: u32, b: u32| ((w >> (8 * b)) & 255) as u8;
        for (z, y, x) in [(0, 0, 0), (1, 1, 2), (0, 1, 1), (1, 0, 2)] {
            let cell = cells[idx(x, y, z)];
            for k in 0..2u32 {
                for j in 0..2u32 {
                    for i in 0..2u32 {
                        let c = idx((x + i).min(2), (y + j).min(1), (z + k).min(1));
                        let b = i + 2 * j;
                        assert_eq!(
                            byte(cell[k as usize], b),
                            tau[c],
                            "tau ({x},{y},{z}) corner ({i},{j},{k})"
                        );
                        assert_eq!(
                            byte(cell[2 + k as usize], b),
                            sigma[c],
                            "sigma ({x},{y},{z}) corner ({i},{j},{k})"
                        );
                    }
                }
            }
        }
        // Two cells written out by hand: cell (1, 0, 0) has corners at voxel
        // indices 1, 2, 4, 5 (z = 0) and 7, 8, 10, 11 (z = 1), tau = index + 1,
        // sigma = 200 - index; the last cell repeats the last voxel.
        assert_eq!(
            cells[1],
            [0x0605_0302, 0x0c0b_0908, 0xc3c4_c6c7, 0xbdbe_c0c1]
        );
        assert_eq!(
            cells[n - 1],
            [0x0c0c_0c0c, 0x0c0c_0c0c, 0xbdbd_bdbd, 0xbdbd_bdbd]
        );
    }
}
