//! Orthographic and perspective pinhole cameras.
//!
//! World space is the volume's physical space (e.g. mm) with the origin at the
//! centre of the volume: voxel `(i, j, k)` sits at
//! `((i, j, k) - (n - 1) / 2) * spacing`. Pixel `(x, y)` has its centre at
//! `(x + 0.5, y + 0.5)`, `y` growing downwards in the image. Rays start at the
//! eye (perspective) or on the image plane through the eye (orthographic) and
//! only what lies in front of that start is integrated.

use glam::DVec3;

use crate::grid::Grid;

/// How the image plane maps to rays.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Projection {
    /// Parallel rays; `height` is the world-space height of the view.
    Orthographic { height: f64 },
    /// Pinhole; `fov_y` is the vertical field of view in degrees.
    Perspective { fov_y: f64 },
}

/// A camera in world space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: DVec3,
    pub target: DVec3,
    pub up: DVec3,
    pub projection: Projection,
    /// The image's right is `up x forward` instead of `forward x up`: the
    /// mirror image. A camera given in patient space, mapped into the
    /// world of a volume whose index axes are left-handed in patient space
    /// (`orientation::Placement::camera`), is mirrored so that the picture
    /// is the patient-space one; scene cameras are not.
    pub mirrored: bool,
}

/// The orthonormal frame of a camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Basis {
    pub forward: DVec3,
    pub right: DVec3,
    pub up: DVec3,
}

impl Camera {
    /// Checks the camera can form a frame; the message names the problem.
    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [("eye", self.eye), ("target", self.target), ("up", self.up)] {
            if !v.is_finite() {
                return Err(format!("camera.{name} is not finite: {v:?}"));
            }
        }
        let f = self.target - self.eye;
        if f.length() == 0.0 {
            return Err("camera.eye equals camera.target: no view direction".into());
        }
        if self.up.length() == 0.0 {
            return Err("camera.up is the zero vector".into());
        }
        if f.normalize().cross(self.up.normalize()).length() < 1e-9 {
            return Err("camera.up is parallel to the view direction".into());
        }
        match self.projection {
            Projection::Orthographic { height } if !(height.is_finite() && height > 0.0) => Err(
                format!("camera.height must be a positive number, got {height}"),
            ),
            Projection::Perspective { fov_y }
                if !(fov_y.is_finite() && fov_y > 0.0 && fov_y < 179.0) =>
            {
                Err(format!(
                    "camera.fov must be in (0, 179) degrees, got {fov_y}"
                ))
            }
            _ => Ok(()),
        }
    }

    /// Right-handed frame: right = forward x up, image up = right x forward
    /// (for a [`Camera::mirrored`] one, right = up x forward, image up =
    /// forward x right: the same up, the other right).
    pub fn basis(&self) -> Basis {
        let forward = (self.target - self.eye).normalize();
        let right = forward.cross(self.up).normalize();
        if self.mirrored {
            let right = -right;
            let up = forward.cross(right);
            return Basis { forward, right, up };
        }
        let up = right.cross(forward);
        Basis { forward, right, up }
    }

    /// Ray through the centre of pixel `(px, py)` of a `width x height` image:
    /// `(origin, unit direction)` in world space.
    pub fn ray(&self, px: u32, py: u32, width: u32, height: u32) -> (DVec3, DVec3) {
        let b = self.basis();
        let (sx, sy) = screen(px, py, width, height);
        match self.projection {
            Projection::Orthographic { height: h } => {
                (self.eye + (b.right * sx + b.up * sy) * (0.5 * h), b.forward)
            }
            Projection::Perspective { fov_y } => {
                let k = (0.5 * fov_y.to_radians()).tan();
                (
                    self.eye,
                    (b.forward + (b.right * sx + b.up * sy) * k).normalize(),
                )
            }
        }
    }
}

/// Pixel centre to screen coordinates: y in [-1, 1] bottom to top, x scaled
/// by the aspect ratio. Mirrors `screen` in `shaders/include/camera.glsl`.
pub fn screen(px: u32, py: u32, width: u32, height: u32) -> (f64, f64) {
    let aspect = width as f64 / height as f64;
    let sx = ((px as f64 + 0.5) / width as f64 * 2.0 - 1.0) * aspect;
    let sy = 1.0 - (py as f64 + 0.5) / height as f64 * 2.0;
    (sx, sy)
}

/// Index-space ray of pixel `(px, py)`. Mirrors `pixel_ray` in `camera.glsl`.
pub fn pixel_ray(camera: &Camera, grid: &Grid, px: u32, py: u32, w: u32, h: u32) -> (DVec3, DVec3) {
    let (o, d) = camera.ray(px, py, w, h);
    grid.index_ray(o, d)
}
