//! Rendering a volume in parts: brick group i of N is a slab of voxel
//! regions along the index axis most aligned with the view, and each part
//! integrates exactly the samples of the whole render that fall in it, so
//! the parts composite (in each ray's front-to-back order) to the whole
//! render up to f32 rounding.
//!
//! - Constant step: the whole chord's subintervals stay where they are
//!   (anchored to the ray, not to the slab); a part takes the subintervals
//!   whose midpoints lie in its slab (`sample_range`), so the parts
//!   partition the samples.
//! - Adaptive: slab faces are region faces; a part walks the whole chord
//!   and integrates only its slab's regions (`contains_cell`), so its
//!   segments are the whole walk's, bit for bit.
//!
//! A part cannot know the opacity in front of it, so parts render without
//! early ray termination, and the per-pixel mode (whose budget follows the
//! transmittance in front of each segment) is refused. Compositing front to
//! back (`composite`): `I = I_front + T_front I_back`, `T = T_front
//! T_back` (the "over" operator on premultiplied intensity; associative),
//! in the order of each part's first sample along the ray.

use glam::DVec3;

use crate::batch::Shard;

/// A slab of voxel regions: indices `cells[0] .. cells[1]` along `axis`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Brick {
    pub axis: usize,
    pub cells: [u32; 2],
    /// Region count along the axis (the volume's).
    pub extent: u32,
}

impl Brick {
    /// Part `part.index` of `part.count` along the index-space axis most
    /// aligned with `forward` (the view direction in index space): equal
    /// shares of the regions, the last taking the remainder.
    pub fn of(dims: [u32; 3], forward: DVec3, part: Shard) -> Result<Brick, String> {
        let f = forward.abs();
        let axis = if f.x >= f.y && f.x >= f.z {
            0
        } else if f.y >= f.z {
            1
        } else {
            2
        };
        let n = dims[axis];
        if part.count > n {
            return Err(format!(
                "{} parts of a volume {n} regions deep along axis {axis}: at most {n}",
                part.count
            ));
        }
        let cut = |i: u32| (u64::from(i) * u64::from(n) / u64::from(part.count)) as u32;
        Ok(Brick {
            axis,
            cells: [cut(part.index), cut(part.index + 1)],
            extent: n,
        })
    }

    /// Part `part` of `volume` for `camera`: [`Brick::of`] along the view
    /// direction in index space (world direction over the spacing).
    pub fn for_view(
        volume: &crate::volume::Volume,
        camera: &crate::camera::Camera,
        part: Shard,
    ) -> Result<Brick, String> {
        let forward = camera.basis().forward / DVec3::from_array(volume.spacing);
        Brick::of(volume.dims, forward, part)
    }

    /// The slab's faces in index coordinates along the axis, unbounded at
    /// the volume's own faces (so no sample near them is lost to rounding).
    pub fn faces(&self) -> (f64, f64) {
        let lo = if self.cells[0] == 0 {
            f64::NEG_INFINITY
        } else {
            f64::from(self.cells[0]) - 0.5
        };
        let hi = if self.cells[1] >= self.extent {
            f64::INFINITY
        } else {
            f64::from(self.cells[1]) - 0.5
        };
        (lo, hi)
    }

    /// Whether region `cell` is the slab's.
    pub fn contains_cell(&self, cell: [i32; 3]) -> bool {
        let c = cell[self.axis];
        c >= self.cells[0] as i32 && c < self.cells[1] as i32
    }
}

/// The subintervals `k0 .. k1` of a chord (origin `o` at its entry,
/// direction `d`, `n` subintervals of length `h`) whose midpoints, at
/// `o + d (k + 1/2) h`, lie in the slab. Neighbouring slabs share a face
/// value, so they split the samples between them exactly.
pub fn sample_range(o: f64, d: f64, h: f64, n: u32, faces: (f64, f64)) -> (u32, u32) {
    let (lo, hi) = faces;
    if d == 0.0 {
        return if o >= lo && o < hi { (0, n) } else { (0, 0) };
    }
    // The (fractional) subinterval whose midpoint is at coordinate x.
    let at = |x: f64| (x - o) / (d * h) - 0.5;
    let clamp = |k: f64| k.clamp(0.0, f64::from(n)) as u32;
    let (k0, k1) = if d > 0.0 {
        (clamp(at(lo).ceil()), clamp(at(hi).ceil()))
    } else {
        (clamp(at(hi).floor() + 1.0), clamp(at(lo).floor() + 1.0))
    };
    (k0, k1.max(k0))
}

/// One part's pixel: premultiplied intensity, transmittance, and the ray
/// parameter of its first sample (infinite if it has none).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PartPixel {
    pub intensity: f64,
    pub transmittance: f64,
    pub entry: f64,
}

/// The parts of one pixel composited front to back (by entry). CPU only:
/// `precast composite` runs it on the parts' images.
pub fn composite(parts: &mut [PartPixel]) -> (f64, f64) {
    parts.sort_by(|a, b| a.entry.total_cmp(&b.entry));
    parts.iter().fold((0.0, 1.0), |(i, t), p| {
        (i + t * p.intensity, t * p.transmittance)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slabs_partition_regions_and_samples() {
        let dims = [10, 7, 33];
        for count in 1..6u32 {
            let bricks: Vec<Brick> = (0..count)
                .map(|index| {
                    Brick::of(dims, DVec3::new(0.1, -0.2, -0.9), Shard { index, count }).unwrap()
                })
                .collect();
            assert!(bricks.iter().all(|b| b.axis == 2));
            // Regions: each z in exactly one brick.
            for z in 0..33 {
                let owners = bricks.iter().filter(|b| b.contains_cell([0, 0, z])).count();
                assert_eq!(owners, 1, "{count} {z}");
            }
            // Samples along rays both ways: each in exactly one brick.
            for (o, d) in [(-0.5, 0.7), (32.5, -0.3), (4.0, 1e-9), (7.25, 0.0)] {
                let (n, h) = (97u32, 0.337);
                let mut seen = vec![0; n as usize];
                for b in &bricks {
                    let (k0, k1) = sample_range(o, d, h, n, b.faces());
                    for k in k0..k1 {
                        seen[k as usize] += 1;
                        // The midpoint lies in the slab (up to rounding at
                        // a face).
                        let x = o + d * (f64::from(k) + 0.5) * h;
                        let (lo, hi) = b.faces();
                        assert!(x >= lo - 1e-9 && x < hi + 1e-9, "{x} {lo} {hi}");
                    }
                }
                assert!(seen.iter().all(|&s| s == 1), "{count} {o} {d}: {seen:?}");
            }
        }
        assert!(Brick::of([4, 4, 4], DVec3::X, Shard { index: 0, count: 5 }).is_err());
    }

    #[test]
    fn composite_is_over_in_entry_order() {
        let a = PartPixel {
            intensity: 10.0,
            transmittance: 0.5,
            entry: 1.0,
        };
        let b = PartPixel {
            intensity: 4.0,
            transmittance: 0.25,
            entry: 5.0,
        };
        let none = PartPixel {
            intensity: 0.0,
            transmittance: 1.0,
            entry: f64::INFINITY,
        };
        // In any input order: 10 + 0.5 * 4, T = 0.125.
        assert_eq!(composite(&mut [b, none, a]), (12.0, 0.125));
        assert_eq!(composite(&mut [a, b]), (12.0, 0.125));
    }
}
