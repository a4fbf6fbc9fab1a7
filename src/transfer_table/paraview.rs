//! ParaView colour-map presets (JSON, as ParaView's "Export" writes them and
//! as its `ColorMaps.json` ships them): a list of presets (or one), each an
//! object with `Name`, `ColorSpace`, `RGBPoints` (quadruples `x r g b`) and
//! optionally `Points` (the opacity function, quadruples `x y midpoint
//! sharpness`). precast interpolates opacity linearly, which is ParaView's
//! curve at midpoint 0.5 and sharpness 0 (what ParaView writes unless the
//! curve was edited); other midpoints or sharpnesses, indexed (categorical)
//! maps and unknown colour spaces are refused by name. A preset without
//! `Points` is opaque: opacity 1 everywhere, as ParaView's default opacity
//! function is a ramp the user edits, not part of the colour map.
//! `ColorSpace` defaults to RGB (`vtkColorTransferFunction`'s default).

use serde_json::Value;

use super::colour::ColourSpace;
use super::{ColourMap, Piecewise, TransferTable};

fn numbers(v: &Value, key: &str, arity: usize, name: &str) -> Result<Vec<Vec<f64>>, String> {
    let arr = v
        .as_array()
        .ok_or_else(|| format!("preset '{name}': {key} must be an array of numbers"))?;
    let nums: Vec<f64> = arr
        .iter()
        .map(|x| {
            x.as_f64()
                .ok_or_else(|| format!("preset '{name}': {key} holds {x}, not a number"))
        })
        .collect::<Result<_, _>>()?;
    if nums.is_empty() || nums.len() % arity != 0 {
        return Err(format!(
            "preset '{name}': {key} needs groups of {arity} numbers, got {}",
            nums.len()
        ));
    }
    Ok(nums.chunks(arity).map(|c| c.to_vec()).collect())
}

/// The names of the presets in a file's text.
pub fn names(text: &str) -> Result<Vec<String>, String> {
    Ok(presets(text)?
        .iter()
        .map(|p| {
            p.get("Name")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_string()
        })
        .collect())
}

fn presets(text: &str) -> Result<Vec<Value>, String> {
    let v: Value = serde_json::from_str(text).map_err(|e| format!("not JSON: {e}"))?;
    match v {
        Value::Array(a) => Ok(a),
        o @ Value::Object(_) => Ok(vec![o]),
        _ => Err("a ParaView preset file holds a list of presets".into()),
    }
}

