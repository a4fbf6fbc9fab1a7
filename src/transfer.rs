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
//! A scene may classify by a **transfer table** instead (`[transfer]`,
//! [`Table`]): piecewise-linear scalar opacity, gradient-magnitude opacity
//! and colour, VTK's meaning of opacity per unit distance
//! (`transfer_table`). Then `sigma = -ln(1 - alpha) density` and `tau =
//! shade c sigma`, with `c` one colour component: a colour image is three
//! components sharing sigma (`Table::channel`), each a gray render of its
//! own tau, all three from one attribute pass whose D(c) is the largest
//! component's, so each keeps the precision control of a gray render
//! (the GPU casts the three in one walk, `CAST_COLOUR`).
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
    /// Levoy's iso surfaces (empty when `table` classifies).
    pub surfaces: Vec<IsoSurface>,
    pub shading: Shading,
    /// A transfer table classifying instead of `surfaces`.
    pub table: Option<Table>,
}

/// A transfer table in the renderer's units: values are the volume's raw
/// values, gradient magnitudes raw units per unit length (the smallest
/// voxel spacing), and colours linear RGB pieces (`Table::from_preset`
/// converts a `transfer_table::TransferTable`). Each function has
/// 1..=`MAX_TABLE_POINTS` control points, sorted by x, evaluated as
/// [`piecewise`] does (the gradient function may have none: factor 1).
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// (value, opacity per unit distance in [0, 1]).
    pub opacity: Vec<[f64; 2]>,
    /// (gradient magnitude, factor in [0, 1]).
    pub gradient: Vec<[f64; 2]>,
    /// (value, r, g, b), components in [0, 1].
    pub colour: Vec<[f64; 4]>,
    /// Unit length over the opacity unit distance: `sigma = -ln(1 - alpha)
    /// density`.
    pub density: f64,
    /// Phong shading of the emission (else 255 times the colour).
    pub shade: bool,
    /// The colour component tau carries: 0, 1, 2, or `CHANNEL_GRAY`.
    pub channel: u32,
}

/// A piecewise-linear function of control points `(x, y)` sorted by x at
/// `x`: the first y before the first point, the last after the last, and
/// where two points share an x, the later one from that x on (VTK's
/// clamping; `transfer_table::Piecewise::eval`); 1 with no points (the
/// gradient function's neutral factor).
pub fn piecewise(points: &[[f64; 2]], x: f64) -> f64 {
    piecewise_by(points.len(), |i| (points[i][0], points[i][1]), x)
}

/// [`piecewise`] of the points `at(0 .. n)`: the segment found by
/// bisection for the first point after `x` (`transfer.glsl` bisects in
/// fixed steps for the last point at or before it: the same segment).
fn piecewise_by(n: usize, at: impl Fn(usize) -> (f64, f64), x: f64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    let (x0, y0) = at(0);
    if n == 1 || x <= x0 {
        return y0;
    }
    let (mut lo, mut hi) = (1, n);
    while lo < hi {
        let mid = (lo + hi) / 2;
        if x < at(mid).0 {
            hi = mid;
        } else {
            lo = mid + 1;
        }
    }
    if lo == n {
        return at(n - 1).1;
    }
    let ((xa, ya), (xb, yb)) = (at(lo - 1), at(lo));
    let w = xb - xa;
    ya + (yb - ya) * if w > 0.0 { (x - xa) / w } else { 1.0 }
}

impl Table {
    /// Opacity per unit distance at value `f`, gradient magnitude `g`,
    /// below 1 (`transfer_table::MAX_ALPHA`).
    pub fn alpha(&self, f: f64, g: f64) -> f64 {
        let a = piecewise(&self.opacity, f) * piecewise(&self.gradient, g);
        a.clamp(0.0, crate::transfer_table::MAX_ALPHA)
    }

    /// sigma at value `f`, gradient magnitude `g`.
    pub fn sigma(&self, f: f64, g: f64) -> f64 {
        -(-self.alpha(f, g)).ln_1p() * self.density
    }

    /// The colour component tau reads: `channel` where that is 0, 1 or 2
    /// and the table has colour; `None` (a colour factor of 1) otherwise.
    /// The CPU reference renders a colour table one component at a time;
    /// the GPU casts all three in one walk (`tau_sigma_rgb` in
    /// `transfer.glsl`, reading `Params::transfer.table_colour` whole).
    pub fn component(&self) -> Option<usize> {
        let c = self.channel as usize;
        (c <= 2 && !self.colour.is_empty()).then_some(c)
    }

    /// The colour component tau carries at value `f` (1 for gray).
    pub fn colour(&self, f: f64) -> f64 {
        match self.component() {
            Some(c) => self.colour_component(c, f),
            None => 1.0,
        }
    }

    /// Colour component `c` (0, 1 or 2) at value `f`, whatever `channel`
    /// says; the table must have colour.
    pub fn colour_component(&self, c: usize, f: f64) -> f64 {
        piecewise_by(
            self.colour.len(),
            |i| (self.colour[i][0], self.colour[i][1 + c]),
            f,
        )
    }

