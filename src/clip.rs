//! Clipping: an axis-aligned box and up to `layout::MAX_CLIP_PLANES`
//! half-spaces, in world coordinates (the scene's `[clip]` table).
//!
//! Every caster integrates each ray over its chord through the volume box
//! (`grid`); clipping cuts that chord and nothing else. The constant-step
//! casters divide the cut chord into equal subintervals as they divide the
//! whole one, and the adaptive walk starts and ends inside it (its first and
//! last voxel segments are the parts of their regions that lie inside), so
//! every method integrates exactly the clipped part of the ray. The
//! classification is unchanged: a cut face shows what the transfer function
//! gives there (as VTK's clipping planes on a volume mapper do), and the
//! attribute textures do not depend on the clip (moving it never reruns the
//! attribute pass).
//!
//! The cut is done in index space, where the box stays axis-aligned (index
//! and world axes differ only by a scale and a shift) and a plane stays a
//! plane. `shaders/include/clip.glsl` mirrors [`clip_chord`].

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::grid::{ray_slab, Grid};
use crate::orientation::Placement;
use crate::params::layout::MAX_CLIP_PLANES;

/// A clip plane: the half-space on the side its normal points to is kept,
/// `(p - point) . normal >= 0`.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ClipPlane {
    pub normal: [f64; 3],
    pub point: [f64; 3],
}

/// What a render keeps of the volume: the part inside the box (either
/// corner may be left out: unbounded on that side) and on the kept side of
/// every plane. The default keeps everything.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct Clip {
    /// Lower corner of the clip box, world units.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<[f64; 3]>,
    /// Upper corner of the clip box, world units.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<[f64; 3]>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub plane: Vec<ClipPlane>,
}

/// The clip in index space, cut to the volume box: a ray integrates over
/// the part of its chord where `lo <= p <= hi` and `n . p >= c` for every
/// plane `(n, c)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Bounds {
    pub lo: DVec3,
    pub hi: DVec3,
    pub planes: Vec<(DVec3, f64)>,
    /// A brick part integrates only its slab's samples of the chord
    /// (`brick`); not a cut.
    pub brick: Option<crate::brick::Brick>,
}

impl Bounds {
    /// The whole volume box `[-1/2, n - 1/2]^3` (no clip).
    pub fn volume(dims: DVec3) -> Bounds {
        Bounds {
            lo: DVec3::splat(-0.5),
            hi: dims - 0.5,
            planes: Vec::new(),
            brick: None,
        }
    }
}

