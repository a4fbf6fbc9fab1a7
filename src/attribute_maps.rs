//! Views of an attribute volume for people (`precast attributes`): the RRL
//! histogram at an E_b and bit count (the paper's mode), how many regions
//! (SC)R reconstructs and how many of those hold anything, and 8-bit slice
//! images of RRL, RMF and D(c).

use crate::attributes::unpack_attribute;
use crate::subdivision::rrl_table;

/// Counts over every voxel region of an attribute volume.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct AttributeSummary {
    /// Regions per RRL, 0 ..= 2^bits - 1.
    pub rrl_histogram: Vec<u64>,
    /// Regions whose RMF is (SC)R.
    pub scr_regions: u64,
    /// Of those, the regions whose voxel tau or sigma is non-zero (the
    /// others are empty, and the adaptive ray caster skips them).
    pub nonempty_scr_regions: u64,
    pub regions: u64,
}

impl AttributeSummary {
    /// Summarises attribute bytes `attr` at the RRLs of error bound `eb`
    /// and `bits` bits; `filled[i]` says whether region i's voxel tau or
    /// sigma is non-zero.
    pub fn of(attr: &[u8], filled: &[bool], eb: f64, bits: u32) -> AttributeSummary {
        let levels = 1usize << bits;
        let table = rrl_table(eb, bits);
        let mut s = AttributeSummary {
            rrl_histogram: vec![0; levels],
            scr_regions: 0,
            nonempty_scr_regions: 0,
            regions: attr.len() as u64,
        };
        for (&a, &f) in attr.iter().zip(filled) {
            let (scr, _) = unpack_attribute(a);
            s.rrl_histogram[usize::from(table[a as usize]).min(levels - 1)] += 1;
            s.scr_regions += scr as u64;
            s.nonempty_scr_regions += (scr && f) as u64;
        }
        s
    }

    /// Percentage of regions, for printing.
    pub fn percent(&self, count: u64) -> f64 {
        100.0 * count as f64 / self.regions.max(1) as f64
    }
}

/// Per voxel: is its stored tau or sigma non-zero?
pub fn holds_something<T: Copy + Default + PartialEq>(tau: &[T], sigma: &[T]) -> Vec<bool> {
    let zero = T::default();
    tau.iter()
        .zip(sigma)
        .map(|(&t, &s)| t != zero || s != zero)
        .collect()
}

/// Slice `z` (of `nx` x `ny` voxels) of the RRL at `eb` and `bits`, scaled
/// so 2^bits - 1 is white.
pub fn rrl_slice(attr: &[u8], [nx, ny]: [u32; 2], z: u32, eb: f64, bits: u32) -> Vec<u8> {
    let top = ((1u32 << bits) - 1).max(1) as f64;
    let table = rrl_table(eb, bits);
    slice(attr, nx, ny, z)
        .iter()
        .map(|&a| (f64::from(table[a as usize]) / top * 255.0).round() as u8)
        .collect()
}

/// Slice `z` of the RMF: white where (SC)R reconstructs.
pub fn rmf_slice(attr: &[u8], [nx, ny]: [u32; 2], z: u32) -> Vec<u8> {
    slice(attr, nx, ny, z)
        .iter()
        .map(|&a| if unpack_attribute(a).0 { 255 } else { 0 })
        .collect()
}

/// Slice `z` of D(c) on a log scale over four decades below the volume's
/// largest D (black: 0 or below the range).
pub fn d_slice(d: &[f32], [nx, ny]: [u32; 2], z: u32) -> Vec<u8> {
    let dmax = d
        .iter()
        .copied()
        .fold(0.0f32, f32::max)
        .max(f32::MIN_POSITIVE);
    slice(d, nx, ny, z)
        .iter()
        .map(|&v| {
            if v <= 0.0 {
                0
            } else {
                ((1.0 + (v / dmax).log10() / 4.0).clamp(0.0, 1.0) * 255.0).round() as u8
            }
        })
        .collect()
}

fn slice<T>(v: &[T], nx: u32, ny: u32, z: u32) -> &[T] {
    let plane = (nx * ny) as usize;
    let off = z as usize * plane;
    &v[off.min(v.len())..(off + plane).min(v.len())]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attributes::pack_attribute;

    #[test]
    fn summary_and_slices() {
        // D = 24 is level 0 at E_b = 1 (24 <= 24 * 2^0); D = 100 is stored
        // as 104 and is above 24 * 2^2, the top level 3 of 2 bits.
        let attr = [
            pack_attribute(true, 0.0),
            pack_attribute(false, 24.0),
            pack_attribute(true, 3.0),
            pack_attribute(false, 100.0),
        ];
        let filled = [true, true, false, false];
        let s = AttributeSummary::of(&attr, &filled, 1.0, 2);
        assert_eq!(s.rrl_histogram, vec![3, 0, 0, 1]);
        assert_eq!(
            (s.scr_regions, s.nonempty_scr_regions, s.regions),
            (2, 1, 4)
        );
        assert_eq!(s.percent(1), 25.0);
        assert_eq!(rrl_slice(&attr, [2, 1], 1, 1.0, 2), vec![0, 255]);
        assert_eq!(rmf_slice(&attr, [2, 1], 0), vec![255, 0]);
        let d = [0.0f32, 1.0, 1e-3, 1e-5];
        assert_eq!(d_slice(&d, [4, 1], 0), vec![0, 255, 64, 0]);
        assert_eq!(holds_something(&[0u8, 1], &[0u8, 0]), vec![false, true]);
    }
}
