//! Bricks: boxes of voxel regions that a render is cut into. Two uses:
//! a part of `render --brick i/N` (a slab along the index axis most
//! aligned with the view, composited by `precast composite`), and a brick
//! of a bricked render on one device (`grid`, `view_order`, `screen_rect`;
//! `gpu::renderer::bricked`). Either way a brick integrates exactly the
//! samples of the whole render that fall in it, so bricks composite (in
//! each ray's front-to-back order) to the whole render.
//!
//! - Constant step: the whole chord's subintervals stay where they are
//!   (anchored to the ray, not to the brick); a brick takes the
//!   subintervals whose midpoints lie in it (`Brick::sample_range`), so the
//!   bricks partition the samples.
//! - Adaptive: brick faces are region faces; a brick integrates only its
//!   own regions of the whole walk (`contains_cell`), so its segments are
//!   the whole walk's, bit for bit.
//!
//! A `--brick` part cannot know the opacity in front of it, so parts render
//! without early ray termination, and the per-pixel mode (whose budget
//! follows the transmittance in front of each segment) is refused for
//! them; a bricked render carries that transmittance from brick to brick
//! instead. Compositing front to back (`composite`): `I = I_front +
//! T_front I_back`, `T = T_front T_back` (the "over" operator on
//! premultiplied intensity; associative), in the order of each part's
//! first sample along the ray.

use glam::DVec3;

use crate::batch::Shard;

/// A box of voxel regions: indices `lo[a] .. hi[a]` along each axis a. A
/// part of `render --brick i/N` is a slab (the whole volume along two axes);
/// a brick of a bricked render ([`grid`]) is cut along all three.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Brick {
    pub lo: [u32; 3],
    pub hi: [u32; 3],
    /// Regions of the volume per axis.
    pub dims: [u32; 3],
}

/// The index-space axis most aligned with `forward`.
fn main_axis(forward: DVec3) -> usize {
    let f = forward.abs();
    if f.x >= f.y && f.x >= f.z {
        0
    } else if f.y >= f.z {
        1
    } else {
        2
    }
}

/// Cut `i` of `count` equal shares of `n` (the last taking the remainder).
fn cut(n: u32, count: u32, i: u32) -> u32 {
    (u64::from(i) * u64::from(n) / u64::from(count)) as u32
}

impl Brick {
    /// The whole volume as one brick.
    pub fn whole(dims: [u32; 3]) -> Brick {
        Brick {
            lo: [0; 3],
            hi: dims,
            dims,
        }
    }

    /// Part `part.index` of `part.count` along the index-space axis most
    /// aligned with `forward` (the view direction in index space): equal
    /// shares of the regions, the last taking the remainder.
    pub fn of(dims: [u32; 3], forward: DVec3, part: Shard) -> Result<Brick, String> {
        let axis = main_axis(forward);
        let n = dims[axis];
        if part.count > n {
            return Err(format!(
                "{} parts of a volume {n} regions deep along axis {axis}: at most {n}",
                part.count
            ));
        }
        let mut b = Brick::whole(dims);
        b.lo[axis] = cut(n, part.count, part.index);
        b.hi[axis] = cut(n, part.count, part.index + 1);
        Ok(b)
    }

    /// Part `part` of `volume` for `camera`: [`Brick::of`] along the view
    /// direction in index space (world direction over the spacing).
    pub fn for_view(
        volume: &crate::source::VolumeSource,
        camera: &crate::camera::Camera,
        part: Shard,
    ) -> Result<Brick, String> {
        let forward = camera.basis().forward / DVec3::from_array(volume.spacing());
        Brick::of(volume.dims(), forward, part)
    }

    /// Regions per axis.
    pub fn extent(&self) -> [u32; 3] {
        [0, 1, 2].map(|a| self.hi[a] - self.lo[a])
    }