fn finite(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

impl Clip {
    /// The same clip in the space `p` maps to (a scene's patient-space
    /// clip in the world, or back). Planes map as planes. A box maps to a
    /// box only when the map is a signed permutation of the axes (an
    /// axis-aligned orientation: flips and permutations); for an oblique
    /// one it is refused, since the box is no longer axis-aligned (clip
    /// planes serve there). A side left out stays unbounded, carried as
    /// `±f64::MAX` where the other sides of its corner are given.
    pub fn placed(&self, p: &Placement) -> Result<Clip, String> {
        let plane = self
            .plane
            .iter()
            .map(|q| ClipPlane {
                normal: p.vector(DVec3::from_array(q.normal)).to_array(),
                point: p.point(DVec3::from_array(q.point)).to_array(),
            })
            .collect();
        if self.min.is_none() && self.max.is_none() {
            return Ok(Clip {
                min: None,
                max: None,
                plane,
            });
        }
        // Where each output axis comes from: the input axis and the sign.
        let mut from = [(0usize, 1.0f64); 3];
        for (b, f) in from.iter_mut().enumerate() {
            let row = p.rot.row(b);
            let a = (0..3)
                .max_by(|&i, &j| row[i].abs().total_cmp(&row[j].abs()))
                .unwrap_or(b);
            if (row[a].abs() - 1.0).abs() > 1e-6 {
                return Err(
                    "a clip box in patient space needs an axis-aligned volume (its index axes \
                     along patient axes); this volume is oblique: use clip planes"
                        .to_string(),
                );
            }
            *f = (a, row[a].signum());
        }
        let big = f64::MAX;
        let lo_in = self.min.unwrap_or([-big; 3]);
        let hi_in = self.max.unwrap_or([big; 3]);
        let (mut lo, mut hi) = ([0.0; 3], [0.0; 3]);
        for b in 0..3 {
            let (a, s) = from[b];
            let (l, h) = if s > 0.0 {
                (lo_in[a], hi_in[a])
            } else {
                (-hi_in[a], -lo_in[a])
            };
            // An unbounded side stays unbounded (no shift added to MAX).
            let shift = |v: f64| if v.abs() >= big { v } else { v + p.shift[b] };
            (lo[b], hi[b]) = (shift(l), shift(h));
        }
        let given = |c: [f64; 3], inf: f64| {
            if c.iter().all(|&v| v == inf) {
                None
            } else {
                Some(c)
            }
        };
        Ok(Clip {
            min: given(lo, -big),
            max: given(hi, big),
            plane,
        })
    }

    /// True when it keeps everything.
    pub fn is_none(&self) -> bool {
        self.min.is_none() && self.max.is_none() && self.plane.is_empty()
    }

    pub fn validate(&self) -> Result<(), String> {
        for (name, corner) in [("min", &self.min), ("max", &self.max)] {
            if let Some(c) = corner {
                if !finite(c) {
                    return Err(format!("clip.{name} must be finite, got {c:?}"));
                }
            }
        }
        if let (Some(lo), Some(hi)) = (&self.min, &self.max) {
            if (0..3).any(|a| lo[a] >= hi[a]) {
                return Err(format!(
                    "clip.min must be below clip.max on every axis, got {lo:?} and {hi:?}"
                ));
            }
        }
        if self.plane.len() > MAX_CLIP_PLANES as usize {
            return Err(format!(
                "at most {MAX_CLIP_PLANES} clip planes, got {}",
                self.plane.len()
            ));
        }
        for (i, p) in self.plane.iter().enumerate() {
            let n = DVec3::from_array(p.normal);
            if !finite(&p.normal) || !finite(&p.point) || n.length() == 0.0 {
                return Err(format!(
                    "clip.plane[{i}] needs a finite non-zero normal and a finite point, got \
                     normal {:?}, point {:?}",
                    p.normal, p.point
                ));
            }
        }
        Ok(())
    }

    /// The clip in `grid`'s index space. World `p` is index `p / spacing +
    /// centre` (`Grid::index_ray`), so the box maps corner to corner and a
    /// plane `n . (p - q) >= 0` becomes `(n * spacing) . p >= n . q + (n *
    /// spacing) . centre`.
    pub fn bounds(&self, grid: &Grid) -> Bounds {
        let mut b = Bounds::volume(grid.dims_f());
        let to_index = |w: [f64; 3]| DVec3::from_array(w) / grid.spacing + grid.centre();
        if let Some(lo) = self.min {
            b.lo = b.lo.max(to_index(lo));
        }
        if let Some(hi) = self.max {
            b.hi = b.hi.min(to_index(hi));
        }
        for p in &self.plane {
            let n = DVec3::from_array(p.normal).normalize();
            let ni = n * grid.spacing;
            let c = n.dot(DVec3::from_array(p.point)) + ni.dot(grid.centre());
            // Scaled to a unit index-space normal: the same half-space, with
            // f32 arithmetic on values of the size of the volume.
            let len = ni.length();
            b.planes.push((ni / len, c / len));
        }
        b
    }
}

/// The part `[t0, t1]` (t0 >= 0) of the index-space ray `o + d t` inside
/// `bounds`, or `None` if it is empty. Without planes and with the volume
/// box it is exactly `grid::ray_box`.
pub fn clip_chord(o: DVec3, d: DVec3, bounds: &Bounds) -> Option<(f64, f64)> {
    // A clip box beside the volume leaves lo > hi on some axis, where the
    // slab method would give the interval between the two faces.
    if bounds.lo.cmpgt(bounds.hi).any() {
        return None;
    }
    let (mut t0, mut t1) = ray_slab(o, d, bounds.lo, bounds.hi)?;
    for &(n, c) in &bounds.planes {
        let nd = n.dot(d);
        let s = n.dot(o) - c;
        if nd == 0.0 {
            if s < 0.0 {
                return None;
            }
        } else {
            let t = -s / nd;
            if nd > 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t1 > t0 {
        Some((t0, t1))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::ray_box;

    fn grid() -> Grid {
        Grid::new([10, 20, 30], [1.0, 0.5, 2.0])
    }

    #[test]
    fn no_clip_is_the_volume_box() {
        // Guards: an empty clip changes no ray (the shipped images stay).
        let g = grid();
        let b = Clip::default().bounds(&g);
        assert_eq!(b, Bounds::volume(g.dims_f()));
        let o = DVec3::new(-20.0, 3.3, 7.7);
        let d = DVec3::new(1.0, 0.1, 0.2).normalize();
        assert_eq!(clip_chord(o, d, &b), ray_box(o, d, g.dims_f()));
    }

    #[test]
    fn box_and_plane_cut_the_chord_where_they_should() {
        // Guards: the world-to-index mapping of the box and of a plane (a
        // scale error or a sign error moves the cut), checked against the
        // cut computed by hand in world units.
        let g = grid();
        // The volume spans x in [-5, 5] world (10 voxels of 1).
        let clip = Clip {
            min: Some([-2.0, -100.0, -100.0]),
            max: Some([3.0, 100.0, 100.0]),
            plane: vec![],
        };
        let b = clip.bounds(&g);
        // A ray along +x through the centre; ray length is in units of the
        // smallest spacing (0.5), so world x = -10 + t / 2.
        let (o, d) = g.index_ray(DVec3::new(-10.0, 0.0, 0.0), DVec3::X);
        let (t0, t1) = clip_chord(o, d, &b).unwrap();
        assert!(
            (t0 - 16.0).abs() < 1e-12 && (t1 - 26.0).abs() < 1e-12,
            "{t0} {t1}"
        );
        // A plane keeping x >= 1 (normal +x through (1, 0, 0)).
        let clip = Clip {
            plane: vec![ClipPlane {
                normal: [2.0, 0.0, 0.0],
                point: [1.0, 0.0, 0.0],
            }],
            ..Clip::default()
        };
        let (t0, t1) = clip_chord(o, d, &clip.bounds(&g)).unwrap();
        assert!(
            (t0 - 22.0).abs() < 1e-12 && (t1 - 30.0).abs() < 1e-12,
            "{t0} {t1}"
        );
        // An oblique plane on anisotropic axes: keep y + z >= 1 world. A
        // ray along +z at x = y = 0 enters it at z = 1.
        let clip = Clip {
            plane: vec![ClipPlane {
                normal: [0.0, 1.0, 1.0],
                point: [0.0, 0.5, 0.5],
            }],
            ..Clip::default()
        };
        let (o, d) = g.index_ray(DVec3::new(0.0, 0.0, -40.0), DVec3::Z);
        let (t0, _) = clip_chord(o, d, &clip.bounds(&g)).unwrap();
        // z = 1 is 41 world units from the origin: t = 82.
        assert!((t0 - 82.0).abs() < 1e-9, "{t0}");
        // The reverse plane keeps the other side: the same point ends it.
        let clip = Clip {
            plane: vec![ClipPlane {
                normal: [0.0, -1.0, -1.0],
                point: [0.0, 0.5, 0.5],
            }],
            ..Clip::default()
        };
        let (_, t1) = clip_chord(o, d, &clip.bounds(&g)).unwrap();
        assert!((t1 - 82.0).abs() < 1e-9, "{t1}");
    }

    #[test]
    fn rays_that_miss_the_kept_part_are_empty() {
        let g = grid();
        let (o, d) = g.index_ray(DVec3::new(-10.0, 0.0, 0.0), DVec3::X);
        // Box beside the ray.
        let clip = Clip {
            min: Some([-100.0, 2.0, -100.0]),
            ..Clip::default()
        };
        assert_eq!(clip_chord(o, d, &clip.bounds(&g)), None);
        // Box beside the volume, across the ray's line (its cut with the
        // volume box is inverted on x).
        let clip = Clip {
            min: Some([20.0, -100.0, -100.0]),
            ..Clip::default()
        };
        assert_eq!(clip_chord(o, d, &clip.bounds(&g)), None);
        // A plane parallel to the ray, ray on the cut side.
        let clip = Clip {
            plane: vec![ClipPlane {
                normal: [0.0, 1.0, 0.0],
                point: [0.0, 1.0, 0.0],
            }],
            ..Clip::default()
        };
        assert_eq!(clip_chord(o, d, &clip.bounds(&g)), None);
        // Two planes that keep nothing between them.
        let clip = Clip {
            plane: vec![
                ClipPlane {
                    normal: [1.0, 0.0, 0.0],
                    point: [1.0, 0.0, 0.0],
                },
                ClipPlane {
                    normal: [-1.0, 0.0, 0.0],
                    point: [0.0, 0.0, 0.0],
                },
            ],
            ..Clip::default()
        };
        assert_eq!(clip_chord(o, d, &clip.bounds(&g)), None);
    }

    #[test]
    fn bad_clips_are_refused_by_name() {
        let nan = Clip {
            min: Some([f64::NAN, 0.0, 0.0]),
            ..Clip::default()
        };
        assert!(nan.validate().unwrap_err().contains("clip.min"));
        let inverted = Clip {
            min: Some([0.0, 0.0, 0.0]),
            max: Some([1.0, 0.0, 1.0]),
            plane: vec![],
        };
        assert!(inverted.validate().unwrap_err().contains("below clip.max"));
        let zero = Clip {
            plane: vec![ClipPlane {
                normal: [0.0; 3],
                point: [0.0; 3],
            }],
            ..Clip::default()
        };
        assert!(zero.validate().unwrap_err().contains("clip.plane[0]"));
        let many = Clip {
            plane: vec![
                ClipPlane {
                    normal: [1.0, 0.0, 0.0],
                    point: [0.0; 3],
                };
                MAX_CLIP_PLANES as usize + 1
            ],
            ..Clip::default()
        };
        assert!(many.validate().unwrap_err().contains("at most"));
        assert!(Clip::default().validate().is_ok());
    }
}
