//! The scene's volume ([`SceneVolume`]) from its `[volume]` table
//! (synthetic, a volume file or a raw file, cropped, windowed, streamed
//! beyond the host memory budget) or from samples in memory (the Python
//! package's arrays), and the [`ValueMap`] between the scene's physical
//! values and the renderer's raw ones, which is the volume's own [`Window`].

use std::path::Path;

use super::schema::VolumeSpec;
use super::LoadOptions;
use crate::error::Result;
use crate::formats::{self, raw::RawSpec, FileVolume};
use crate::orientation::Orientation;
use crate::source::{self, VolumeSource};
use crate::volume::{self, Volume, VolumeError, Window};

/// How a physical value of the volume's file (its `window`'s units) maps to
/// the renderer's raw value: the [`Window`] that `FileVolume::to_volume`
/// quantizes the voxels through, before its clamp and rounding (so the
/// window's ends map exactly to 0 and `max`, and an iso value to the voxels
/// it was written for).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct ValueMap {
    window: Window,
}

impl ValueMap {
    /// Stored values as they are (`(v - 0) / (1 - 0) * 1` is `v` exactly).
    const IDENTITY: ValueMap = ValueMap {
        window: Window::new(0.0, 1.0, 1.0),
    };

    /// The map of `FileVolume::to_volume(window, bits)` for a file of
    /// `file_bits` stored bits giving a volume of `out_bits`.
    pub(super) fn of(window: Option<[f64; 2]>, file_bits: u8, out_bits: u8) -> ValueMap {
        let max = |b: u8| f64::from((1u32 << b) - 1);
        let window = match window {
            Some([lo, hi]) => Window::new(lo, hi, max(out_bits)),
            // `to_volume` requantizes the stored range `[0, 2^b - 1]`.
            None if file_bits != out_bits => Window::new(0.0, max(file_bits), max(out_bits)),
            None => return ValueMap::IDENTITY,
        };
        ValueMap { window }
    }

    /// Raw units per physical unit.
    pub(super) fn scale(&self) -> f64 {
        self.window.scale()
    }

    /// The renderer's raw value of the physical value `v` (unrounded).
    pub(super) fn raw(&self, v: f64) -> f64 {
        self.window.to_raw(v)
    }

    /// The physical value for raw value `r`: the one of fewest significant
    /// digits that maps back to `r` exactly, found by rounding the affine
    /// inverse (so an iso value a scene gave comes back as written, bit for
    /// bit); where none does (not every raw value has a physical one, since
    /// `v - lo` rounds at the scale of `lo`: a viewer's edit in raw steps),
    /// the closest of the inverse and its neighbours within 8 ulps.
    pub(super) fn physical(&self, r: f64) -> f64 {
        let p = self.window.to_physical(r);
        if !p.is_finite() {
            return p;
        }
        for digits in 1..=17 {
            let q = format!("{:.*e}", digits - 1, p).parse::<f64>().unwrap_or(p);
            if self.raw(q) == r {
                return q;
            }
        }
        let miss = |q: f64| (self.raw(q) - r).abs();
        let (mut best, mut up, mut down) = (p, p, p);
        for _ in 0..8 {
            up = next_float(up, true);
            down = next_float(down, false);
            for q in [up, down] {
                if miss(q) < miss(best) {
                    best = q;
                }
            }
        }
        best
    }
}

/// The next f64 after a finite `x` towards +inf (`up`) or -inf
/// (`f64::next_up` / `next_down`, stable only since Rust 1.86).
fn next_float(x: f64, up: bool) -> f64 {
    if x == 0.0 {
        let tiny = f64::from_bits(1);
        return if up { tiny } else { -tiny };
    }
    let b = x.to_bits();
    f64::from_bits(if (x > 0.0) == up { b + 1 } else { b - 1 })
}

