//! A scene's transfer function from its specs: `[[iso]]` surfaces (their
//! physical values through the volume's window), a `[transfer]` table (points,
//! a ParaView or Slicer file, or a built-in preset, rescaled), `[shading]`
//! and `[[light]]`; and the [`PresetContext`] that maps other presets into
//! the scene the same way (the viewer cycles them). Errors are plain text;
//! `Scene::parse` names the file.

use std::path::{Path, PathBuf};

use super::camera::unit;
use super::schema::{SceneFile, ShadingSpec, TransferSpec};
use super::value_text;
use super::volume::ValueMap;
use crate::camera::Camera;
use crate::layout::MAX_LIGHTS;
use crate::transfer::{IsoSurface, Light, Shading, Table, Transfer};
use crate::transfer_table::{self as tt, TransferTable};

/// How presets become this scene's renderer tables (`Scene::preset_table`).
#[derive(Clone, Debug)]
pub struct PresetContext {
    pub(super) values: ValueMap,
    pub(super) unit_length: f64,
    pub(super) unit_distance: Option<f64>,
    /// preset value -> physical value: `offset + scale v`.
    pub(super) preset_to_physical: (f64, f64),
    /// The preset or Slicer file of the scene's table.
    pub(super) file: Option<PathBuf>,
}

/// The scene's transfer function (surfaces or table, shading, lights) and
/// how presets map into it. Iso values are given in the volume's physical
/// values, like a table's, and become the renderer's raw values here; a
/// finite one outside what the volume's `bits` can hold is an error (its
/// surface could not appear: most likely a value in other units).
pub(super) fn transfer_of(
    file: &SceneFile,
    camera: &Camera,
    base: &Path,
    unit_length: f64,
    values: ValueMap,
    bits: u8,
) -> std::result::Result<(Transfer, PresetContext), String> {
    let max_raw = f64::from((1u32 << bits) - 1);
    let mut surfaces = Vec::with_capacity(file.iso.len());
    for (i, s) in file.iso.iter().enumerate() {
        let raw = values.raw(s.value);
        // With a [transfer] table too, `Transfer::validate` says "not both".
        if file.transfer.is_none() && s.value.is_finite() && !(0.0..=max_raw).contains(&raw) {
            return Err(format!(
                "iso[{i}].value {} lies outside the volume's values {}..={} (iso values, \
                 like a [transfer] table's, are in the units of the volume's window, or \
                 its stored values without one)",
                s.value,
                value_text(values.physical(0.0)),
                value_text(values.physical(max_raw)),
            ));
        }
        surfaces.push(IsoSurface { value: raw, ..*s });
    }
    // A transfer table, in physical values; its preset's shading stands
    // in for a missing [shading].
    let (preset, preset_to_physical) = match &file.transfer {
        Some(t) => {
            let (p, map) = transfer_table_from(t, base, unit_length)?;
            (Some(p), map)
        }
        None => (None, (0.0, 1.0)),
    };
    let sh = match (&file.shading, preset.as_ref().and_then(|p| p.shading)) {
        (Some(s), _) => s.clone(),
        (None, Some(p)) => ShadingSpec {
            ambient: p.ambient,
            diffuse: p.diffuse,
            specular: p.specular,
            shininess: p.specular_power,
            view: None,
        },
        (None, None) => ShadingSpec::default(),
    };
    let sh = &sh;
    let view = match sh.view {
        Some(v) => unit(v, "shading.view")?,
        None => (camera.eye - camera.target).normalize(),
    };
    if file.light.len() > MAX_LIGHTS as usize {
        return Err(format!(
            "at most {MAX_LIGHTS} [[light]] entries, got {}",
            file.light.len()
        ));
    }
    let mut lights = Vec::new();
    for (i, l) in file.light.iter().enumerate() {
        let direction = unit(l.direction, &format!("light[{i}].direction"))?;
        if !(l.intensity.is_finite() && l.intensity >= 0.0) {
            return Err(format!(
                "light[{i}].intensity must be >= 0, got {}",
                l.intensity
            ));
        }
        lights.push(Light {
            direction,
            intensity: l.intensity,
        });
    }
    if lights.is_empty() {
        lights.push(Light {
            direction: view,
            intensity: 1.0,
        });
    }
    let transfer = Transfer {
        surfaces,
        shading: Shading {
            ambient: sh.ambient,
            diffuse: sh.diffuse,
            specular: sh.specular,
            shininess: sh.shininess,
            view,
            lights,
        },
        table: preset.map(|p| {
            Table::from_preset(
                &p,
                |v| values.raw(v),
                values.scale() * unit_length,
                unit_length,
            )
        }),
    };

    let presets = PresetContext {
        values,
        unit_length,
        unit_distance: file.transfer.as_ref().and_then(|t| t.unit_distance),
        preset_to_physical,
        file: file.transfer.as_ref().and_then(|t| {
            t.preset
                .as_ref()
                .or(t.slicer.as_ref())
                .map(|p| base.join(p))
        }),
    };
    Ok((transfer, presets))
}

