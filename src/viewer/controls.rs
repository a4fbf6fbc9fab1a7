//! Camera manipulation of the viewer, as pure functions on [`Camera`] so
//! they are testable without a window: orbit (turntable about the scene's
//! up axis and the camera's right axis, around the target), pan (eye and
//! target together in the image plane), zoom (towards the target; the
//! orthographic view height scales with it), fly (eye and target together
//! along the view, which may enter the volume), look (turn the view about
//! the eye), and the six axis views; and the clip box's faces.

use glam::{DMat3, DVec3};

use crate::camera::{Camera, Projection};
use crate::clip::Clip;

/// `clip` with the low face (`high`: the high face) of its box moved along
/// `axis` a sixteenth of the volume's extent `[lo, hi]` (world) inwards; a
/// step that would leave less than half a sixteenth brings the face back to
/// the volume's (no cut on that side), so one key walks a face through the
/// volume and back. Planes are kept.
pub fn cut_clip_face(clip: &Clip, lo: DVec3, hi: DVec3, axis: usize, high: bool) -> Clip {
    let step = (hi[axis] - lo[axis]) / 16.0;
    let mut min = clip.min.map_or(lo, DVec3::from_array);
    let mut max = clip.max.map_or(hi, DVec3::from_array);
    if high {
        max[axis] -= step;
        if max[axis] < min[axis] + 0.5 * step {
            max[axis] = hi[axis];
        }
    } else {
        min[axis] += step;
        if min[axis] > max[axis] - 0.5 * step {
            min[axis] = lo[axis];
        }
    }
    Clip {
        min: Some(min.to_array()),
        max: Some(max.to_array()),
        plane: clip.plane.clone(),
    }
}

/// Rotates the eye about `target`: `yaw` radians about `world_up`, then
/// `pitch` about the camera's right axis, stopping 1 degree short of the
/// poles so the view never becomes parallel to `world_up`.
pub fn orbit(c: &Camera, world_up: DVec3, yaw: f64, pitch: f64) -> Camera {
    let up = world_up.normalize();
    let offset = c.eye - c.target;
    let r = offset.length();
    let turned = DMat3::from_axis_angle(up, yaw) * offset;
    let right = turned.cross(up).normalize_or_zero();
    let limit = 89f64.to_radians();
    let elevation = (turned.normalize().dot(up)).clamp(-1.0, 1.0).asin();
    let new_elevation = (elevation + pitch).clamp(-limit, limit);
    let tilted = if right == DVec3::ZERO {
        turned
    } else {
        DMat3::from_axis_angle(right, new_elevation - elevation) * turned
    };
    Camera {
        eye: c.target + tilted.normalize() * r,
        up,
        ..*c
    }
}

/// Moves eye and target by `dx`, `dy` in units of the view height (the
/// orthographic height, or for perspective the height of the view at the
/// target's distance), so a drag across the window pans by one view.
pub fn pan(c: &Camera, dx: f64, dy: f64) -> Camera {
    let b = c.basis();
    let h = view_height(c);
    let d = (b.right * -dx + b.up * dy) * h;
    Camera {
        eye: c.eye + d,
        target: c.target + d,
        ..*c
    }
}

/// World height of the view at the target.
pub fn view_height(c: &Camera) -> f64 {
    match c.projection {
        Projection::Orthographic { height } => height,
        Projection::Perspective { fov_y } => {
            2.0 * (c.target - c.eye).length() * (0.5 * fov_y.to_radians()).tan()
        }
    }
}

/// Scales the eye's distance to the target by `factor` (> 0; < 1 zooms
/// in), and an orthographic view height with it. The distance stays at
/// least 1e-3 so the view direction stays defined.
pub fn zoom(c: &Camera, factor: f64) -> Camera {
    let f = if factor.is_finite() && factor > 0.0 {
        factor
    } else {
        1.0
    };
    let offset = c.eye - c.target;
    let len = offset.length();
    let new_len = (len * f).max(1e-3);
    let projection = match c.projection {
        Projection::Orthographic { height } => Projection::Orthographic {
            height: height * new_len / len,
        },
        p => p,
    };
    Camera {
        eye: c.target + offset * (new_len / len),
        projection,
        ..*c
    }
}

/// Moves eye and target together: `forward` along the view, `right` and
/// `up` along the image axes (world units).
pub fn fly(c: &Camera, forward: f64, right: f64, up: f64) -> Camera {
    let b = c.basis();
    let d = b.forward * forward + b.right * right + b.up * up;
    Camera {
        eye: c.eye + d,
        target: c.target + d,
        ..*c
    }
}

/// Turns the view about the eye (mouse look): `yaw` about `world_up`,
/// `pitch` about the right axis, keeping the target's distance.
pub fn look(c: &Camera, world_up: DVec3, yaw: f64, pitch: f64) -> Camera {
    // Looking is orbiting the target about the eye.
    let swapped = Camera {
        eye: c.target,
        target: c.eye,
        ..*c
    };
    let o = orbit(&swapped, world_up, yaw, -pitch);
    Camera {
        eye: c.eye,
        target: o.eye,
        up: o.up,
        ..*c
    }
}

