//! Colour spaces a colour transfer function interpolates in, as ParaView
//! and VTK (`vtkColorTransferFunction`) name them: RGB, HSV, CIELAB and
//! Moreland's diverging Msh space, and "Step" (piecewise constant).
//!
//! Formulas: sRGB transfer curve and the sRGB-to-XYZ matrix of IEC
//! 61966-2-1, D65 white (0.9505, 1.0, 1.089); CIELAB of CIE 15; Msh and its
//! interpolation rule (a white midpoint between two saturated colours of
//! distant hue, the hue spin of an unsaturated end) from K. Moreland,
//! "Diverging Color Maps for Scientific Visualization", ISVC 2009. Colours
//! are sRGB components in [0, 1].

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

/// How colours between two control points are interpolated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Serialize)]
pub enum ColourSpace {
    #[serde(rename = "RGB")]
    Rgb,
    #[serde(rename = "HSV")]
    Hsv,
    #[serde(rename = "Lab")]
    Lab,
    #[serde(rename = "Diverging")]
    Diverging,
    #[serde(rename = "Step")]
    Step,
}

impl ColourSpace {
    /// The space named as ParaView's presets name it.
    pub fn from_name(name: &str) -> Option<ColourSpace> {
        Some(match name {
            "RGB" => ColourSpace::Rgb,
            "HSV" => ColourSpace::Hsv,
            "Lab" | "CIELAB" => ColourSpace::Lab,
            "Diverging" => ColourSpace::Diverging,
            "Step" => ColourSpace::Step,
            _ => return None,
        })
    }
}

/// The colour a fraction `t` in [0, 1] of the way from `a` to `b`.
pub fn interpolate(space: ColourSpace, a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    let lerp3 = |p: [f64; 3], q: [f64; 3], t: f64| {
        [
            p[0] + (q[0] - p[0]) * t,
            p[1] + (q[1] - p[1]) * t,
            p[2] + (q[2] - p[2]) * t,
        ]
    };
    match space {
        ColourSpace::Rgb => lerp3(a, b, t),
        ColourSpace::Step => {
            if t < 1.0 {
                a
            } else {
                b
            }
        }
        ColourSpace::Hsv => {
            let (p, mut q) = (rgb_to_hsv(a), rgb_to_hsv(b));
            // The shorter way round the hue circle (hue in [0, 1)).
            if q[0] - p[0] > 0.5 {
                q[0] -= 1.0;
            } else if p[0] - q[0] > 0.5 {
                q[0] += 1.0;
            }
            let mut h = lerp3(p, q, t);
            h[0] = h[0].rem_euclid(1.0);
            hsv_to_rgb(h)
        }
        ColourSpace::Lab => clamp01(lab_to_rgb(lerp3(rgb_to_lab(a), rgb_to_lab(b), t))),
        ColourSpace::Diverging => clamp01(diverging(a, b, t)),
    }
}

fn clamp01(c: [f64; 3]) -> [f64; 3] {
    c.map(|v| v.clamp(0.0, 1.0))
}

