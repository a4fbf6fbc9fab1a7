//! The scene's camera from its `[camera]` table, and the unit vectors of
//! the scene (view and light directions). `Camera::validate` does the
//! geometric checks (eye apart from target, up not along the view).

use glam::DVec3;

use super::schema::{CameraSpec, Space};
use crate::camera::{Camera, Projection};

/// `v` as a unit vector; `name` names it in the error for a zero or
/// non-finite one.
pub(super) fn unit(v: [f64; 3], name: &str) -> std::result::Result<DVec3, String> {
    let v = DVec3::from_array(v);
    if !v.is_finite() || v.length() == 0.0 {
        return Err(format!(
            "{name} must be a finite non-zero vector, got {v:?}"
        ));
    }
    // A vector already of unit length is kept bit for bit, so that a
    // saved view (`with_view`) loads back exactly.
    if (v.length() - 1.0).abs() < 1e-12 {
        return Ok(v);
    }
    Ok(v.normalize())
}

/// The camera `c` describes in its own space (its projection's parameter
/// required; `Camera::validate` checks the geometry), or for a `view` the
/// anatomical view of the patient box `bounds` for an image of `aspect`.
pub(super) fn camera_from(
    c: &CameraSpec,
    bounds: (DVec3, DVec3),
    aspect: f64,
) -> std::result::Result<Camera, String> {
    if let Some(view) = c.view {
        if c.space == Some(Space::Volume) {
            return Err(format!(
                "camera.view = \"{}\" is a patient-space view: leave out camera.space or set it to \"patient\"",
                view.name()
            ));
        }
        if c.eye.is_some() || c.target.is_some() || c.up.is_some() {
            return Err(format!(
                "camera.view = \"{}\" places the camera: leave out camera.eye, camera.target and camera.up",
                view.name()
            ));
        }
        let mut cam = view.camera(bounds, aspect);
        match c.projection.as_str() {
            "orthographic" => {
                if let Some(h) = c.height {
                    cam.projection = Projection::Orthographic { height: h };
                }
            }
            "perspective" => {
                let fov_y = c
                    .fov
                    .ok_or("camera.fov is required for a perspective camera")?;
                cam = perspective_view(&cam, bounds, fov_y);
            }
            other => {
                return Err(format!(
                    "camera.projection must be \"orthographic\" or \"perspective\", got \"{other}\""
                ))
            }
        }
        return Ok(cam);
    }
    let eye = c.eye.ok_or("camera.eye is required (or camera.view)")?;
    let up = c.up.ok_or("camera.up is required (or camera.view)")?;
    let projection = match c.projection.as_str() {
        "orthographic" => Projection::Orthographic {
            height: c
                .height
                .ok_or("camera.height is required for an orthographic camera")?,
        },
        "perspective" => Projection::Perspective {
            fov_y: c
                .fov
                .ok_or("camera.fov is required for a perspective camera")?,
        },
        other => {
            return Err(format!(
                "camera.projection must be \"orthographic\" or \"perspective\", got \"{other}\""
            ))
        }
    };
    Ok(Camera {
        eye: DVec3::from_array(eye),
        target: DVec3::from_array(c.target.unwrap_or_default()),
        up: DVec3::from_array(up),
        projection,
        mirrored: false,
    })
}

/// The perspective camera of `fov_y` degrees along an orthographic view
/// `ortho`'s axis that fits its image height at the near face of the box
/// `bounds`.
fn perspective_view(ortho: &Camera, bounds: (DVec3, DVec3), fov_y: f64) -> Camera {
    let Projection::Orthographic { height } = ortho.projection else {
        return *ortho;
    };
    let back = (ortho.eye - ortho.target).normalize();
    let depth = (bounds.1 - bounds.0).dot(back.abs());
    let distance = 0.5 * height / (0.5 * fov_y.to_radians()).tan() + 0.5 * depth;
    Camera {
        eye: ortho.target + back * distance,
        projection: Projection::Perspective { fov_y },
        ..*ortho
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::{parse, refusal, MINIMAL};
    use super::*;
    use crate::camera::Projection;

    fn camera(table: &str) -> String {
        MINIMAL.replace(
            "projection = \"orthographic\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1.0]\nheight = 8.0",
            table,
        )
    }

    /// A camera without a view direction or an up vector has no image
    /// plane: each is refused with the fault named, never a NaN basis.
    #[test]
    fn refuses_degenerate_cameras() {
        let e = refusal(&camera(
            "projection = \"orthographic\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 0.0]\nheight = 8.0",
        ));
        assert!(e.ends_with("camera.up is the zero vector"), "{e}");
        let e = refusal(&camera(
            "projection = \"perspective\"\neye = [1.0, 2.0, 3.0]\ntarget = [1.0, 2.0, 3.0]\nup = [0.0, 0.0, 1.0]\nfov = 30.0",
        ));
        assert!(
            e.ends_with("camera.eye equals camera.target: no view direction"),
            "{e}"
        );
        let e = refusal(&camera(
            "projection = \"orthographic\"\neye = [0.0, 0.0, 10.0]\nup = [0.0, 0.0, 2.0]\nheight = 8.0",
        ));
        assert!(
            e.ends_with("camera.up is parallel to the view direction"),
            "{e}"
        );
    }

    /// Each projection needs its own parameter; an unknown one is named.
    #[test]
    fn refuses_incomplete_projections() {
        let e = refusal(&camera(
            "projection = \"perspective\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1.0]",
        ));
        assert!(
            e.ends_with("camera.fov is required for a perspective camera"),
            "{e}"
        );
        let e = refusal(&camera(
            "projection = \"orthographic\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1.0]",
        ));
        assert!(
            e.ends_with("camera.height is required for an orthographic camera"),
            "{e}"
        );
        let e = refusal(&camera(
            "projection = \"fisheye\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1.0]",
        ));
        assert!(e.contains("got \"fisheye\""), "{e}");
        let s = parse(&camera(
            "projection = \"perspective\"\neye = [0.0, -10.0, 0.0]\nup = [0.0, 0.0, 1.0]\nfov = 30.0",
        ))
        .unwrap();
        assert_eq!(s.camera.projection, Projection::Perspective { fov_y: 30.0 });
    }

    /// `unit` keeps a vector already of unit length bit for bit (a saved
    /// view loads back exactly) and normalizes others; zero and non-finite
    /// vectors are refused under their name.
    #[test]
    fn unit_vectors() {
        let third = [0.6, 0.8, 0.0];
        assert_eq!(unit(third, "v").unwrap().to_array(), third);
        // Normalized otherwise (to rounding: glam scales by 1 / length).
        let u = unit([0.0, 3.0, 4.0], "v").unwrap();
        assert!((u - DVec3::new(0.0, 0.6, 0.8)).length() < 1e-15, "{u}");
        let e = unit([0.0; 3], "light[0].direction").unwrap_err();
        assert!(
            e.starts_with("light[0].direction must be a finite non-zero vector"),
            "{e}"
        );
        assert!(unit([f64::NAN, 0.0, 1.0], "v").is_err());
    }
}
