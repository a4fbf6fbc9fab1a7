//! Classification (Levoy 1988 isovalue contour surfaces) and Phong shading:
//! the map from a reconstructed value and gradient to the paper's
//! intensity tau and opacity sigma.
//!
//! Units (used identically by every method, CPU and GPU):
//! - `sigma` is an opacity density per unit length along the ray, the unit
//!   being the smallest voxel spacing of the volume ("one voxel" for the
//!   isotropic data of the paper). It is Levoy's alpha read as a density.
//! - `tau = I_phong * sigma` is the emitted intensity density on the 0..255
//!   gray scale the paper measures: an opaque region of shade 200 converges to
//!   a pixel of 200, an empty one emits nothing (Levoy's colour times alpha).
//! - Gradients are taken per unit length (index-space gradient divided by the
//!   per-axis spacing ratio), so Levoy's thickness `r` is in that unit.
//!
//! The view vector of the Phong half-vector is fixed in world space (the
//! scene's `shading.view`, default: from the target towards the scene file's
//! eye). Shaded voxel intensities therefore do not depend on the camera that
//! renders them, which is what lets the attribute pass's tau/sigma stay valid
//! while only the view moves (the paper's walk-through argument).
//!
//! `shaders/include/transfer.glsl` mirrors every function here.

use glam::DVec3;

/// One Levoy isovalue contour surface.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct IsoSurface {
    /// Iso value f_v in the volume's raw units (e.g. 0..255 for 8-bit data).
    /// Prefer values that are not exact data values (e.g. 127.5): Levoy's
    /// zero-gradient case compares for equality.
    pub value: f64,
    /// alpha_v: the opacity density on the surface, in [0, 1].
    pub opacity: f64,
    /// r: the thickness of the transition region, in units of length.
    pub thickness: f64,
}

/// A directional light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Unit vector from the surface towards the light, world space.
    pub direction: DVec3,
    pub intensity: f64,
}

/// Phong shading parameters (world-space, camera independent).
#[derive(Clone, Debug, PartialEq)]
pub struct Shading {
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub shininess: f64,
    /// Fixed unit view vector used for the half-vector.
    pub view: DVec3,
    pub lights: Vec<Light>,
}

/// The full transfer function: classification plus shading.
#[derive(Clone, Debug, PartialEq)]
pub struct Transfer {
    pub surfaces: Vec<IsoSurface>,
    pub shading: Shading,
}

/// Levoy 1988, Eq. (3): opacity of one isovalue contour surface at a point
/// with value `f` and gradient magnitude `grad_len`.
pub fn levoy_opacity(f: f64, grad_len: f64, iso: &IsoSurface) -> f64 {
    if grad_len == 0.0 {
        return if f == iso.value { iso.opacity } else { 0.0 };
    }
    let d = (iso.value - f).abs() / (iso.thickness * grad_len);
    if d <= 1.0 {
        iso.opacity * (1.0 - d)
    } else {
        0.0
    }
}

/// Several contour surfaces combined as Levoy does:
/// alpha = 1 - prod_n (1 - alpha_n).
pub fn classify(f: f64, grad_len: f64, surfaces: &[IsoSurface]) -> f64 {
    let mut clear = 1.0;
    for s in surfaces {
        clear *= 1.0 - levoy_opacity(f, grad_len, s);
    }
    1.0 - clear
}

/// Blinn's half-way vector of `light` and the fixed view vector (zero if
/// they are opposite). CPU only: it depends on no sample, so the GPU
/// receives it precomputed in the parameter block (`Params::halfway`).
pub fn half_vector(light: &Light, shading: &Shading) -> DVec3 {
    (light.direction + shading.view).normalize_or_zero()
}

/// Phong intensity on the 0..255 scale for a point with gradient `grad`
/// (world units). Two-sided: the normal is `grad / |grad|` and the cosines
/// are taken in absolute value, so a surface is lit the same from either
/// side. A zero gradient gets ambient light only.
pub fn phong(grad: DVec3, shading: &Shading) -> f64 {
    let len = grad.length();
    let mut i = shading.ambient;
    if len > 0.0 {
        let n = grad / len;
        for l in &shading.lights {
            let h = half_vector(l, shading);
            let diff = n.dot(l.direction).abs();
            let spec = n.dot(h).abs().powf(shading.shininess);
            i += l.intensity * (shading.diffuse * diff + shading.specular * spec);
        }
    }
    255.0 * i
}

/// (tau, sigma) at a point with value `f` and world-unit gradient `grad`.
pub fn tau_sigma(f: f64, grad: DVec3, tf: &Transfer) -> (f64, f64) {
    let sigma = classify(f, grad.length(), &tf.surfaces);
    if sigma == 0.0 {
        return (0.0, 0.0);
    }
    (phong(grad, &tf.shading) * sigma, sigma)
}