/// A file's volume and the map of its values: streamed box by box from
/// `probe` where the volume is over the host `budget` (`VolumeSource::stream`),
/// else read (`load`, of the crop `region` if any) and requantized through
/// `window` to `bits`. The scene's `file` and `raw` volumes share it.
fn file_volume(
    probe: Option<formats::Probe>,
    region: Option<formats::Region>,
    window: Option<[f64; 2]>,
    bits: Option<u8>,
    budget: u64,
    load: impl FnOnce(Option<&formats::Region>) -> std::result::Result<FileVolume, VolumeError>,
) -> Result<(VolumeSource, ValueMap, Orientation)> {
    if let Some(probe) = probe {
        let file_bits = probe.scalar.bits();
        let orientation = match &region {
            Some(r) => probe.orientation.cropped(r.start, probe.spacing),
            None => probe.orientation,
        };
        if let Some(s) = VolumeSource::stream(probe, region, window, bits, budget)? {
            let map = ValueMap::of(window, file_bits, s.bits());
            return Ok((s, map, orientation));
        }
    }
    let file = load(region.as_ref())?;
    let v = file.to_volume(window, bits)?;
    let map = ValueMap::of(window, file.samples.scalar().bits(), v.bits);
    Ok((v.into(), map, file.orientation))
}

/// A scene's volume as loaded: the renderer's volume, the map between the
/// scene's physical values and its raw ones, and where it lies in the
/// patient. A scene file's `[volume]` table gives one
/// ([`SceneVolume::from_value`] for the table as a tree); the Python
/// package makes one from an array ([`SceneVolume::from_samples`]).
#[derive(Clone, Debug)]
pub struct SceneVolume {
    pub source: VolumeSource,
    pub(super) values: ValueMap,
    pub orientation: Orientation,
}

impl SceneVolume {
    /// The volume `spec` describes (paths relative to `base`): a file's own
    /// orientation, and for synthetic volumes and raw files (which store
    /// none) axes along R, A, S centred at the origin, so that patient
    /// space is the world.
    pub(super) fn load(spec: VolumeSpec, base: &Path, opts: &LoadOptions) -> Result<SceneVolume> {
        let (source, values, orientation) = load_source(spec, base, opts)?;
        let orientation = orientation.unwrap_or_else(|| centred(source.dims(), source.spacing()));
        Ok(SceneVolume {
            source,
            values,
            orientation,
        })
    }

    /// The volume of a `[volume]` table given as a tree (`value`, keys as
    /// the scene file's; `label` names it in errors).
    pub fn from_value(
        value: serde_json::Value,
        label: &Path,
        base: &Path,
        opts: &LoadOptions,
    ) -> Result<SceneVolume> {
        let spec: VolumeSpec =
            crate::tree::from_tree(value).map_err(|e| crate::error::Error::Scene {
                path: label.to_path_buf(),
                msg: format!("volume: {e}"),
            })?;
        SceneVolume::load(spec, base, opts)
    }

    /// The volume of samples held in memory, through `window` to `bits` as
    /// a file's (`FileVolume::to_volume`), placed in the patient by
    /// `orientation`, or without one with axes along R, A, S centred at
    /// the origin (as a raw file's).
    pub fn from_samples(
        samples: FileVolume,
        window: Option<[f64; 2]>,
        bits: Option<u8>,
        orientation: Option<Orientation>,
    ) -> Result<SceneVolume> {
        let file_bits = samples.samples.scalar().bits();
        let v = samples.into_volume(window, bits)?;
        let values = ValueMap::of(window, file_bits, v.bits);
        let orientation = orientation.unwrap_or_else(|| centred(v.dims, v.spacing));
        Ok(SceneVolume {
            source: v.into(),
            values,
            orientation,
        })
    }

    /// The scene's physical value of the renderer's raw value `raw`.
    pub fn physical_value(&self, raw: f64) -> f64 {
        self.values.physical(raw)
    }
}

/// Axes along R, A, S with the volume's centre at the origin.
fn centred(dims: [u32; 3], spacing: [f64; 3]) -> Orientation {
    let half = (glam::DVec3::from_array(dims.map(f64::from)) - 1.0)
        * 0.5
        * glam::DVec3::from_array(spacing);
    Orientation {
        axes: glam::DMat3::IDENTITY,
        origin: -half,
    }
}

