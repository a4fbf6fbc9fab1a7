//! What a ray does with its samples: composite them front to back (the
//! paper's emission-absorption model, `composite`), or project the
//! reconstructed value along the ray, as VTK's blend modes and napari's
//! 3-D rendering modes do: its largest value (maximum intensity
//! projection, MIP), its smallest (MinIP) or its mean (average). Mirrored
//! by `shaders/include/blend.glsl`.
//!
//! A projection reads the value field itself, not tau and sigma: R(SC)
//! reconstructs it with Catmull-Rom (`filter::reconstruct`'s value), (SC)R
//! interpolates the voxel values trilinearly (`filter::trilinear`), and
//! neither classifies nor shades. Its samples are the constant-step
//! casters' (the midpoints of the chord's `n` equal subintervals), so a
//! brick takes the same samples as the whole render.
//!
//! Gray levels: a projected raw value `v` is the gray level `v * 255 /
//! (2^bits - 1)` ([`gray_scale`]): the volume's raw range is the scene's
//! `[volume] window`, so this is the value mapped through the window. A
//! colour table colours the projected value on the host
//! (`Transfer::projection_colour`), as VTK's MIP does through its colour
//! function.
//!
//! The running state is the same for every backend and for bricks and
//! parts: the value so far (a gray level), whether any sample was taken,
//! and where the extreme sample lies. An average adds `v / n` per sample,
//! `n` the whole chord's subintervals, so the parts of one ray add up to
//! its mean; a MIP keeps the larger, a MinIP the smaller ([`combine`]).

use crate::params::layout;
use crate::picture::FloatImage;
use crate::stats::Rendered;
use crate::transfer::Table;

/// What a ray does with its samples.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Deserialize,
    serde::Serialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "lowercase")]
pub enum Blend {
    /// Front-to-back compositing of the classified, shaded samples.
    #[default]
    Composite,
    /// Maximum intensity projection: the largest value along the ray.
    Mip,
    /// Minimum intensity projection: the smallest value along the ray.
    Minip,
    /// The mean value along the ray's chord through the volume.
    Average,
}

impl Blend {
    /// Every blend, in the viewer's cycling order.
    pub const ALL: [Blend; 4] = [Blend::Composite, Blend::Mip, Blend::Minip, Blend::Average];

    pub fn name(self) -> &'static str {
        match self {
            Blend::Composite => "composite",
            Blend::Mip => "mip",
            Blend::Minip => "minip",
            Blend::Average => "average",
        }
    }

    /// `layout::BLEND_*`.
    pub fn id(self) -> u32 {
        match self {
            Blend::Composite => layout::BLEND_COMPOSITE,
            Blend::Mip => layout::BLEND_MIP,
            Blend::Minip => layout::BLEND_MINIP,
            Blend::Average => layout::BLEND_AVERAGE,
        }
    }

    /// Whether this blend projects the value (anything but compositing).
    pub fn projects(self) -> bool {
        self != Blend::Composite
    }

    /// The next blend in [`Blend::ALL`] (the viewer's key).
    pub fn next(self) -> Blend {
        let i = Blend::ALL.iter().position(|&b| b == self).unwrap_or(0);
        Blend::ALL[(i + 1) % Blend::ALL.len()]
    }
}

/// Running state of a projection along one ray (or a stretch of it).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Projection {
    /// The projected gray level so far: the extreme sample's, or for an
    /// average the sum of `v / n`.
    pub value: f64,
    /// Whether any sample was taken.
    pub hit: bool,
    /// Ray parameter of the extreme sample (MIP, MinIP; the first sample
    /// taken to reach the extreme value).
    pub at: f64,
}

/// Gray levels per raw value of a `bits`-bit volume: `255 / (2^bits - 1)`.
pub fn gray_scale(bits: u8) -> f64 {
    255.0 / ((1u32 << bits) - 1) as f64
}

/// Takes one sample of gray level `v` at ray parameter `t` into `acc`;
/// `inv_n` is one over the whole chord's subintervals (an average's
/// weight). A MIP keeps a larger value only when it is strictly larger,
/// so `at` is the first of equal extremes in the ray's order.
pub fn project_sample(acc: &mut Projection, blend: Blend, v: f64, inv_n: f64, t: f64) {
    let better = match blend {
        Blend::Mip => v > acc.value,
        Blend::Minip => v < acc.value,
        Blend::Average | Blend::Composite => false,
    };
    if blend == Blend::Average {
        acc.value += v * inv_n;
    } else if !acc.hit || better {
        acc.value = v;
        acc.at = t;
    }
    acc.hit = true;
}