    /// The box's faces in index coordinates per axis (`lo`, `hi`), unbounded
    /// at the volume's own faces (so no sample near them is lost to
    /// rounding).
    pub fn faces(&self) -> ([f64; 3], [f64; 3]) {
        let lo = [0, 1, 2].map(|a| {
            if self.lo[a] == 0 {
                f64::NEG_INFINITY
            } else {
                f64::from(self.lo[a]) - 0.5
            }
        });
        let hi = [0, 1, 2].map(|a| {
            if self.hi[a] >= self.dims[a] {
                f64::INFINITY
            } else {
                f64::from(self.hi[a]) - 0.5
            }
        });
        (lo, hi)
    }

    /// Whether region `cell` is the brick's.
    pub fn contains_cell(&self, cell: [i32; 3]) -> bool {
        (0..3).all(|a| cell[a] >= self.lo[a] as i32 && cell[a] < self.hi[a] as i32)
    }

    /// The subintervals `k0 .. k1` of a chord (origin `o` at its entry,
    /// direction `d`, `n` subintervals of length `h`) whose midpoints lie
    /// in the box: on a line the box is the intersection of three slabs,
    /// so this is the intersection of their [`sample_range`]s.
    pub fn sample_range(&self, o: DVec3, d: DVec3, h: f64, n: u32) -> (u32, u32) {
        let (lo, hi) = self.faces();
        let (mut k0, mut k1) = (0, n);
        for a in 0..3 {
            let (a0, a1) = sample_range(o[a], d[a], h, n, (lo[a], hi[a]));
            k0 = k0.max(a0);
            k1 = k1.min(a1);
        }
        (k0, k1.max(k0))
    }

    /// The voxels the passes read for this brick's regions: the box grown
    /// by `layout::GHOST` layers (clamped to the volume), as `(lo, hi)`
    /// with `hi` exclusive.
    pub fn voxel_box(&self) -> ([u32; 3], [u32; 3]) {
        let g = crate::layout::GHOST;
        let lo = [0, 1, 2].map(|a| self.lo[a].saturating_sub(g));
        let hi = [0, 1, 2].map(|a| (self.hi[a] + g).min(self.dims[a]));
        (lo, hi)
    }
}

/// The bricks of a `counts[0] x counts[1] x counts[2]` grid over a volume
/// of `dims` regions (equal shares per axis, the last taking the
/// remainder), x fastest. Every count must be in `1 ..= dims`. CPU only:
/// the host plans the bricks.
pub fn grid(dims: [u32; 3], counts: [u32; 3]) -> Vec<Brick> {
    grid_in(&Brick::whole(dims), counts)
}

/// [`grid`] over the regions of `area` (a part of `render --brick`, or the
/// whole volume). Every count must be in `1 ..= area.extent()`. CPU only.
pub fn grid_in(area: &Brick, counts: [u32; 3]) -> Vec<Brick> {
    let ext = area.extent();
    let mut out = Vec::new();
    for k in 0..counts[2] {
        for j in 0..counts[1] {
            for i in 0..counts[0] {
                let idx = [i, j, k];
                let lo = [0, 1, 2].map(|a| area.lo[a] + cut(ext[a], counts[a], idx[a]));
                let hi = [0, 1, 2].map(|a| area.lo[a] + cut(ext[a], counts[a], idx[a] + 1));
                out.push(Brick {
                    lo,
                    hi,
                    dims: area.dims,
                });
            }
        }
    }
    out
}

/// Orders a brick grid front to back for every ray of a view: with `eye`
/// the eye in index coordinates (perspective) or `None` and `forward` the
/// view direction in index space (orthographic), a brick's key is the sum
/// over axes of how many slabs lie between it and the eye's slab (for
/// parallel rays, how far along the rays' direction it is). A ray moves
/// monotonically in each axis's slab index, away from the eye's, so every
/// brick it meets after another has a strictly larger key: sorting by key
/// is a visibility order for all pixels at once, which is what lets a
/// bricked render carry each pixel's accumulation from brick to brick.
/// CPU only: the host orders the passes.
pub fn view_order(bricks: &mut [Brick], eye: Option<DVec3>, forward: DVec3) {
    let key = |b: &Brick| -> i64 {
        (0..3)
            .map(|a| {
                let (lo, hi) = (i64::from(b.lo[a]), i64::from(b.hi[a]));
                match eye {
                    Some(e) => {
                        // Region index of the eye's position (-1 or dims
                        // outside): the eye's slab contains it.
                        let c = (e[a] + 0.5).floor().clamp(-1.0, f64::from(b.dims[a])) as i64;
                        if c < lo {
                            lo - c
                        } else if c >= hi {
                            c - hi + 1
                        } else {
                            0
                        }
                    }
                    None if forward[a] > 0.0 => lo,
                    None if forward[a] < 0.0 => i64::from(b.dims[a]) - hi,
                    None => 0,
                }
            })
            .sum()
    };
    bricks.sort_by_key(key);
}

