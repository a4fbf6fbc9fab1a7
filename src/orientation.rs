//! Where a volume lies in the patient: the index-to-patient transform every
//! format stores (NIfTI sform / qform, NRRD `space directions` and `space
//! origin`, MetaImage `TransformMatrix` and `Offset`, DICOM Image
//! Orientation / Position (Patient)), and the rigid map between patient
//! space and the renderer's world.
//!
//! Patient space is **RAS** (x to the patient's Right, y Anterior, z
//! Superior, millimetres), as in NIfTI and 3D Slicer; formats stored in LPS
//! (DICOM, ITK's MetaImage, NRRD `left-posterior-superior`) are converted
//! by negating x and y. Voxel `(i, j, k)` lies at
//! `origin + axes * ((i, j, k) * spacing)`: the columns of `axes` are the
//! unit directions of the index axes.
//!
//! The renderer's world is the volume's voxel frame centred at the volume's
//! middle (`camera`). A scene whose camera is in patient space
//! (`[camera] space = "patient"`) is mapped into that world once, at load,
//! by [`Placement`]: a rigid map (the index axes are orthonormal within
//! [`ORTHONORMAL_TOLERANCE`]), so lengths, and with them every step and
//! error statement in index units, are unchanged. Where the index axes are
//! left-handed in patient space (a radiological NIfTI, most DICOM series)
//! the map is a reflection and the mapped camera is [`Camera::mirrored`].

use glam::{DMat3, DVec3};

use crate::camera::Camera;

/// How far from orthogonal the stored index axes may be: each pair's
/// cosine within this of 0 (0.06 degrees; lengths are normalised away).
/// Files store the axes as text with 6 decimals (DICOM) or as `f32`
/// (NIfTI), deviations below 1e-5; further off is a shear folded into the
/// directions, which a rigid map cannot render. The DICOM reader has
/// always held Image Orientation (Patient) to the same 1e-3.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-3;

/// Direction components smaller than this (of a unit vector) are read as 0.
pub const AXIS_SNAP: f64 = 1e-6;

/// The index-to-patient transform of a volume (spacing apart).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orientation {
    /// Columns: the unit RAS directions of the index axes i, j, k.
    pub axes: DMat3,
    /// RAS position of voxel (0, 0, 0), millimetres.
    pub origin: DVec3,
}

impl Default for Orientation {
    /// Index axes along R, A, S with voxel 0 at the origin: what a file
    /// that stores no orientation means.
    fn default() -> Self {
        Orientation {
            axes: DMat3::IDENTITY,
            origin: DVec3::ZERO,
        }
    }
}

/// LPS <-> RAS: negate x and y (its own inverse).
pub const LPS: DMat3 = DMat3::from_cols(
    DVec3::new(-1.0, 0.0, 0.0),
    DVec3::new(0.0, -1.0, 0.0),
    DVec3::new(0.0, 0.0, 1.0),
);

impl Orientation {
    /// The orientation with direction columns `axes` (any lengths: each is
    /// normalised, so a matrix carrying the spacing may be passed) and
    /// `origin`, both in RAS; checks the directions are orthonormal within
    /// [`ORTHONORMAL_TOLERANCE`] and re-orthonormalises them. The message
    /// names the fault with its numbers.
    pub fn new(axes: [DVec3; 3], origin: DVec3) -> Result<Orientation, String> {
        if !origin.is_finite() {
            return Err(format!("origin {} is not finite", fmt3(origin)));
        }
        let mut unit = [DVec3::ZERO; 3];
        for (a, v) in axes.iter().enumerate() {
            let len = v.length();
            if !(v.is_finite() && len > 0.0) {
                return Err(format!(
                    "the direction of axis {a} is {} (zero or not finite): a singular direction matrix",
                    fmt3(*v)
                ));
            }
            // Components within AXIS_SNAP of 0 (relative) are 0: f32 fields
            // and 6-decimal text store nothing finer, and a quaternion of
            // an axis-aligned volume would otherwise tilt it by ~3e-8,
            // enough to move a constant-step caster's samples.
            unit[a] = (*v / len)
                .to_array()
                .map(|c| if c.abs() < AXIS_SNAP { 0.0 } else { c })
                .into();
            unit[a] = unit[a].normalize();
        }
        for (a, b) in [(0, 1), (0, 2), (1, 2)] {
            let c = unit[a].dot(unit[b]);
            if c.abs() > ORTHONORMAL_TOLERANCE {
                return Err(format!(
                    "the directions of axes {a} and {b} ({} and {}) are not orthogonal: their cosine \
                     is {c:.6}, beyond the tolerance {ORTHONORMAL_TOLERANCE} (a sheared or singular \
                     direction matrix)",
                    fmt3(unit[a]),
                    fmt3(unit[b])
                ));
            }
        }
        Ok(Orientation {
            axes: orthonormalise(DMat3::from_cols(unit[0], unit[1], unit[2])),
            origin,
        })
    }