/// The projection of a ray from two disjoint stretches of it, `front`
/// taken before `back` (bricks and parts). CPU only: the GPU's bricks
/// carry the state from one brick's dispatch to the next, which is
/// `project_sample` continued.
pub fn combine(front: Projection, back: Projection, blend: Blend) -> Projection {
    match (front.hit, back.hit) {
        (_, false) => front,
        (false, true) => back,
        (true, true) => match blend {
            Blend::Average | Blend::Composite => Projection {
                value: front.value + back.value,
                ..front
            },
            Blend::Mip if back.value > front.value => back,
            Blend::Minip if back.value < front.value => back,
            _ => front,
        },
    }
}

/// How far the true maximum (or minimum) of a field along a chord can lie
/// beyond the best of samples spaced `h` apart, where the field's second
/// derivative along the chord is at most `m2` in magnitude and its
/// extremum is interior (its derivative 0 there): the extremum is within
/// `h / 2` of a sample, and Taylor's theorem about it gives `m2 (h/2)^2 /
/// 2 = m2 h^2 / 8`. CPU only (docs/design.md, "Projections").
pub fn extremum_bound(h: f64, m2: f64) -> f64 {
    m2 * h * h / 8.0
}

/// The midpoint rule's error bound on a chord's mean value from samples
/// `h` apart, the field's second derivative along the chord at most `m2`:
/// `m2 h^2 / 24` per unit length, so over the mean as well (compositing's
/// quadrature with T = 1). CPU only.
pub fn mean_bound(h: f64, m2: f64) -> f64 {
    m2 * h * h / 24.0
}

/// The Taylor constant of a projection's sampling error: an extremum's
/// `m2 h^2 / 8` (MIP, MinIP), a mean's `m2 h^2 / 24` (average).
pub fn error_constant(blend: Blend) -> f64 {
    if blend == Blend::Average {
        24.0
    } else {
        8.0
    }
}

/// The subintervals of a region's segment of length `len` under a pixel
/// budget `e_raw` (raw units) where the field's second derivative along
/// the ray is at most `m2`: the fewest whose spacing `h = len / n` has
/// `m2 h^2 / k <= e_raw` (`k`: [`error_constant`], passed as `k`), one
/// where the field is flat, at most `layout::MAX_SEGMENT_SUBINTERVALS`.
pub fn projection_subintervals(len: f64, m2: f64, e_raw: f64, k: f64) -> u32 {
    if m2 <= 0.0 {
        return 1;
    }
    let h = (k * e_raw / m2).sqrt();
    (len / h)
        .ceil()
        .clamp(1.0, f64::from(layout::MAX_SEGMENT_SUBINTERVALS)) as u32
}

