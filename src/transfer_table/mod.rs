//! General transfer functions: piecewise-linear scalar opacity, colour and
//! gradient-magnitude opacity, as VTK's `vtkVolumeProperty` holds them and
//! as 3D Slicer and ParaView share them (`slicer`, `paraview`, the
//! built-in presets in `builtin`).
//!
//! Meaning, in precast's terms (the renderer's emission-absorption model,
//! `integral`):
//! - values are physical (the units of the volume's `window`, HU for CT);
//! - opacity is VTK's: the opacity of a slab `unit_distance` world units
//!   thick (`vtkVolumeProperty::ScalarOpacityUnitDistance`), so an image does
//!   not change with the step. The extinction per world unit is then
//!   `-ln(1 - alpha) / unit_distance`, with `alpha` the scalar opacity times
//!   the gradient opacity, capped at [`MAX_ALPHA`] (an opacity of 1 would be
//!   an infinite extinction);
//! - colour is sRGB in [0, 1], interpolated in the preset's colour space
//!   (`colour`).
//!
//! Control points outside the table's range take the nearest end's value
//! (VTK's clamping).

pub mod builtin;
pub mod colour;
pub mod paraview;
pub mod slicer;

use colour::ColourSpace;

/// The largest opacity per unit distance used: extinction is capped at
/// `-ln(1 - MAX_ALPHA) / unit_distance` (about 13.8 per unit distance), so
/// that a preset's opacity 1 stays finite.
pub const MAX_ALPHA: f64 = crate::layout::TABLE_MAX_ALPHA as f64;

/// A piecewise-linear function given by `(x, y)` control points with
/// non-decreasing x.
#[derive(Clone, Debug, PartialEq)]
pub struct Piecewise {
    pub points: Vec<[f64; 2]>,
}

/// A colour function given by `(x, r, g, b)` control points with
/// non-decreasing x, interpolated in `space`.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourMap {
    pub points: Vec<[f64; 4]>,
    pub space: ColourSpace,
}

/// Shading constants a preset carries (Slicer's volume property).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PresetShading {
    pub shade: bool,
    pub ambient: f64,
    pub diffuse: f64,
    pub specular: f64,
    pub specular_power: f64,
}

/// A whole transfer function.
#[derive(Clone, Debug, PartialEq)]
pub struct TransferTable {
    pub opacity: Piecewise,
    pub colour: ColourMap,
    pub gradient_opacity: Option<Piecewise>,
    /// World units of thickness the opacities are given for.
    pub unit_distance: f64,
    /// The preset's shading, where it came with one.
    pub shading: Option<PresetShading>,
}

/// Where in `xs` (sorted) `x` falls: the segment index `i` and the fraction
/// in `[x_i, x_{i+1}]`, or the clamped end.
fn locate(xs: impl Iterator<Item = f64> + Clone, n: usize, x: f64) -> (usize, f64) {
    let first = xs.clone().next().unwrap_or(0.0);
    if n < 2 || x <= first {
        return (0, 0.0);
    }
    let mut prev = first;
    for (i, xi) in xs.enumerate().skip(1) {
        if x < xi {
            let w = xi - prev;
            return (i - 1, if w > 0.0 { (x - prev) / w } else { 1.0 });
        }
        prev = xi;
    }
    (n - 2, 1.0)
}

fn check_sorted(xs: &[f64], what: &str) -> Result<(), String> {
    if xs.is_empty() {
        return Err(format!("{what} has no control points"));
    }
    if let Some(x) = xs.iter().find(|x| !x.is_finite()) {
        return Err(format!("{what}: control point at {x} is not finite"));
    }
    if let Some(i) = (1..xs.len()).find(|&i| xs[i] < xs[i - 1]) {
        return Err(format!(
            "{what}: control points must be in increasing order ({} after {})",
            xs[i],
            xs[i - 1]
        ));
    }
    Ok(())
}

impl Piecewise {
    pub fn eval(&self, x: f64) -> f64 {
        let (i, t) = locate(self.points.iter().map(|p| p[0]), self.points.len(), x);
        match (self.points.get(i), self.points.get(i + 1)) {
            (Some(a), Some(b)) => a[1] + (b[1] - a[1]) * t,
            (Some(a), None) => a[1],
            _ => 0.0,
        }
    }

    /// Sorted, finite, values in [0, 1].
    pub fn validate(&self, what: &str) -> Result<(), String> {
        let xs: Vec<f64> = self.points.iter().map(|p| p[0]).collect();
        check_sorted(&xs, what)?;
        if let Some(p) = self.points.iter().find(|p| !(0.0..=1.0).contains(&p[1])) {
            return Err(format!(
                "{what}: opacity {} at {} is outside [0, 1]",
                p[1], p[0]
            ));
        }
        Ok(())
    }