    /// [`Orientation::new`] for directions and origin given in LPS.
    /// Its messages quote the file's own (LPS) numbers.
    pub fn from_lps(axes: [DVec3; 3], origin: DVec3) -> Result<Orientation, String> {
        // Negating x and y commutes with the checks and the
        // orthonormalisation: check in LPS, then convert.
        let o = Orientation::new(axes, origin)?;
        Ok(Orientation {
            axes: LPS * o.axes,
            origin: LPS * o.origin,
        })
    }

    /// The directions in LPS (columns) and the origin in LPS.
    pub fn to_lps(&self) -> (DMat3, DVec3) {
        (LPS * self.axes, LPS * self.origin)
    }

    /// The orientation of the box of voxels from `start` on (a crop): the
    /// same axes, its first voxel's position as the origin.
    pub fn cropped(&self, start: [u32; 3], spacing: [f64; 3]) -> Orientation {
        let offset = DVec3::from_array(start.map(f64::from)) * DVec3::from_array(spacing);
        Orientation {
            axes: self.axes,
            origin: self.origin + self.axes * offset,
        }
    }

    /// The three-letter code of the index axes (nibabel's `aff2axcodes`
    /// convention: the direction each axis *increases towards*, R/L, A/P,
    /// S/I), each the letter of its largest component, so an oblique axis
    /// gets its nearest anatomical direction.
    pub fn code(&self) -> String {
        (0..3)
            .map(|a| {
                let v = self.axes.col(a);
                let (i, c) = (0..3)
                    .map(|i| (i, v[i]))
                    .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
                    .unwrap_or((0, 1.0));
                let letters = [['R', 'L'], ['A', 'P'], ['S', 'I']];
                letters[i][usize::from(c < 0.0)]
            })
            .collect()
    }

    /// Two lines for people: the code, and the transform (RAS directions
    /// of i, j, k and the origin).
    pub fn describe(&self) -> (String, String) {
        let code = self.code();
        let towards = |c: char| match c {
            'R' => "right",
            'L' => "left",
            'A' => "anterior",
            'P' => "posterior",
            'S' => "superior",
            _ => "inferior",
        };
        let mut letters = code.chars();
        let mut next = || towards(letters.next().unwrap_or('S'));
        let first = format!(
            "{code}{} (i to the {}, j to the {}, k to the {})",
            if self.is_axis_aligned() {
                ""
            } else {
                ", oblique"
            },
            next(),
            next(),
            next()
        );
        let second = format!(
            "RAS mm: i {}, j {}, k {}, voxel 0 at {}",
            fmt3(self.axes.col(0)),
            fmt3(self.axes.col(1)),
            fmt3(self.axes.col(2)),
            fmt3(self.origin)
        );
        (first, second)
    }

    /// True when every index axis lies along a patient axis (within
    /// 1e-6): flips and permutations, no obliquity.
    pub fn is_axis_aligned(&self) -> bool {
        (0..3).all(|a| {
            let v = self.axes.col(a).abs();
            v.max_element() > 1.0 - 1e-6
        })
    }

    /// The RAS position of index point `p` of a grid of `spacing`.
    pub fn patient(&self, p: DVec3, spacing: [f64; 3]) -> DVec3 {
        self.origin + self.axes * (p * DVec3::from_array(spacing))
    }

    /// The rigid map from patient space to the world of a volume of
    /// `dims` and `spacing` (see the module notes).
    pub fn placement(&self, dims: [u32; 3], spacing: [f64; 3]) -> Placement {
        let half =
            (DVec3::from_array(dims.map(f64::from)) - 1.0) * 0.5 * DVec3::from_array(spacing);
        let rot = self.axes.transpose();
        Placement {
            rot,
            shift: -(rot * self.origin) - half,
        }
    }

    /// The patient-space box of a volume of `dims` and `spacing`: the
    /// smallest RAS box holding its integration domain (the voxel regions,
    /// half a voxel beyond the outer voxel centres).
    pub fn bounding_box(&self, dims: [u32; 3], spacing: [f64; 3]) -> (DVec3, DVec3) {
        let n = DVec3::from_array(dims.map(f64::from));
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for corner in 0..8 {
            let c = DVec3::new(
                if corner & 1 == 0 { -0.5 } else { n.x - 0.5 },
                if corner & 2 == 0 { -0.5 } else { n.y - 0.5 },
                if corner & 4 == 0 { -0.5 } else { n.z - 0.5 },
            );
            let p = self.patient(c, spacing);
            lo = lo.min(p);
            hi = hi.max(p);
        }
        (lo, hi)
    }
}