/// Colours a projection through a colour table: each pixel's projected
/// gray level taken back to its raw value (`/ scale`, `gray_scale`) and
/// coloured by the table's colour function, 255 at full component (its
/// opacity plays no part, as in VTK's MIP); pixels without a sample
/// stay black. The image becomes the colour's luma, as a composited
/// colour render's. CPU only: the host colours both backends' projections
/// (a part keeps its gray levels, which compose; `parts`).
pub fn colour_projection(r: &mut Rendered, table: &Table, scale: f64) {
    let plane = |c: usize| FloatImage {
        width: r.image.width,
        height: r.image.height,
        data: r
            .image
            .data
            .iter()
            .zip(&r.transmittance.data)
            .map(|(&v, &t)| {
                if t < 1.0 {
                    (255.0 * table.colour_component(c, f64::from(v) / scale)) as f32
                } else {
                    0.0
                }
            })
            .collect(),
    };
    let rgb = [plane(0), plane(1), plane(2)];
    r.image = crate::stats::luma(&rgb);
    r.colour = Some(Box::new(rgb));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_the_layout_constants_and_cycle() {
        let ids: Vec<u32> = Blend::ALL.iter().map(|b| b.id()).collect();
        assert_eq!(ids, [0, 1, 2, 3]);
        let mut b = Blend::Composite;
        for _ in 0..4 {
            b = b.next();
        }
        assert_eq!(b, Blend::Composite);
        assert!(!Blend::Composite.projects() && Blend::Average.projects());
    }

    /// The window's map, by hand: full scale is 255 gray levels at both
    /// bit depths (the closed-form tests take their expected gray levels
    /// through this function, so it is pinned here).
    #[test]
    fn gray_scale_maps_full_scale_to_255() {
        assert_eq!(gray_scale(8), 1.0);
        assert_eq!(gray_scale(16) * 65535.0, 255.0);
        assert_eq!(gray_scale(16), 255.0 / 65535.0);
    }

    /// Splitting a ray's samples at any point and combining the two
    /// stretches gives the whole ray's projection: what bricks and parts
    /// rely on.
    #[test]
    fn combine_of_stretches_is_the_whole() {
        let vs = [3.0, 7.5, 7.5, 1.0, 9.0, 9.0, 2.0];
        let n = vs.len() as f64;
        for blend in [Blend::Mip, Blend::Minip, Blend::Average] {
            let run = |range: std::ops::Range<usize>| {
                let mut acc = Projection::default();
                for i in range {
                    project_sample(&mut acc, blend, vs[i], 1.0 / n, i as f64);
                }
                acc
            };
            let whole = run(0..vs.len());
            for cut in 0..=vs.len() {
                let c = combine(run(0..cut), run(cut..vs.len()), blend);
                assert!((c.value - whole.value).abs() < 1e-12, "{blend:?} cut {cut}");
                assert_eq!((c.hit, c.at), (whole.hit, whole.at), "{blend:?} cut {cut}");
            }
        }
        let mip = {
            let mut a = Projection::default();
            for (i, &v) in vs.iter().enumerate() {
                project_sample(&mut a, Blend::Mip, v, 1.0, i as f64);
            }
            a
        };
        // The first of the equal maxima.
        assert_eq!((mip.value, mip.at), (9.0, 4.0));
    }

    /// The subintervals follow the bounds they keep: the step's constant
    /// is the one of `extremum_bound` / `mean_bound` (themselves checked
    /// against a parabola above and in tests/projections.rs), and the
    /// count is the hand-derived one: len 1, m2 800, a budget of 1 raw
    /// value gives h = sqrt(8 / 800) = 0.1, so 10 subintervals for a MIP,
    /// and h = sqrt(24 / 800) = 0.173 so 6 for an average.
    #[test]
    fn subintervals_keep_the_bound() {
        let (h, m2) = (0.37, 11.0);
        assert_eq!(
            m2 * h * h / error_constant(Blend::Mip),
            extremum_bound(h, m2)
        );
        assert_eq!(
            m2 * h * h / error_constant(Blend::Minip),
            extremum_bound(h, m2)
        );
        assert_eq!(
            m2 * h * h / error_constant(Blend::Average),
            mean_bound(h, m2)
        );
        assert_eq!(
            projection_subintervals(1.0, 800.0, 1.0, error_constant(Blend::Mip)),
            10
        );
        assert_eq!(
            projection_subintervals(1.0, 800.0, 1.0, error_constant(Blend::Average)),
            6
        );
        assert_eq!(projection_subintervals(3.0, 0.0, 1.0, 8.0), 1);
        let cap = layout::MAX_SEGMENT_SUBINTERVALS;
        assert_eq!(projection_subintervals(1.0, 1e30, 1e-3, 8.0), cap);
        // Whatever the count, the spacing keeps the bound.
        for (len, m2, e) in [(0.7, 123.0, 0.4), (1.3, 5.0, 2.0), (0.01, 900.0, 0.1)] {
            let n = projection_subintervals(len, m2, e, 8.0);
            assert!(extremum_bound(len / f64::from(n), m2) <= e * (1.0 + 1e-12));
        }
    }

    /// The extremum bound is attained: a parabola f = -m2 t^2 / 2 with its
    /// apex midway between two samples h apart.
    #[test]
    fn extremum_bound_is_attained_by_a_parabola() {
        let (h, m2) = (0.7, 3.0);
        let f = |t: f64| -m2 * t * t / 2.0;
        let best = f(h / 2.0).max(f(-h / 2.0));
        assert!((f(0.0) - best - extremum_bound(h, m2)).abs() < 1e-15);
    }
}