/// The `[transfer]` table in physical values, checked; errors name the
/// field, or the preset file and what in it is wrong. `unit_length` is the
/// default opacity unit distance (the smallest voxel spacing).
fn transfer_table_from(
    t: &TransferSpec,
    base: &Path,
    unit_length: f64,
) -> std::result::Result<(TransferTable, (f64, f64)), String> {
    let bases = [t.preset.is_some(), t.slicer.is_some(), t.builtin.is_some()];
    if bases.iter().filter(|&&b| b).count() > 1 {
        return Err(
            "[transfer] takes at most one of preset (a ParaView JSON file), slicer \
                    (a 3D Slicer .vp file) and builtin (a preset name)"
                .into(),
        );
    }
    if t.name.is_some() && t.preset.is_none() {
        return Err("[transfer] name picks a preset in a ParaView file: give preset too".into());
    }
    let read = |field: &str, p: &PathBuf| {
        let path = base.join(p);
        std::fs::read_to_string(&path)
            .map(|text| (text, path.clone()))
            .map_err(|e| format!("[transfer] {field} {}: {e}", path.display()))
    };
    // The base table: a preset (its span mapped by `rescale`), or points.
    let mut map = (0.0, 1.0);
    let mut table = if let Some(p) = &t.preset {
        let (text, path) = read("preset", p)?;
        tt::paraview::parse(&text, t.name.as_deref())
            .map_err(|e| format!("[transfer] preset {}: {e}", path.display()))?
    } else if let Some(p) = &t.slicer {
        let (text, path) = read("slicer", p)?;
        tt::slicer::parse(&text)
            .map_err(|e| format!("[transfer] slicer {}: {e}", path.display()))?
    } else if let Some(name) = &t.builtin {
        tt::builtin::get(name).map_err(|e| format!("[transfer] builtin: {e}"))?
    } else {
        if t.opacity.is_none() {
            return Err(
                "[transfer] needs opacity points, or a preset, slicer or builtin \
                        table (which opacity, gradient_opacity and colour points then replace)"
                    .into(),
            );
        }
        if t.rescale.is_some() {
            return Err(
                "[transfer] rescale maps a preset's values: the points are the \
                        volume's already"
                    .into(),
            );
        }
        TransferTable {
            opacity: tt::Piecewise { points: Vec::new() },
            colour: tt::ColourMap {
                points: Vec::new(),
                space: tt::colour::ColourSpace::Rgb,
            },
            gradient_opacity: None,
            unit_distance: unit_length,
            shading: None,
        }
    };
    if let Some([lo, hi]) = t.rescale {
        if !(lo.is_finite() && hi.is_finite() && hi > lo) {
            return Err(format!(
                "[transfer] rescale [{lo}, {hi}] must be finite with hi > lo"
            ));
        }
        // The affine `rescaled` applies: the span onto [lo, hi].
        let (a, b) = table.span();
        if b > a {
            let scale = (hi - lo) / (b - a);
            map = (lo - a * scale, scale);
        }
        table = table.rescaled(lo, hi);
    }
    // Points given replace the base's functions (in the volume's values).
    if let Some(p) = &t.opacity {
        table.opacity = tt::Piecewise { points: p.clone() };
    }
    if let Some(p) = &t.gradient_opacity {
        table.gradient_opacity = Some(tt::Piecewise { points: p.clone() });
    }
    if let Some(p) = &t.colour {
        table.colour.points = p.clone();
        table.colour.space = tt::colour::ColourSpace::Rgb;
    }
    if let Some(n) = &t.colour_space {
        if t.colour.is_none() {
            return Err(
                "[transfer] colour_space is for colour points (a preset names its own)".into(),
            );
        }
        table.colour.space = tt::colour::ColourSpace::from_name(n).ok_or_else(|| {
            format!("[transfer] colour_space: '{n}' is not one of RGB, HSV, Lab, Diverging, Step")
        })?;
    }
    table.unit_distance = t.unit_distance.unwrap_or(unit_length);
    // Checks naming the function; colour may be absent (a gray table).
    table
        .opacity
        .validate("opacity")
        .and_then(|_| match &table.gradient_opacity {
            Some(g) => g.validate("gradient_opacity"),
            None => Ok(()),
        })
        .and_then(|_| {
            if table.colour.points.is_empty() {
                Ok(())
            } else {
                table.colour.validate("colour")
            }
        })
        .map_err(|e| format!("[transfer] {e}"))?;
    if !(table.unit_distance.is_finite() && table.unit_distance > 0.0) {
        return Err(format!(
            "[transfer] unit_distance must be a finite number > 0, got {}",
            table.unit_distance
        ));
    }
    Ok((table, map))
}