/// A rigid map `p -> rot * p + shift` (rotation or reflection, no scale)
/// from a scene's space to the renderer's world.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Placement {
    pub rot: DMat3,
    pub shift: DVec3,
}

impl Placement {
    pub fn point(&self, p: DVec3) -> DVec3 {
        self.rot * p + self.shift
    }

    pub fn vector(&self, v: DVec3) -> DVec3 {
        self.rot * v
    }

    /// Whether the map reverses handedness (a reflection).
    pub fn mirrors(&self) -> bool {
        self.rot.determinant() < 0.0
    }

    /// The inverse map (world back to the scene's space).
    pub fn inverse(&self) -> Placement {
        let rot = self.rot.transpose();
        Placement {
            rot,
            shift: -(rot * self.shift),
        }
    }

    /// The camera that sees in the world what `c` sees in the scene's
    /// space: eye, target and up mapped, the projection kept, and the
    /// image mirrored once more where the map is a reflection (so the
    /// picture is the same, not its mirror image).
    pub fn camera(&self, c: &Camera) -> Camera {
        Camera {
            eye: self.point(c.eye),
            target: self.point(c.target),
            up: self.vector(c.up),
            projection: c.projection,
            mirrored: c.mirrored != self.mirrors(),
        }
    }
}

/// The nearest orthonormal matrix to `m` (the orthogonal factor of its
/// polar decomposition, by Newton's iteration `m <- (m + m^-T) / 2`, which
/// converges quadratically from a matrix this close; keeps the sign of
/// the determinant).
fn orthonormalise(mut m: DMat3) -> DMat3 {
    for _ in 0..6 {
        m = (m + m.inverse().transpose()) * 0.5;
    }
    m
}

/// The letter of the opposite anatomical direction (R <-> L, A <-> P,
/// S <-> I).
pub fn opposite(letter: char) -> char {
    match letter {
        'R' => 'L',
        'L' => 'R',
        'A' => 'P',
        'P' => 'A',
        'S' => 'I',
        _ => 'S',
    }
}

/// `(x, y, z)` with up to 6 decimals, for messages.
pub fn fmt3(v: DVec3) -> String {
    let f = |x: f64| {
        let s = format!("{x:.6}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        if s == "-0" {
            "0".to_string()
        } else {
            s.to_string()
        }
    };
    format!("({}, {}, {})", f(v.x), f(v.y), f(v.z))
}

/// The six anatomical views: the side of the patient the camera looks
/// from.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Deserialize, serde::Serialize,
)]
#[serde(rename_all = "lowercase")]
pub enum View {
    Anterior,
    Posterior,
    Left,
    Right,
    Superior,
    Inferior,
}

impl View {
    pub const ALL: [View; 6] = [
        View::Anterior,
        View::Posterior,
        View::Left,
        View::Right,
        View::Superior,
        View::Inferior,
    ];