/// [`SceneVolume::load`]'s source and map, and the file's orientation (`None`
/// where there is no file orientation).
fn load_source(
    spec: VolumeSpec,
    base: &Path,
    opts: &LoadOptions,
) -> Result<(VolumeSource, ValueMap, Option<Orientation>)> {
    let budget = |scene: Option<u64>| {
        opts.host_memory_budget
            .or(scene)
            .unwrap_or_else(source::default_host_budget)
    };
    let id = |v: Volume| (VolumeSource::from(v), ValueMap::IDENTITY, None);
    let some = |(s, m, o): (VolumeSource, ValueMap, Orientation)| (s, m, Some(o));
    Ok(match spec {
        VolumeSpec::MarschnerLobb { size, bits } => id(volume::marschner_lobb(size, bits)?),
        VolumeSpec::SheppLogan {
            size,
            bits,
            noise,
            seed,
        } => id(volume::shepp_logan(size, bits, noise, seed)?),
        VolumeSpec::File {
            path,
            crop,
            window,
            bits,
            frame,
            series,
            spacing,
            host_memory_budget,
        } => {
            let path = base.join(path);
            if let Some(s) = spacing {
                volume::check_spacing(s).map_err(|e| formats::in_file(&path, e))?;
            }
            let region = crop.map(|c| c.region());
            let pick = formats::Pick { frame, series };
            // A picked volume is read whole (NIfTI and DICOM are not
            // streamed).
            let whole = pick == formats::Pick::default();
            let probe = if whole {
                formats::probe_path(&path)?
            } else {
                None
            }
            .map(|mut p| {
                p.spacing = spacing.unwrap_or(p.spacing);
                p
            });
            let b = budget(host_memory_budget);
            // A crop reads only its box where the format allows
            // (`formats::load_path_region`).
            some(file_volume(probe, region, window, bits, b, |region| {
                let mut v = match (region, whole) {
                    (Some(r), true) => formats::load_path_region(&path, r),
                    (None, true) => formats::load_path(&path),
                    (Some(r), false) => formats::load_path_picked(&path, &pick)?.crop(r),
                    (None, false) => formats::load_path_picked(&path, &pick),
                }?;
                v.spacing = spacing.unwrap_or(v.spacing);
                Ok(v)
            })?)
        }
        VolumeSpec::Raw {
            path,
            dims,
            scalar,
            endian,
            spacing,
            header_bytes,
            crop,
            window,
            bits,
            host_memory_budget,
        } => {
            let path = base.join(path);
            let spec = RawSpec {
                dims,
                scalar,
                endian,
                spacing,
                header_bytes,
            };
            let region = crop.map(|c| c.region());
            let probe = Some(formats::raw::probe(&path, &spec));
            let b = budget(host_memory_budget);
            let (s, m, _) = file_volume(probe, region, window, bits, b, |region| {
                formats::raw::load_region(&path, &spec, region)
            })?;
            (s, m, None)
        }
        VolumeSpec::Ramp {
            dims,
            bits,
            axis,
            offset,
            slope,
            spacing,
        } => {
            let v = volume::linear_ramp(dims, bits, axis, offset, slope)?;
            id(Volume::new(v.dims, spacing, v.bits, v.data)?)
        }
        VolumeSpec::Constant { dims, bits, value } => id(volume::constant(dims, bits, value)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::formats::{FileVolume, Samples};

    /// Windows a scene gives, at both output precisions, with a short
    /// value inside each: a CT's HU range, the Jaw's raw window, a float
    /// window whose width is inexact in binary (0.7 - -0.1 is not 0.8),
    /// and a negative-only one.
    const WINDOWS: [[f64; 3]; 4] = [
        [-1000.0, 2000.0, 500.0],
        [0.0, 3926.0, 1963.0],
        [-0.1, 0.7, 0.3],
        [-2048.5, -12.25, -1030.375],
    ];

    /// The window's ends are exact both ways at 8 and 16 bits: `lo` maps
    /// to raw 0 and `hi` to the top (the formula divides the width by
    /// itself), and the top and 0 map back to the values as written (the
    /// inverse's shortest decimal that maps back, not the affine inverse,
    /// which can be off by an ulp), so an iso value at an end survives a
    /// saved view.
    #[test]
    fn window_ends_round_trip() {
        for bits in [8u8, 16] {
            let max = f64::from((1u32 << bits) - 1);
            for [lo, hi, mid] in WINDOWS {
                let m = ValueMap::of(Some([lo, hi]), 16, bits);
                assert_eq!(m.raw(lo), 0.0, "[{lo}, {hi}] at {bits}");
                assert_eq!(m.raw(hi), max, "[{lo}, {hi}] at {bits}");
                assert_eq!(m.physical(0.0), lo, "[{lo}, {hi}] at {bits}");
                assert_eq!(m.physical(max), hi, "[{lo}, {hi}] at {bits}");
                assert_eq!(m.scale(), max / (hi - lo));
                // A value inside maps back as written too.
                assert_eq!(m.physical(m.raw(mid)), mid, "[{lo}, {hi}] at {bits}");
            }
        }
    }

    /// Without a window: a file at the volume's precision is the identity
    /// (the raw values are the stored ones, bit for bit), and one of 16
    /// stored bits given `bits = 8` maps its full range 0..=65535 onto
    /// 0..=255, the requantization `to_volume` does.
    #[test]
    fn maps_without_a_window() {
        let id = ValueMap::of(None, 8, 8);
        assert_eq!(id, ValueMap::IDENTITY);
        for v in [0.0, 0.5, 91.5, 255.0, -0.0, 1e-300] {
            assert_eq!(id.raw(v).to_bits(), v.to_bits());
            assert_eq!(id.physical(v), v);
        }
        let down = ValueMap::of(None, 16, 8);
        assert_eq!(down.raw(0.0), 0.0);
        assert_eq!(down.raw(65535.0), 255.0);
        assert_eq!(down.physical(255.0), 65535.0);
        assert_eq!(down.physical(0.0), 0.0);
        let up = ValueMap::of(None, 8, 16);
        assert_eq!(up.raw(255.0), 65535.0);
        assert_eq!(up.physical(65535.0), 255.0);
    }

    /// The map is the one the voxels went through: every voxel that
    /// `FileVolume::to_volume` stores is the map's raw value of the file's
    /// value, clamped and rounded, so an iso value between two voxel values
    /// stays between them in raw units.
    #[test]
    fn agrees_with_the_voxels() {
        let values: Vec<i16> = (-1100..=2100).step_by(7).collect();
        let n = values.len() as u32;
        let f = FileVolume::new(
            Path::new("t.raw"),
            [n, 1, 1],
            [1.0; 3],
            Samples::I16(values.clone()),
            (1.0, 0.0),
        )
        .unwrap();
        for bits in [8u8, 16] {
            let max = f64::from((1u32 << bits) - 1);
            let v = f.to_volume(Some([-1000.0, 2000.0]), Some(bits)).unwrap();
            let m = ValueMap::of(Some([-1000.0, 2000.0]), 16, bits);
            for (i, &x) in values.iter().enumerate() {
                let expect = m.raw(f64::from(x)).clamp(0.0, max).round();
                assert_eq!(f64::from(v.data[i]), expect, "{x} at {bits} bits");
            }
        }
    }

    /// A raw value with no physical value mapping exactly onto it (a
    /// viewer's edit in raw steps) gets the nearest one, within an ulp or
    /// so of the raw value.
    #[test]
    fn physical_of_an_unreachable_raw_value() {
        let m = ValueMap::of(Some([-1000.0, 2000.0]), 16, 16);
        for r in [0.1, 1234.567, 65534.9] {
            let p = m.physical(r);
            assert!((m.raw(p) - r).abs() <= 1e-9 * r.max(1.0), "{r} -> {p}");
        }
    }

    #[test]
    fn next_float_steps_one_ulp() {
        assert_eq!(next_float(1.0, true), 1.0 + f64::EPSILON);
        assert_eq!(next_float(1.0, false), 1.0 - f64::EPSILON / 2.0);
        assert_eq!(next_float(-1.0, true), -1.0 + f64::EPSILON / 2.0);
        assert_eq!(next_float(0.0, true), f64::from_bits(1));
        assert_eq!(next_float(0.0, false), -f64::from_bits(1));
    }
}