/// The pixels `[x0, x1) x [y0, y1)` of a `width` x `height` image whose
/// rays can meet `brick` (the screen rectangle of its 8 corners, grown by
/// 2 pixels for the f32 rays of the shaders), `None` if none can; the whole
/// image when a corner is not in front of a perspective eye. Pixels outside
/// it are left as they are, so it only saves work. CPU only: it picks the
/// tiles a brick's pass dispatches.
pub fn screen_rect(
    camera: &crate::camera::Camera,
    grid: &crate::grid::Grid,
    brick: &Brick,
    width: u32,
    height: u32,
) -> Option<[u32; 4]> {
    use crate::camera::Projection;
    let b = camera.basis();
    let spacing = grid.spacing;
    let centre = grid.centre();
    let whole = Some([0, 0, width, height]);
    let aspect = f64::from(width) / f64::from(height);
    let (mut x0, mut y0, mut x1, mut y1) = (
        f64::INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NEG_INFINITY,
    );
    for k in 0..8 {
        let idx = DVec3::new(
            f64::from(if k & 1 == 0 { brick.lo[0] } else { brick.hi[0] }) - 0.5,
            f64::from(if k & 2 == 0 { brick.lo[1] } else { brick.hi[1] }) - 0.5,
            f64::from(if k & 4 == 0 { brick.lo[2] } else { brick.hi[2] }) - 0.5,
        );
        let rel = (idx - centre) * spacing - camera.eye;
        let (sx, sy) = match camera.projection {
            Projection::Orthographic { height: h } => {
                (rel.dot(b.right) / (0.5 * h), rel.dot(b.up) / (0.5 * h))
            }
            Projection::Perspective { fov_y } => {
                let z = rel.dot(b.forward);
                if z <= 1e-6 * rel.length().max(1e-300) {
                    return whole;
                }
                let k = (0.5 * fov_y.to_radians()).tan();
                (rel.dot(b.right) / (z * k), rel.dot(b.up) / (z * k))
            }
        };
        // camera::screen inverted: pixel centres are at integer + 1/2.
        let px = (sx / aspect + 1.0) * 0.5 * f64::from(width) - 0.5;
        let py = (1.0 - sy) * 0.5 * f64::from(height) - 0.5;
        x0 = x0.min(px);
        x1 = x1.max(px);
        y0 = y0.min(py);
        y1 = y1.max(py);
    }
    let lo = |v: f64, n: u32| (v.floor() - 2.0).clamp(0.0, f64::from(n)) as u32;
    let hi = |v: f64, n: u32| (v.ceil() + 3.0).clamp(0.0, f64::from(n)) as u32;
    let r = [lo(x0, width), lo(y0, height), hi(x1, width), hi(y1, height)];
    (r[2] > r[0] && r[3] > r[1]).then_some(r)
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

/// Whole images of parts composited pixel by pixel ([`composite`]): each
/// part as its (intensity, transmittance, entry) planes, all of one
/// length; the composited intensity and transmittance per pixel. CPU only.
pub fn composite_planes(parts: &[[&[f32]; 3]]) -> (Vec<f64>, Vec<f64>) {
    let n = parts.first().map_or(0, |p| p[0].len());
    let (mut image, mut trans) = (Vec::with_capacity(n), Vec::with_capacity(n));
    let mut px = Vec::with_capacity(parts.len());
    for i in 0..n {
        px.clear();
        px.extend(parts.iter().map(|p| PartPixel {
            intensity: f64::from(p[0][i]),
            transmittance: f64::from(p[1][i]),
            entry: f64::from(p[2][i]),
        }));
        let (v, t) = composite(&mut px);
        image.push(v);
        trans.push(t);
    }
    (image, trans)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every region lies in exactly one brick, and every subinterval of a
    /// chord (both directions, axis-parallel and oblique) in exactly one,
    /// its midpoint inside it: for the slabs of `--brick i/N` and for the
    /// 3D grids of a bricked render.
    #[test]
    fn bricks_partition_regions_and_samples() {
        let dims = [10, 7, 33];
        let mut layouts: Vec<Vec<Brick>> = (1..6u32)
            .map(|count| {
                (0..count)
                    .map(|index| {
                        Brick::of(dims, DVec3::new(0.1, -0.2, -0.9), Shard { index, count })
                            .unwrap()
                    })
                    .collect()
            })
            .collect();
        for s in &layouts {
            assert!(s
                .iter()
                .all(|b| b.lo[..2] == [0, 0] && b.hi[..2] == [10, 7]));
        }
        layouts.push(grid(dims, [2, 2, 2]));
        layouts.push(grid(dims, [3, 1, 5]));
        layouts.push(grid(dims, [10, 7, 1]));
        for bricks in &layouts {
            for z in 0..33 {
                for y in 0..7 {
                    for x in 0..10 {
                        let owners = bricks.iter().filter(|b| b.contains_cell([x, y, z])).count();
                        assert_eq!(owners, 1, "{x} {y} {z} in {} bricks", bricks.len());
                    }
                }
            }
            let rays = [
                (DVec3::new(-0.5, 3.0, -0.5), DVec3::new(0.3, 0.05, 0.7)),
                (DVec3::new(9.5, 6.5, 32.5), DVec3::new(-0.4, -0.2, -0.3)),
                (DVec3::new(4.0, 2.0, 0.0), DVec3::new(1e-9, 0.0, 1.0)),
                (DVec3::new(7.25, 4.5, 3.0), DVec3::new(0.0, 0.0, 0.0)),
                (DVec3::new(0.0, -0.5, 16.5), DVec3::new(0.0, 1.0, 0.0)),
            ];
            for (o, d) in rays {
                let (n, h) = (97u32, 0.337);
                let mut seen = vec![0; n as usize];
                for b in bricks {
                    let (k0, k1) = b.sample_range(o, d, h, n);
                    let (lo, hi) = b.faces();
                    for k in k0..k1 {
                        seen[k as usize] += 1;
                        // The midpoint lies in the box (up to rounding at a
                        // face).
                        let x = o + d * (f64::from(k) + 0.5) * h;
                        for a in 0..3 {
                            assert!(
                                x[a] >= lo[a] - 1e-9 && x[a] < hi[a] + 1e-9,
                                "{x} {lo:?} {hi:?}"
                            );
                        }
                    }
                }
                assert!(seen.iter().all(|&s| s == 1), "{o} {d}: {seen:?}");
            }
        }
        assert!(Brick::of([4, 4, 4], DVec3::X, Shard { index: 0, count: 5 }).is_err());
    }

    /// A brick's voxel box holds every voxel the passes read for its
    /// regions (`layout::GHOST` layers) and no voxel outside the volume.
    #[test]
    fn voxel_boxes_hold_the_ghost_layers() {
        let dims = [9, 5, 12];
        for b in grid(dims, [3, 2, 4]) {
            let (lo, hi) = b.voxel_box();
            for a in 0..3 {
                assert!(hi[a] <= dims[a]);
                assert_eq!(lo[a], b.lo[a].saturating_sub(crate::layout::GHOST));
                assert_eq!(hi[a], (b.hi[a] + crate::layout::GHOST).min(dims[a]));
            }
        }
    }

    /// `view_order` is front to back along every ray: walking rays from
    /// eyes inside and outside the volume (and parallel rays), the bricks
    /// met come in increasing position of the order.
    #[test]
    fn view_order_is_front_to_back_for_every_ray() {
        let dims = [12, 9, 10];
        let views: [(Option<DVec3>, DVec3); 5] = [
            (Some(DVec3::new(5.2, 4.1, 4.7)), DVec3::Z),
            (
                Some(DVec3::new(-20.0, 30.0, 4.0)),
                DVec3::new(1.0, -1.0, 0.0),
            ),
            (
                Some(DVec3::new(11.6, -0.4, 40.0)),
                DVec3::new(0.0, 0.0, -1.0),
            ),
            (None, DVec3::new(0.3, -0.5, 0.8)),
            (None, DVec3::new(-1.0, 0.0, 0.0)),
        ];
        for (eye, forward) in views {
            let mut bricks = grid(dims, [3, 2, 2]);
            view_order(&mut bricks, eye, forward);
            let rank = |c: [i32; 3]| bricks.iter().position(|b| b.contains_cell(c));
            // Rays through a fan of directions around the view.
            for k in 0..200 {
                let u = f64::from(k) * 0.7137;
                let d = match eye {
                    Some(_) => {
                        DVec3::new(u.sin(), (1.3 * u).cos(), (0.7 * u).sin() + 0.1).normalize()
                    }
                    None => forward.normalize(),
                };
                let o = match eye {
                    Some(e) => e,
                    None => {
                        DVec3::new(5.5, 4.0, 4.5) - 40.0 * d
                            + DVec3::new((2.0 * u).sin(), u.cos(), 0.0) * 4.0
                    }
                };
                let mut last = None;
                let mut t = 0.0;
                while t < 120.0 {
                    let p = o + d * t;
                    let c = [0, 1, 2].map(|a| (p[a] + 0.5).floor() as i32);
                    if let Some(r) = rank(c) {
                        assert!(
                            last.is_none_or(|l| r >= l),
                            "{eye:?} {d}: brick {r} after {last:?}"
                        );
                        last = Some(r);
                    }
                    t += 0.01;
                }
            }
        }
    }

    /// Every pixel whose ray (camera::Camera::ray, grid::Grid::index_ray)
    /// has a sample in a brick lies in the brick's screen rectangle, in
    /// perspective and orthographic views, from outside and inside the
    /// volume.
    #[test]
    fn screen_rects_hold_every_pixel_that_meets_the_brick() {
        use crate::camera::{Camera, Projection};
        let grid = crate::grid::Grid::new([20, 16, 12], [1.0, 1.5, 2.0]);
        let cams = [
            Camera {
                eye: DVec3::new(40.0, -30.0, 25.0),
                target: DVec3::ZERO,
                up: DVec3::Z,
                projection: Projection::Perspective { fov_y: 35.0 },
                mirrored: false,
            },
            Camera {
                eye: DVec3::new(2.0, 1.0, 0.5),
                target: DVec3::new(10.0, 3.0, -2.0),
                up: DVec3::Z,
                projection: Projection::Perspective { fov_y: 90.0 },
                mirrored: false,
            },
            Camera {
                eye: DVec3::new(-30.0, 5.0, 10.0),
                target: DVec3::ZERO,
                up: DVec3::Z,
                projection: Projection::Orthographic { height: 40.0 },
                mirrored: false,
            },
        ];
        let (w, h) = (48u32, 36u32);
        for cam in &cams {
            for b in grid_bricks(&grid) {
                let rect = screen_rect(cam, &grid, &b, w, h);
                for py in 0..h {
                    for px in 0..w {
                        let (o, d) = cam.ray(px, py, w, h);
                        let (o, d) = grid.index_ray(o, d);
                        let Some((t0, t1)) = crate::grid::ray_box(o, d, grid.dims_f()) else {
                            continue;
                        };
                        let n = ((t1 - t0) / 0.05).ceil() as u32;
                        let (k0, k1) = b.sample_range(o + d * t0, d, (t1 - t0) / f64::from(n), n);
                        if k1 > k0 {
                            let r = rect.expect("a brick with samples has a rectangle");
                            assert!(
                                px >= r[0] && px < r[2] && py >= r[1] && py < r[3],
                                "{px},{py} outside {r:?} for {b:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    fn grid_bricks(g: &crate::grid::Grid) -> Vec<Brick> {
        grid(g.dims, [3, 2, 2])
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