    /// The same function with every x mapped by `f` (increasing).
    pub fn map_x(&self, f: impl Fn(f64) -> f64) -> Piecewise {
        Piecewise {
            points: self.points.iter().map(|p| [f(p[0]), p[1]]).collect(),
        }
    }
}

impl ColourMap {
    /// The map as at most `cap` linear-RGB control points: its own points
    /// when it interpolates in RGB and has no more than `cap`; otherwise
    /// `cap` points evenly over its span, evaluated in its space (a jump
    /// between two points at one x becomes a steep ramp).
    pub fn linear_points(&self, cap: usize) -> Vec<[f64; 4]> {
        let pts = &self.points;
        if pts.len() <= 1 || (self.space == colour::ColourSpace::Rgb && pts.len() <= cap) {
            return pts.clone();
        }
        let (a, b) = (pts[0][0], pts[pts.len() - 1][0]);
        (0..cap)
            .map(|i| {
                let x = a + (b - a) * i as f64 / (cap - 1) as f64;
                let [r, g, bl] = self.eval(x);
                [x, r, g, bl]
            })
            .collect()
    }

    pub fn eval(&self, x: f64) -> [f64; 3] {
        let (i, t) = locate(self.points.iter().map(|p| p[0]), self.points.len(), x);
        let rgb = |p: &[f64; 4]| [p[1], p[2], p[3]];
        match (self.points.get(i), self.points.get(i + 1)) {
            (Some(a), Some(b)) => colour::interpolate(self.space, rgb(a), rgb(b), t),
            (Some(a), None) => rgb(a),
            _ => [0.0; 3],
        }
    }

    /// Sorted, finite, components in [0, 1].
    pub fn validate(&self, what: &str) -> Result<(), String> {
        let xs: Vec<f64> = self.points.iter().map(|p| p[0]).collect();
        check_sorted(&xs, what)?;
        if let Some(p) = self
            .points
            .iter()
            .find(|p| p[1..].iter().any(|c| !(0.0..=1.0).contains(c)))
        {
            return Err(format!(
                "{what}: colour {:?} at {} has a component outside [0, 1]",
                &p[1..],
                p[0]
            ));
        }
        Ok(())
    }

    pub fn map_x(&self, f: impl Fn(f64) -> f64) -> ColourMap {
        ColourMap {
            points: self
                .points
                .iter()
                .map(|p| [f(p[0]), p[1], p[2], p[3]])
                .collect(),
            space: self.space,
        }
    }
}

impl TransferTable {
    pub fn validate(&self) -> Result<(), String> {
        self.opacity.validate("scalar opacity")?;
        self.colour.validate("colour")?;
        if let Some(g) = &self.gradient_opacity {
            g.validate("gradient opacity")?;
        }
        if !(self.unit_distance.is_finite() && self.unit_distance > 0.0) {
            return Err(format!(
                "the opacity unit distance must be a finite number > 0, got {}",
                self.unit_distance
            ));
        }
        Ok(())
    }

    /// Opacity per unit distance at value `v` with gradient magnitude `g`
    /// (physical units per world unit).
    pub fn alpha(&self, v: f64, g: f64) -> f64 {
        let a = self.opacity.eval(v);
        let ga = self.gradient_opacity.as_ref().map_or(1.0, |p| p.eval(g));
        (a * ga).clamp(0.0, MAX_ALPHA)
    }

    /// Extinction per world unit at value `v`, gradient magnitude `g`.
    pub fn extinction(&self, v: f64, g: f64) -> f64 {
        -(1.0 - self.alpha(v, g)).ln() / self.unit_distance
    }

    /// The least and largest x of the opacity and colour points (infinite
    /// and negative infinite with none): the span [`rescaled`] maps.
    ///
    /// [`rescaled`]: TransferTable::rescaled
    pub fn span(&self) -> (f64, f64) {
        self.opacity
            .points
            .iter()
            .map(|p| p[0])
            .chain(self.colour.points.iter().map(|p| p[0]))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            })
    }

    /// The same transfer function with its values mapped linearly so that
    /// the span of its control points (opacity and colour together) becomes
    /// `[lo, hi]` (ParaView rescales a preset to the data range so).
    pub fn rescaled(&self, lo: f64, hi: f64) -> TransferTable {
        let (a, b) = self.span();
        let f = |x: f64| {
            if b > a {
                lo + (x - a) / (b - a) * (hi - lo)
            } else {
                lo
            }
        };
        TransferTable {
            opacity: self.opacity.map_x(f),
            colour: self.colour.map_x(f),
            ..self.clone()
        }
    }
}