    /// Whether no value in `[lo, hi]` has any opacity.
    pub fn clear_over(&self, lo: f64, hi: f64) -> bool {
        piecewise(&self.opacity, lo) == 0.0
            && piecewise(&self.opacity, hi) == 0.0
            && self
                .opacity
                .iter()
                .all(|p| p[1] == 0.0 || p[0] < lo || p[0] > hi)
    }

    /// The same table with tau carrying colour component `channel`.
    pub fn with_channel(&self, channel: u32) -> Table {
        Table {
            channel,
            ..self.clone()
        }
    }

    /// Whether the table has colour (renders in three components).
    pub fn is_colour(&self) -> bool {
        !self.colour.is_empty()
    }

    /// `table` in the renderer's units: `raw(v)` maps a physical value to
    /// the volume's raw value (increasing, affine), `grad_scale` a physical
    /// gradient magnitude per world unit to raw units per unit length, and
    /// `unit_length` is the world length of the renderer's unit. Colour
    /// maps interpolated in another space than RGB become linear RGB
    /// pieces; a function with more than `MAX_TABLE_POINTS` points is
    /// resampled to that many, evenly over its span (both stated in the
    /// docs: the renderer's table is what it renders exactly).
    pub fn from_preset(
        table: &crate::transfer_table::TransferTable,
        raw: impl Fn(f64) -> f64,
        grad_scale: f64,
        unit_length: f64,
    ) -> Table {
        use crate::layout::MAX_TABLE_POINTS;
        let cap = MAX_TABLE_POINTS as usize;
        let fit = |pts: Vec<[f64; 2]>| -> Vec<[f64; 2]> {
            if pts.len() <= cap {
                return pts;
            }
            let (a, b) = (pts[0][0], pts[pts.len() - 1][0]);
            (0..cap)
                .map(|i| {
                    let x = a + (b - a) * i as f64 / (cap - 1) as f64;
                    [x, piecewise(&pts, x)]
                })
                .collect()
        };
        let opacity = fit(table
            .opacity
            .points
            .iter()
            .map(|p| [raw(p[0]), p[1]])
            .collect());
        let gradient = table.gradient_opacity.as_ref().map_or(Vec::new(), |g| {
            fit(g.points.iter().map(|p| [p[0] * grad_scale, p[1]]).collect())
        });
        let colour = table
            .colour
            .linear_points(cap)
            .into_iter()
            .map(|p| [raw(p[0]), p[1], p[2], p[3]])
            .collect();
        Table {
            opacity,
            gradient,
            colour,
            density: unit_length / table.unit_distance,
            shade: table.shading.is_none_or(|s| s.shade),
            channel: crate::layout::CHANNEL_GRAY,
        }
    }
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
/// receives it precomputed in the parameter block (`Params::shading.halfway`).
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

/// sigma at value `f`, gradient magnitude `grad_len`: the table's, or
/// Levoy's surfaces'.
pub fn sigma_of(f: f64, grad_len: f64, tf: &Transfer) -> f64 {
    match &tf.table {
        Some(t) => t.sigma(f, grad_len),
        None => classify(f, grad_len, &tf.surfaces),
    }
}

/// (tau, sigma) at a point with value `f` and world-unit gradient `grad`.
pub fn tau_sigma(f: f64, grad: DVec3, tf: &Transfer) -> (f64, f64) {
    let sigma = sigma_of(f, grad.length(), tf);
    if sigma == 0.0 {
        return (0.0, 0.0);
    }
    if let Some(t) = &tf.table {
        let shade = if t.shade {
            phong(grad, &tf.shading)
        } else {
            255.0
        };
        return (shade * t.colour(f) * sigma, sigma);
    }
    (phong(grad, &tf.shading) * sigma, sigma)
}

impl Transfer {
    /// Checks what the GPU parameter block can hold and what the formulas
    /// need; the message names the bad entry.
    pub fn validate(&self) -> Result<(), String> {
        use crate::layout::{CHANNEL_GRAY, MAX_ISO, MAX_LIGHTS, MAX_TABLE_POINTS};
        if let Some(t) = &self.table {
            if !self.surfaces.is_empty() {
                return Err("give either [[iso]] surfaces or a [transfer] table, not both".into());
            }
            let cap = MAX_TABLE_POINTS as usize;
            for (what, n, least) in [
                ("scalar opacity", t.opacity.len(), 1),
                ("gradient opacity", t.gradient.len(), 0),
                ("colour", t.colour.len(), 0),
            ] {
                if n < least || n > cap {
                    return Err(format!(
                        "the {what} function needs {least}..={cap} control points, got {n}"
                    ));
                }
            }
            let sorted = |xs: &mut dyn Iterator<Item = f64>| {
                let v: Vec<f64> = xs.collect();
                v.iter().all(|x| x.is_finite()) && v.windows(2).all(|w| w[0] <= w[1])
            };
            let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
            if !sorted(&mut t.opacity.iter().map(|p| p[0]))
                || !sorted(&mut t.gradient.iter().map(|p| p[0]))
                || !sorted(&mut t.colour.iter().map(|p| p[0]))
            {
                return Err("transfer table control points must be finite and sorted".into());
            }
            if !t.opacity.iter().chain(&t.gradient).all(|p| unit(p[1]))
                || !t.colour.iter().all(|p| p[1..].iter().all(|&c| unit(c)))
            {
                return Err("transfer table opacities and colours must be in [0, 1]".into());
            }
            if !(t.density.is_finite() && t.density > 0.0) || t.channel > CHANNEL_GRAY {
                return Err(format!(
                    "transfer table density {} must be > 0 and channel {} at most {CHANNEL_GRAY}",
                    t.density, t.channel
                ));
            }
        } else if self.surfaces.is_empty() || self.surfaces.len() > MAX_ISO as usize {
            return Err(format!(
                "need 1..={MAX_ISO} [[iso]] surfaces (or a [transfer] table), got {}",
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

    /// Largest sigma the classification can produce: 1 - prod(1 - alpha_v);
    /// for a table, that of its largest opacity times its largest gradient
    /// factor.
    pub fn sigma_max(&self) -> f64 {
        if let Some(t) = &self.table {
            let top = |p: &[[f64; 2]]| p.iter().map(|p| p[1]).fold(0.0, f64::max);
            let g = if t.gradient.is_empty() {
                1.0
            } else {
                top(&t.gradient)
            };
            let a = (top(&t.opacity) * g).clamp(0.0, crate::transfer_table::MAX_ALPHA);
            return -(-a).ln_1p() * t.density;
        }
        1.0 - self
            .surfaces
            .iter()
            .map(|s| 1.0 - s.opacity)
            .product::<f64>()
    }
    /// Largest emission tau / sigma: the largest Phong intensity, 255
    /// (ambient + sum_l I_l (diffuse + specular)); for a table, its shade
    /// (that, or 255 unshaded) times the largest colour component (for a
    /// colour component's render, the largest of all three).
    pub fn shade_max(&self) -> f64 {
        let s = &self.shading;
        let phong = 255.0
            * (s.ambient
                + s.lights
                    .iter()
                    .map(|l| l.intensity * (s.diffuse + s.specular))
                    .sum::<f64>());
        match &self.table {
            None => phong,
            Some(t) => {
                let shade = if t.shade { phong } else { 255.0 };
                // Of a colour table, the largest of all three components,
                // whichever one a render carries: one bound for the three,
                // which share one attribute pass and tau scale (`tau_max`).
                let colour = if t.is_colour() {
                    t.colour
                        .iter()
                        .flat_map(|p| p[1..].iter().copied())
                        .fold(0.0, f64::max)
                } else {
                    1.0
                };
                shade * colour
            }
        }
    }

    /// Whether every value in `[lo, hi]`, with any gradient, is transparent
    /// after Catmull-Rom overshoot (`attributes::far_from_surfaces`): the
    /// attribute pass may then skip a region's reconstructions.
    pub fn transparent_over(&self, lo: f64, hi: f64) -> bool {
        match &self.table {
            None => crate::attributes::far_from_surfaces(lo, hi, &self.surfaces),
            Some(t) => {
                let m = f64::from(crate::layout::FAR_VALUE_MARGIN) * (hi - lo);
                t.clear_over(lo - m, hi + m)
            }
        }
    }

    /// The shape the shading passes are specialised for (the constants 0
    /// ..= 4 of `transfer.glsl`): iso surfaces, lights, and a table's
    /// scalar opacity, gradient opacity and colour points (none for gray).
    pub fn shape(&self) -> [u32; 5] {
        let n = |v: usize| v as u32;
        let (o, g, c) = self.table.as_ref().map_or((0, 0, 0), |t| {
            (n(t.opacity.len()), n(t.gradient.len()), n(t.colour.len()))
        });
        [
            n(self.surfaces.len()),
            n(self.shading.lights.len()),
            o,
            g,
            c,
        ]
    }

    /// Whether this renders in colour (a table with colour points).
    pub fn is_colour(&self) -> bool {
        self.table.as_ref().is_some_and(Table::is_colour)
    }

    /// The transfer function of colour component `channel` (0, 1, 2).
    pub fn channel(&self, channel: u32) -> Transfer {
        Transfer {
            table: self.table.as_ref().map(|t| t.with_channel(channel)),
            ..self.clone()
        }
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
            table: None,
        };
        let up = phong(DVec3::new(0.0, 0.0, 3.0), &sh);
        let down = phong(DVec3::new(0.0, 0.0, -3.0), &sh);
        assert_eq!(up, down);
        assert!((up - 255.0).abs() < 1e-12 && up <= tf.shade_max() + 1e-12);
        assert!((phong(DVec3::ZERO, &sh) - 25.5).abs() < 1e-12);
        assert!((phong(DVec3::X, &sh) - 25.5).abs() < 1e-12);
    }
}