impl Transfer {
    /// Checks what the GPU parameter block can hold and what the formulas
    /// need; the message names the bad entry.
    pub fn validate(&self) -> Result<(), String> {
        use crate::layout::{MAX_ISO, MAX_LIGHTS};
        if self.surfaces.is_empty() || self.surfaces.len() > MAX_ISO as usize {
            return Err(format!(
                "need 1..={MAX_ISO} [[iso]] surfaces, got {}",
                self.surfaces.len()
            ));
        }
        for (i, s) in self.surfaces.iter().enumerate() {
            if !s.value.is_finite() {
                return Err(format!("iso[{i}].value must be finite, got {}", s.value));
            }
            if !(s.opacity.is_finite() && (0.0..=1.0).contains(&s.opacity)) {
                return Err(format!(
                    "iso[{i}].opacity must be in [0, 1], got {}",
                    s.opacity
                ));
            }
            if !(s.thickness.is_finite() && s.thickness > 0.0) {
                return Err(format!(
                    "iso[{i}].thickness must be > 0, got {}",
                    s.thickness
                ));
            }
        }
        let sh = &self.shading;
        if sh.lights.len() > MAX_LIGHTS as usize {
            return Err(format!(
                "at most {MAX_LIGHTS} lights, got {}",
                sh.lights.len()
            ));
        }
        for (k, v) in [
            ("ambient", sh.ambient),
            ("diffuse", sh.diffuse),
            ("specular", sh.specular),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("shading.{k} must be a finite number >= 0, got {v}"));
            }
        }
        if !(sh.shininess.is_finite() && sh.shininess > 0.0) {
            return Err(format!(
                "shading.shininess must be > 0, got {}",
                sh.shininess
            ));
        }
        let unit = |v: DVec3| v.is_finite() && (v.length() - 1.0).abs() < 1e-6;
        if !unit(sh.view)
            || sh
                .lights
                .iter()
                .any(|l| !(unit(l.direction) && l.intensity.is_finite() && l.intensity >= 0.0))
        {
            return Err(
                "shading view and light directions must be unit vectors, intensities >= 0".into(),
            );
        }
        Ok(())
    }

    /// Largest sigma the classification can produce: 1 - prod(1 - alpha_v).
    pub fn sigma_max(&self) -> f64 {
        1.0 - self
            .surfaces
            .iter()
            .map(|s| 1.0 - s.opacity)
            .product::<f64>()
    }
    /// Largest Phong intensity: 255 (ambient + sum_l I_l (diffuse + specular)).
    pub fn shade_max(&self) -> f64 {
        let s = &self.shading;
        255.0
            * (s.ambient
                + s.lights
                    .iter()
                    .map(|l| l.intensity * (s.diffuse + s.specular))
                    .sum::<f64>())
    }
    /// Largest tau: the normalising scale of the voxel intensity texture.
    pub fn tau_max(&self) -> f64 {
        self.sigma_max() * self.shade_max()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn iso(value: f64) -> IsoSurface {
        IsoSurface {
            value,
            opacity: 0.8,
            thickness: 2.0,
        }
    }

    #[test]
    fn levoy_tent_profile() {
        let s = iso(100.0);
        // On the surface: full opacity; r*|g| away: zero; halfway: half.
        assert_eq!(levoy_opacity(100.0, 5.0, &s), 0.8);
        assert!((levoy_opacity(105.0, 5.0, &s) - 0.4).abs() < 1e-15);
        assert!((levoy_opacity(95.0, 5.0, &s) - 0.4).abs() < 1e-15);
        assert_eq!(levoy_opacity(110.0, 5.0, &s), 0.0);
        assert_eq!(levoy_opacity(111.0, 5.0, &s), 0.0);
        // Zero gradient: only exactly on the iso value.
        assert_eq!(levoy_opacity(100.0, 0.0, &s), 0.8);
        assert_eq!(levoy_opacity(100.5, 0.0, &s), 0.0);
    }

    #[test]
    fn combined_surfaces_multiply_transparencies() {
        let a = iso(100.0);
        let b = IsoSurface {
            value: 104.0,
            opacity: 0.5,
            thickness: 1.0,
        };
        let (fa, fb) = (levoy_opacity(102.0, 4.0, &a), levoy_opacity(102.0, 4.0, &b));
        let c = classify(102.0, 4.0, &[a, b]);
        assert!((c - (1.0 - (1.0 - fa) * (1.0 - fb))).abs() < 1e-15);
        assert_eq!(classify(102.0, 4.0, &[]), 0.0);
    }

    #[test]
    fn phong_is_two_sided_and_bounded() {
        let sh = Shading {
            ambient: 0.1,
            diffuse: 0.6,
            specular: 0.3,
            shininess: 10.0,
            view: DVec3::Z,
            lights: vec![Light {
                direction: DVec3::Z,
                intensity: 1.0,
            }],
        };
        let tf = Transfer {
            surfaces: vec![iso(1.0)],
            shading: sh.clone(),
        };
        let up = phong(DVec3::new(0.0, 0.0, 3.0), &sh);
        let down = phong(DVec3::new(0.0, 0.0, -3.0), &sh);
        assert_eq!(up, down);
        assert!((up - 255.0).abs() < 1e-12 && up <= tf.shade_max() + 1e-12);
        assert!((phong(DVec3::ZERO, &sh) - 25.5).abs() < 1e-12);
        assert!((phong(DVec3::X, &sh) - 25.5).abs() < 1e-12);
    }
}