    pub fn name(self) -> &'static str {
        match self {
            View::Anterior => "anterior",
            View::Posterior => "posterior",
            View::Left => "left",
            View::Right => "right",
            View::Superior => "superior",
            View::Inferior => "inferior",
        }
    }

    /// RAS unit vector from the patient towards the eye, and the image's
    /// up: superior for the four side views (the patient upright), and
    /// anterior for the views from above and below (the face up in the
    /// picture, as a radiologist reads an axial rendering).
    pub fn directions(self) -> (DVec3, DVec3) {
        let (s, a) = (DVec3::Z, DVec3::Y);
        match self {
            View::Anterior => (DVec3::Y, s),
            View::Posterior => (-DVec3::Y, s),
            View::Left => (-DVec3::X, s),
            View::Right => (DVec3::X, s),
            View::Superior => (DVec3::Z, a),
            View::Inferior => (-DVec3::Z, a),
        }
    }

    /// An orthographic camera looking at the centre of the patient box
    /// `(lo, hi)` from this side, its image height fitting the box's
    /// extent across the view for an image of `aspect` (width / height)
    /// with a 5 % margin, and its eye outside the box.
    pub fn camera(self, (lo, hi): (DVec3, DVec3), aspect: f64) -> Camera {
        let (towards_eye, up) = self.directions();
        let centre = (lo + hi) * 0.5;
        let size = hi - lo;
        let right = (-towards_eye).cross(up);
        let across = size.dot(right.abs());
        let tall = size.dot(up.abs());
        let height = tall.max(across / aspect.max(1e-6)) * 1.05;
        let depth = size.dot(towards_eye.abs());
        Camera {
            eye: centre + towards_eye * (depth + size.length()),
            target: centre,
            up,
            projection: crate::camera::Projection::Orthographic {
                height: height.max(1e-9),
            },
            mirrored: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn columns(m: [[f64; 3]; 3]) -> [DVec3; 3] {
        m.map(DVec3::from_array)
    }

    /// The code names where each axis increases to: identity is RAS, LPS
    /// storage of identity directions is LPS, a sagittal series whose rows
    /// run posterior-to-anterior... (each letter from its column's largest
    /// component, so 30 degrees off an axis keeps that axis's letter).
    #[test]
    fn codes() {
        assert_eq!(Orientation::default().code(), "RAS");
        let lps = Orientation::from_lps(
            columns([[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]]),
            DVec3::ZERO,
        )
        .unwrap();
        assert_eq!(lps.code(), "LPS");
        let asl = Orientation::new(
            columns([[0., 1., 0.], [0., 0., 1.], [-1., 0., 0.]]),
            DVec3::ZERO,
        )
        .unwrap();
        assert_eq!(asl.code(), "ASL");
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let oblique = Orientation::new(
            columns([[c, s, 0.], [-s, c, 0.], [0., 0., 1.]]),
            DVec3::ZERO,
        )
        .unwrap();
        assert_eq!(oblique.code(), "RAS");
    }

    /// Singular and sheared matrices are refused with their numbers;
    /// lengths are normalised away (a matrix carrying the spacing is fine)
    /// and a matrix off by less than the tolerance is made orthonormal.
    #[test]
    fn refuses_singular_and_sheared() {
        let e = Orientation::new(
            columns([[1., 0., 0.], [0., 0., 0.], [0., 0., 1.]]),
            DVec3::ZERO,
        )
        .unwrap_err();
        assert!(
            e.contains("axis 1 is (0, 0, 0)") && e.contains("singular"),
            "{e}"
        );
        let e = Orientation::new(
            columns([[1., 0., 0.], [0.1, 1., 0.], [0., 0., 1.]]),
            DVec3::ZERO,
        )
        .unwrap_err();
        assert!(
            e.contains("axes 0 and 1") && e.contains("cosine is 0.099504"),
            "{e}"
        );
        let e = Orientation::new(
            columns([[1., 0., 0.], [0., 1., 0.], [0., 0., 1.]]),
            DVec3::NAN,
        )
        .unwrap_err();
        assert!(e.contains("origin"), "{e}");
        let o = Orientation::new(
            columns([[2.0, 0., 0.], [0.00001, 3.0, 0.], [0., 0., 0.5]]),
            DVec3::ZERO,
        )
        .unwrap();
        let m = o.axes.transpose() * o.axes;
        assert!(
            (m - DMat3::IDENTITY)
                .to_cols_array()
                .iter()
                .all(|x| x.abs() < 1e-12),
            "{m}"
        );
    }

    /// The placement takes each voxel's patient position to its world
    /// position `index * spacing - centre`, is rigid, and its inverse
    /// undoes it; a left-handed frame is a reflection.
    #[test]
    fn placement_maps_voxels_to_the_world() {
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let o = Orientation::new(
            columns([[-c, 0., s], [0., -1., 0.], [s, 0., c]]),
            DVec3::new(10.0, -20.0, 30.0),
        )
        .unwrap();
        let (dims, spacing) = ([5, 6, 7], [0.5, 1.0, 2.0]);
        let p = o.placement(dims, spacing);
        assert!(p.mirrors() == (o.axes.determinant() < 0.0));
        for idx in [
            DVec3::ZERO,
            DVec3::new(4.0, 5.0, 6.0),
            DVec3::new(1.0, 2.5, 3.0),
        ] {
            let world = idx * DVec3::from_array(spacing) - DVec3::new(1.0, 2.5, 6.0);
            let got = p.point(o.patient(idx, spacing));
            assert!((got - world).length() < 1e-12, "{idx}: {got} vs {world}");
            let back = p.inverse().point(got);
            assert!((back - o.patient(idx, spacing)).length() < 1e-12);
        }
        let m = p.rot.transpose() * p.rot;
        assert!((m - DMat3::IDENTITY)
            .to_cols_array()
            .iter()
            .all(|x| x.abs() < 1e-12));
    }

    /// A view's camera looks at the box's centre from its side, with the
    /// patient's left on the image's right from anterior (the picture a
    /// viewer facing the patient sees).
    #[test]
    fn anterior_view_faces_the_patient() {
        let b = (DVec3::splat(-10.0), DVec3::splat(10.0));
        let cam = View::Anterior.camera(b, 1.0);
        let basis = cam.basis();
        assert!((basis.forward - (-DVec3::Y)).length() < 1e-12);
        // Image right is the patient's left: -x in RAS.
        assert!(
            (basis.right - (-DVec3::X)).length() < 1e-12,
            "{}",
            basis.right
        );
        assert!((basis.up - DVec3::Z).length() < 1e-12);
        let cam = View::Superior.camera(b, 1.0);
        let basis = cam.basis();
        assert!((basis.forward - (-DVec3::Z)).length() < 1e-12);
        assert!((basis.up - DVec3::Y).length() < 1e-12);
    }
}