/// sRGB component to linear light.
fn linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light to an sRGB component.
fn gamma(c: f64) -> f64 {
    if c <= 0.0031308 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

const WHITE: [f64; 3] = [0.9505, 1.0, 1.089];

pub fn rgb_to_lab(c: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = c.map(linear);
    let xyz = [
        0.4124 * r + 0.3576 * g + 0.1805 * b,
        0.2126 * r + 0.7152 * g + 0.0722 * b,
        0.0193 * r + 0.1192 * g + 0.9505 * b,
    ];
    let f = |t: f64| {
        if t > 0.008856 {
            t.cbrt()
        } else {
            7.787 * t + 16.0 / 116.0
        }
    };
    let [fx, fy, fz] = [0, 1, 2].map(|i| f(xyz[i] / WHITE[i]));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

pub fn lab_to_rgb(lab: [f64; 3]) -> [f64; 3] {
    let fy = (lab[0] + 16.0) / 116.0;
    let fx = fy + lab[1] / 500.0;
    let fz = fy - lab[2] / 200.0;
    let inv = |f: f64| {
        if f.powi(3) > 0.008856 {
            f.powi(3)
        } else {
            (f - 16.0 / 116.0) / 7.787
        }
    };
    let [x, y, z] = [fx, fy, fz]
        .iter()
        .zip(WHITE)
        .map(|(&f, w)| inv(f) * w)
        .collect::<Vec<_>>()
        .try_into()
        .unwrap_or([0.0; 3]);
    // The inverse of the sRGB-to-XYZ matrix above.
    let r = 3.2406 * x - 1.5372 * y - 0.4986 * z;
    let g = -0.9689 * x + 1.8758 * y + 0.0415 * z;
    let b = 0.0557 * x - 0.2040 * y + 1.0570 * z;
    [r, g, b].map(|v| gamma(v.max(0.0)))
}

fn rgb_to_hsv(c: [f64; 3]) -> [f64; 3] {
    let max = c[0].max(c[1]).max(c[2]);
    let min = c[0].min(c[1]).min(c[2]);
    let d = max - min;
    let h = if d == 0.0 {
        0.0
    } else if max == c[0] {
        ((c[1] - c[2]) / d).rem_euclid(6.0) / 6.0
    } else if max == c[1] {
        ((c[2] - c[0]) / d + 2.0) / 6.0
    } else {
        ((c[0] - c[1]) / d + 4.0) / 6.0
    };
    let s = if max == 0.0 { 0.0 } else { d / max };
    [h, s, max]
}

fn hsv_to_rgb(hsv: [f64; 3]) -> [f64; 3] {
    let [h, s, v] = hsv;
    let h6 = (h * 6.0).rem_euclid(6.0);
    let i = h6.floor();
    let f = h6 - i;
    let (p, q, t) = (v * (1.0 - s), v * (1.0 - s * f), v * (1.0 - s * (1.0 - f)));
    match i as u32 {
        0 => [v, t, p],
        1 => [q, v, p],
        2 => [p, v, t],
        3 => [p, q, v],
        4 => [t, p, v],
        _ => [v, p, q],
    }
}

fn lab_to_msh(lab: [f64; 3]) -> [f64; 3] {
    let m = (lab[0] * lab[0] + lab[1] * lab[1] + lab[2] * lab[2]).sqrt();
    let s = if m > 0.0 {
        (lab[0] / m).clamp(-1.0, 1.0).acos()
    } else {
        0.0
    };
    [m, s, lab[2].atan2(lab[1])]
}

fn msh_to_lab(msh: [f64; 3]) -> [f64; 3] {
    let [m, s, h] = msh;
    [m * s.cos(), m * s.sin() * h.cos(), m * s.sin() * h.sin()]
}

/// Moreland's hue for an unsaturated end: the saturated end's hue spun by
/// an amount that keeps the map's lightness change perceptually even.
fn adjust_hue(m: f64, s: f64, h: f64, m_unsat: f64) -> f64 {
    if m >= m_unsat {
        return h;
    }
    let spin = s * (m_unsat * m_unsat - m * m).sqrt() / (m * s.sin());
    if h > -PI / 3.0 {
        h + spin
    } else {
        h - spin
    }
}

fn diverging(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    let mut p = lab_to_msh(rgb_to_lab(a));
    let mut q = lab_to_msh(rgb_to_lab(b));
    let mut t = t;
    // Two saturated, distinct colours: go through white.
    if p[1] > 0.05 && q[1] > 0.05 && angle_between(p[2], q[2]) > PI / 3.0 {
        let mid = p[0].max(q[0]).max(88.0);
        if t < 0.5 {
            q = [mid, 0.0, 0.0];
            t *= 2.0;
        } else {
            p = [mid, 0.0, 0.0];
            t = 2.0 * t - 1.0;
        }
    }
    if p[1] < 0.05 && q[1] > 0.05 {
        p[2] = adjust_hue(q[0], q[1], q[2], p[0]);
    } else if q[1] < 0.05 && p[1] > 0.05 {
        q[2] = adjust_hue(p[0], p[1], p[2], q[0]);
    }
    let msh = [0, 1, 2].map(|i| p[i] + (q[i] - p[i]) * t);
    lab_to_rgb(msh_to_lab(msh))
}

fn angle_between(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(2.0 * PI);
    d.min(2.0 * PI - d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3], tol: f64) -> bool {
        (0..3).all(|i| (a[i] - b[i]).abs() <= tol)
    }

    #[test]
    fn lab_round_trips_and_known_values() {
        // White is L = 100, a = b = 0; black 0; sRGB red is about (53.2,
        // 80.1, 67.2) (CIE 15 with the D65 white above).
        let w = rgb_to_lab([1.0; 3]);
        assert!(close(w, [100.0, 0.0, 0.0], 0.05), "{w:?}");
        assert!(close(rgb_to_lab([0.0; 3]), [0.0; 3], 1e-9));
        let r = rgb_to_lab([1.0, 0.0, 0.0]);
        assert!(close(r, [53.24, 80.09, 67.20], 0.1), "{r:?}");
        for c in [
            [0.2, 0.5, 0.9],
            [0.9, 0.1, 0.3],
            [0.5; 3],
            [0.01, 0.02, 0.03],
        ] {
            let back = lab_to_rgb(rgb_to_lab(c));
            assert!(close(back, c, 2e-4), "{c:?} -> {back:?}");
        }
    }

    #[test]
    fn every_space_hits_its_end_points() {
        let (a, b) = ([0.1, 0.4, 0.8], [0.9, 0.3, 0.1]);
        for s in [
            ColourSpace::Rgb,
            ColourSpace::Hsv,
            ColourSpace::Lab,
            ColourSpace::Diverging,
            ColourSpace::Step,
        ] {
            assert!(close(interpolate(s, a, b, 0.0), a, 2e-4), "{s:?} at 0");
            assert!(close(interpolate(s, a, b, 1.0), b, 2e-4), "{s:?} at 1");
        }
        assert_eq!(interpolate(ColourSpace::Step, a, b, 0.99), a);
        let m = interpolate(ColourSpace::Rgb, a, b, 0.5);
        assert!(close(m, [0.5, 0.35, 0.45], 1e-12));
    }

    #[test]
    fn diverging_cool_to_warm_midpoint_is_moreland_grey() {
        // Moreland 2009, Table: the cool-to-warm map from (59, 76, 192) to
        // (180, 4, 38) passes through (221, 221, 221) at its middle.
        let a = [59.0, 76.0, 192.0].map(|v| v / 255.0);
        let b = [180.0, 4.0, 38.0].map(|v| v / 255.0);
        let m = interpolate(ColourSpace::Diverging, a, b, 0.5);
        let want = [221.0 / 255.0; 3];
        assert!(close(m, want, 1.5 / 255.0), "{:?}", m.map(|v| v * 255.0));
        // And it stays a diverging map: blue side bluer than red, and back.
        let q = interpolate(ColourSpace::Diverging, a, b, 0.25);
        assert!(q[2] > q[0]);
        let q = interpolate(ColourSpace::Diverging, a, b, 0.75);
        assert!(q[0] > q[2]);
    }

    #[test]
    fn hsv_goes_the_short_way_round() {
        // Red to magenta: through hue 0.9, not through green.
        let c = interpolate(ColourSpace::Hsv, [1.0, 0.0, 0.0], [1.0, 0.0, 1.0], 0.5);
        assert!(close(c, [1.0, 0.0, 0.5], 1e-12), "{c:?}");
    }
}