/// The preset called `name` (or the only one, when `name` is `None`).
pub fn parse(text: &str, name: Option<&str>) -> Result<TransferTable, String> {
    let all = presets(text)?;
    let label = |p: &Value| {
        p.get("Name")
            .and_then(Value::as_str)
            .unwrap_or("")
            .to_string()
    };
    let preset = match name {
        Some(n) => all.iter().find(|p| label(p) == n).ok_or_else(|| {
            let names: Vec<String> = all.iter().map(label).collect();
            format!("no preset named '{n}' (the file has: {})", names.join(", "))
        })?,
        None if all.len() == 1 => &all[0],
        None => {
            let names: Vec<String> = all.iter().map(label).collect();
            return Err(format!(
                "the file has {} presets; name one (`name = \"...\"`): {}",
                all.len(),
                names.join(", ")
            ));
        }
    };
    let name = label(preset);
    if preset.get("IndexedColors").is_some() {
        return Err(format!(
            "preset '{name}' is an indexed (categorical) map; precast takes continuous ones"
        ));
    }
    let space = match preset.get("ColorSpace") {
        None => ColourSpace::Rgb,
        Some(s) => {
            let s = s.as_str().unwrap_or("");
            ColourSpace::from_name(s).ok_or_else(|| {
                format!(
                    "preset '{name}': colour space '{s}' is not one of RGB, HSV, Lab, Diverging, Step"
                )
            })?
        }
    };
    let rgb = preset
        .get("RGBPoints")
        .ok_or_else(|| format!("preset '{name}' has no RGBPoints"))?;
    let colour = ColourMap {
        points: numbers(rgb, "RGBPoints", 4, &name)?
            .into_iter()
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
        space,
    };
    let opacity = match preset.get("Points") {
        None => {
            let x = colour.points.first().map_or(0.0, |p| p[0]);
            Piecewise {
                points: vec![[x, 1.0]],
            }
        }
        Some(p) => {
            let q = numbers(p, "Points", 4, &name)?;
            if let Some(c) = q.iter().find(|c| c[2] != 0.5 || c[3] != 0.0) {
                return Err(format!(
                    "preset '{name}': the opacity point at {} has midpoint {} and sharpness {}; \
                     precast interpolates opacity linearly (midpoint 0.5, sharpness 0)",
                    c[0], c[2], c[3]
                ));
            }
            Piecewise {
                points: q.into_iter().map(|c| [c[0], c[1]]).collect(),
            }
        }
    };
    let t = TransferTable {
        opacity,
        colour,
        gradient_opacity: None,
        unit_distance: 1.0,
        shading: None,
    };
    t.validate().map_err(|e| format!("preset '{name}': {e}"))?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    // Two presets in ParaView's export layout, written here by hand (the
    // first with ParaView's "Cool to Warm" colour points).
    const FILE: &str = r#"[
      {"ColorSpace": "Diverging", "Name": "Cool to Warm", "NanColor": [1, 1, 0],
       "RGBPoints": [0, 0.231373, 0.298039, 0.752941, 0.5, 0.865003, 0.865003, 0.865003,
                     1, 0.705882, 0.0156863, 0.14902]},
      {"ColorSpace": "RGB", "Name": "Ramp",
       "RGBPoints": [-1000, 0, 0, 0, 1000, 1, 0.5, 0.25],
       "Points": [-1000, 0, 0.5, 0, 200, 0.4, 0.5, 0, 1000, 0.9, 0.5, 0]}
    ]"#;

    #[test]
    fn presets_import_to_their_points() {
        assert_eq!(names(FILE).unwrap(), vec!["Cool to Warm", "Ramp"]);
        let c = parse(FILE, Some("Cool to Warm")).unwrap();
        assert_eq!(c.colour.space, ColourSpace::Diverging);
        assert_eq!(c.colour.points.len(), 3);
        assert_eq!(c.colour.points[1], [0.5, 0.865003, 0.865003, 0.865003]);
        assert_eq!(c.opacity.points, vec![[0.0, 1.0]], "no Points: opaque");
        let r = parse(FILE, Some("Ramp")).unwrap();
        assert_eq!(r.colour.space, ColourSpace::Rgb);
        assert_eq!(
            r.opacity.points,
            vec![[-1000.0, 0.0], [200.0, 0.4], [1000.0, 0.9]]
        );
        assert_eq!(r.colour.eval(0.0), [0.5, 0.25, 0.125]);
        assert!((r.opacity.eval(-400.0) - 0.2).abs() < 1e-12);
        // One preset alone needs no name.
        let one = r#"{"Name": "x", "RGBPoints": [0, 1, 1, 1]}"#;
        assert_eq!(
            parse(one, None).unwrap().colour.points,
            vec![[0.0, 1.0, 1.0, 1.0]]
        );
    }

    #[test]
    fn unusable_presets_say_why() {
        let cases: [(&str, Option<&str>, &str); 8] = [
            (FILE, None, "has 2 presets; name one"),
            (
                FILE,
                Some("Jet"),
                "no preset named 'Jet' (the file has: Cool to Warm, Ramp)",
            ),
            ("{", None, "not JSON"),
            (r#"{"Name": "a"}"#, None, "preset 'a' has no RGBPoints"),
            (
                r#"{"Name": "a", "RGBPoints": [0, 1, 1]}"#,
                None,
                "groups of 4",
            ),
            (
                r#"{"Name": "a", "ColorSpace": "Lab/CIEDE2000", "RGBPoints": [0, 1, 1, 1]}"#,
                None,
                "colour space 'Lab/CIEDE2000'",
            ),
            (
                r#"{"Name": "a", "IndexedColors": [1, 0, 0], "RGBPoints": [0, 1, 1, 1]}"#,
                None,
                "indexed",
            ),
            (
                r#"{"Name": "a", "RGBPoints": [0, 1, 1, 1], "Points": [0, 0.5, 0.3, 0]}"#,
                None,
                "midpoint 0.3",
            ),
        ];
        for (text, name, needle) in cases {
            let e = parse(text, name).unwrap_err();
            assert!(e.contains(needle), "{needle:?} not in {e:?}");
        }
    }
}