#[cfg(test)]
mod tests {
    use super::super::tests::MINIMAL;
    use super::*;
    use crate::layout::CHANNEL_GRAY;

    /// A CT-like map: physical values -1000..=2000 onto 16 bits, so raw
    /// values are 65535 / 3000 per physical unit.
    fn ct() -> ValueMap {
        ValueMap::of(Some([-1000.0, 2000.0]), 16, 16)
    }

    /// `transfer_of` for MINIMAL's camera and `extra` appended (no
    /// `[[iso]]`: a table and surfaces together are refused elsewhere).
    fn build(extra: &str) -> std::result::Result<(Transfer, PresetContext), String> {
        let text = MINIMAL.replace(
            "[[iso]]\nvalue = 99.5\nopacity = 0.5\nthickness = 1.0\n",
            "",
        );
        let file: SceneFile = toml::from_str(&format!("{text}{extra}")).unwrap();
        let camera = super::super::camera::camera_from(
            &file.camera,
            (glam::DVec3::splat(-1.0), glam::DVec3::splat(1.0)),
            1.0,
        )
        .unwrap();
        transfer_of(&file, &camera, Path::new("."), 0.5, ct(), 16)
    }

    /// Points are given in physical values and become raw values through
    /// the volume's window (the window's ends exactly 0 and 65535); the
    /// gradient's magnitudes scale by raw units per world unit (the map's
    /// scale times the unit length), and the density is the unit length
    /// over the opacity's unit distance.
    #[test]
    fn builds_a_table_from_points() {
        let (t, presets) = build(
            "[transfer]\n\
             opacity = [[-1000.0, 0.0], [500.0, 0.25], [2000.0, 0.5]]\n\
             colour = [[-1000.0, 0.0, 0.0, 0.0], [2000.0, 1.0, 0.5, 0.25]]\n\
             gradient_opacity = [[0.0, 0.0], [100.0, 1.0]]\n\
             unit_distance = 2.0\n",
        )
        .unwrap();
        let table = t.table.expect("a [transfer] table");
        let map = ct();
        assert_eq!(
            table.opacity,
            vec![[0.0, 0.0], [map.raw(500.0), 0.25], [65535.0, 0.5]]
        );
        assert_eq!(map.raw(500.0), 1500.0 / 3000.0 * 65535.0);
        assert_eq!(
            table.colour,
            vec![[0.0, 0.0, 0.0, 0.0], [65535.0, 1.0, 0.5, 0.25]]
        );
        let grad = 100.0 * (map.scale() * 0.5);
        assert_eq!(table.gradient, vec![[0.0, 0.0], [grad, 1.0]]);
        assert_eq!(table.density, 0.5 / 2.0);
        assert!(table.shade);
        assert_eq!(table.channel, CHANNEL_GRAY);
        assert!(t.surfaces.is_empty());
        assert_eq!(presets.unit_distance, Some(2.0));
        assert_eq!(presets.preset_to_physical, (0.0, 1.0));
        assert_eq!(presets.file, None);
    }

    /// A built-in preset rescaled onto a span: the context records the
    /// affine that took the preset's span onto `rescale`, so the viewer's
    /// other presets land on the same values.
    #[test]
    fn records_a_preset_rescale() {
        let (t, presets) = build("[transfer]\nbuiltin = \"ct-bone\"\nrescale = [0.0, 1000.0]\n")
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(t.table.is_some());
        let base = tt::builtin::get("ct-bone").unwrap();
        let (a, b) = base.span();
        let scale = 1000.0 / (b - a);
        assert_eq!(presets.preset_to_physical, (0.0 - a * scale, scale));
    }

    /// Each malformed table is refused with the field named.
    #[test]
    fn refuses_malformed_tables() {
        for (bad, needle) in [
            ("[transfer]\n", "[transfer] needs opacity points"),
            (
                "[transfer]\nopacity = [[0.0, 0.0]]\nrescale = [0.0, 1.0]\n",
                "[transfer] rescale maps a preset's values",
            ),
            (
                "[transfer]\nopacity = [[0.0, 0.0]]\ncolour_space = \"Lab\"\n",
                "[transfer] colour_space is for colour points",
            ),
            (
                "[transfer]\nopacity = [[0.0, 0.0]]\nunit_distance = 0.0\n",
                "[transfer] unit_distance must be a finite number > 0, got 0",
            ),
            (
                "[transfer]\nbuiltin = \"ct-bone\"\nslicer = \"x.vp\"\n",
                "[transfer] takes at most one of preset",
            ),
            (
                "[transfer]\nname = \"x\"\nopacity = [[0.0, 0.0]]\n",
                "[transfer] name picks a preset",
            ),
        ] {
            let e = build(bad).map(|_| ()).unwrap_err();
            assert!(e.starts_with(needle), "{bad}: {e}");
        }
    }
}