/// The anatomical view `framed` (a world camera of `Scene::anatomical_camera`)
/// taken from the current camera `c`: its framing for an orthographic `c`;
/// for a perspective one, its direction, target and up at `c`'s distance,
/// keeping `c`'s field of view.
pub fn anatomical_view(c: &Camera, framed: &Camera) -> Camera {
    match c.projection {
        Projection::Orthographic { .. } => *framed,
        Projection::Perspective { .. } => {
            let r = (c.eye - c.target).length();
            let towards = (framed.eye - framed.target).normalize();
            Camera {
                eye: framed.target + towards * r,
                target: framed.target,
                up: framed.up,
                projection: c.projection,
                mirrored: framed.mirrored,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clip_faces_walk_through_and_back() {
        let (lo, hi) = (DVec3::splat(-8.0), DVec3::splat(8.0));
        let mut c = Clip::default();
        for k in 1..16 {
            c = cut_clip_face(&c, lo, hi, 0, false);
            assert_eq!(c.min.unwrap()[0], -8.0 + k as f64, "press {k}");
            assert_eq!(c.max.unwrap(), [8.0; 3]);
        }
        // The 16th press would leave nothing: the face returns.
        c = cut_clip_face(&c, lo, hi, 0, false);
        assert_eq!(c.min.unwrap()[0], -8.0);
        // The high face moves down, the other axes stay.
        let c = cut_clip_face(&c, lo, hi, 2, true);
        assert_eq!(c.max.unwrap(), [8.0, 8.0, 7.0]);
        assert_eq!(c.min.unwrap(), [-8.0; 3]);
        assert!(c.validate().is_ok());
    }

    fn cam() -> Camera {
        Camera {
            eye: DVec3::new(0.0, -100.0, 0.0),
            target: DVec3::new(1.0, 2.0, 3.0),
            up: DVec3::Z,
            projection: Projection::Orthographic { height: 40.0 },
            mirrored: false,
        }
    }

    fn close(a: DVec3, b: DVec3) -> bool {
        (a - b).length() < 1e-9
    }

    #[test]
    fn orbit_keeps_distance_and_target_and_stops_at_poles() {
        let c = cam();
        let r = (c.eye - c.target).length();
        let o = orbit(&c, DVec3::Z, 0.7, 0.3);
        assert!(((o.eye - o.target).length() - r).abs() < 1e-9);
        assert_eq!(o.target, c.target);
        // A full turn of yaw comes back.
        let full = orbit(&c, DVec3::Z, std::f64::consts::TAU, 0.0);
        assert!(close(full.eye, c.eye));
        // Pitching far past the pole stops at 89 degrees and stays valid.
        let p = orbit(&c, DVec3::Z, 0.0, 10.0);
        let elev = (p.eye - p.target)
            .normalize()
            .dot(DVec3::Z)
            .asin()
            .to_degrees();
        assert!((elev - 89.0).abs() < 1e-6, "{elev}");
        assert!(p.validate().is_ok());
    }

    #[test]
    fn pan_moves_eye_and_target_together_by_view_heights() {
        let c = cam();
        let p = pan(&c, 0.5, 0.0);
        assert!(close(p.eye - c.eye, p.target - c.target));
        assert!(((p.eye - c.eye).length() - 20.0).abs() < 1e-9);
    }

    #[test]
    fn zoom_scales_distance_and_ortho_height() {
        let c = cam();
        let z = zoom(&c, 0.5);
        let r0 = (c.eye - c.target).length();
        assert!(((z.eye - z.target).length() - 0.5 * r0).abs() < 1e-9);
        assert_eq!(z.projection, Projection::Orthographic { height: 20.0 });
        assert_eq!(zoom(&c, f64::NAN), c);
        assert!(zoom(&c, 1e-30).validate().is_ok());
    }

    #[test]
    fn fly_enters_the_volume_and_look_turns_about_the_eye() {
        let c = cam();
        let f = fly(&c, 100.0, 0.0, 0.0);
        let step = (c.target - c.eye).normalize() * 100.0;
        assert!(close(f.eye, c.eye + step));
        let l = look(&c, DVec3::Z, 0.4, 0.2);
        assert_eq!(l.eye, c.eye);
        let d0 = (c.target - c.eye).length();
        assert!(((l.target - l.eye).length() - d0).abs() < 1e-9);
        assert!(l.validate().is_ok());
    }

    #[test]
    fn anatomical_views_keep_a_perspective_distance() {
        let c = Camera {
            projection: Projection::Perspective { fov_y: 30.0 },
            ..cam()
        };
        let framed = Camera {
            eye: DVec3::new(0.0, 90.0, 0.0),
            target: DVec3::ZERO,
            up: DVec3::Z,
            projection: Projection::Orthographic { height: 10.0 },
            mirrored: true,
        };
        let v = anatomical_view(&c, &framed);
        assert!(v.validate().is_ok());
        let d = (c.eye - c.target).length();
        assert!(((v.eye - v.target).length() - d).abs() < 1e-9);
        assert!(((v.eye - v.target).normalize() - DVec3::Y).length() < 1e-12);
        assert_eq!(
            (v.projection, v.up, v.mirrored),
            (c.projection, DVec3::Z, true)
        );
        let ortho = Camera {
            projection: Projection::Orthographic { height: 3.0 },
            ..c
        };
        assert_eq!(anatomical_view(&ortho, &framed), framed);
    }
}