/// Numbers out of a whitespace-separated list such as Slicer writes.
pub(crate) fn numbers(text: &str, what: &str) -> Result<Vec<f64>, String> {
    text.split_whitespace()
        .map(|w| {
            w.parse::<f64>()
                .map_err(|_| format!("{what}: '{w}' is not a number"))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Piecewise {
        Piecewise {
            points: vec![[0.0, 0.0], [10.0, 0.5], [10.0, 0.8], [20.0, 1.0]],
        }
    }

    #[test]
    fn piecewise_interpolates_clamps_and_jumps() {
        let p = ramp();
        assert_eq!(p.eval(-5.0), 0.0);
        assert_eq!(p.eval(5.0), 0.25);
        // Two points at the same x: a jump, the later one from x on.
        assert_eq!(p.eval(10.0), 0.8);
        assert!((p.eval(15.0) - 0.9).abs() < 1e-15);
        assert_eq!(p.eval(99.0), 1.0);
        let one = Piecewise {
            points: vec![[3.0, 0.4]],
        };
        assert_eq!(one.eval(-1.0), 0.4);
        assert_eq!(one.eval(7.0), 0.4);
    }

    #[test]
    fn opacity_is_per_unit_distance() {
        // Guards the VTK meaning: a slab of the unit distance has the
        // stated opacity, whatever the unit: 1 - exp(-extinction * d) =
        // alpha.
        for d in [0.5, 1.0, 3.2] {
            let t = TransferTable {
                opacity: Piecewise {
                    points: vec![[0.0, 0.3]],
                },
                colour: ColourMap {
                    points: vec![[0.0, 1.0, 1.0, 1.0]],
                    space: ColourSpace::Rgb,
                },
                gradient_opacity: Some(Piecewise {
                    points: vec![[0.0, 0.0], [100.0, 1.0]],
                }),
                unit_distance: d,
                shading: None,
            };
            let slab = 1.0 - (-t.extinction(0.0, 100.0) * d).exp();
            assert!((slab - 0.3).abs() < 1e-12, "{d}: {slab}");
            // Gradient opacity multiplies the scalar opacity.
            let slab = 1.0 - (-t.extinction(0.0, 50.0) * d).exp();
            assert!((slab - 0.15).abs() < 1e-12, "{d}: {slab}");
            // Opacity 1 stays finite.
            let full = TransferTable {
                opacity: Piecewise {
                    points: vec![[0.0, 1.0]],
                },
                ..t
            };
            assert!(full.extinction(0.0, 100.0).is_finite());
        }
    }

    #[test]
    fn bad_tables_are_refused_by_name() {
        let bad = Piecewise {
            points: vec![[1.0, 0.5], [0.0, 0.5]],
        };
        assert!(bad
            .validate("scalar opacity")
            .unwrap_err()
            .contains("increasing"));
        let bad = Piecewise {
            points: vec![[1.0, 1.5]],
        };
        assert!(bad.validate("x").unwrap_err().contains("outside [0, 1]"));
        let bad = Piecewise {
            points: vec![[f64::NAN, 0.5]],
        };
        assert!(bad.validate("x").unwrap_err().contains("not finite"));
        assert!(Piecewise { points: vec![] }
            .validate("x")
            .unwrap_err()
            .contains("no control points"));
        let bad = ColourMap {
            points: vec![[0.0, 0.5, 2.0, 0.0]],
            space: ColourSpace::Rgb,
        };
        assert!(bad
            .validate("colour")
            .unwrap_err()
            .contains("outside [0, 1]"));
    }

    #[test]
    fn rescale_maps_the_span() {
        let t = TransferTable {
            opacity: ramp(),
            colour: ColourMap {
                points: vec![[-10.0, 0.0, 0.0, 0.0], [20.0, 1.0, 1.0, 1.0]],
                space: ColourSpace::Rgb,
            },
            gradient_opacity: None,
            unit_distance: 1.0,
            shading: None,
        };
        let r = t.rescaled(0.0, 3.0);
        assert_eq!(r.colour.points[0][0], 0.0);
        assert_eq!(r.colour.points[1][0], 3.0);
        assert_eq!(r.opacity.points[0][0], 1.0);
        assert!(r.validate().is_ok());
    }
}
