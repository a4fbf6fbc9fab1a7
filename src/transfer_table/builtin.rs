//! The built-in presets, by name: four of 3D Slicer's, shipped as `.vp`
//! files in `scenes/presets/` (their source, license and value units are in
//! that folder's README) and embedded here.

use super::{slicer, TransferTable};

/// (name, `.vp` text) of every built-in preset.
const PRESETS: &[(&str, &str)] = &[
    ("ct-bone", include_str!("../../scenes/presets/ct-bone.vp")),
    (
        "ct-soft-tissue",
        include_str!("../../scenes/presets/ct-soft-tissue.vp"),
    ),
    (
        "ct-muscle",
        include_str!("../../scenes/presets/ct-muscle.vp"),
    ),
    (
        "mr-default",
        include_str!("../../scenes/presets/mr-default.vp"),
    ),
];

/// The names, in the order the viewer cycles them.
pub fn names() -> Vec<&'static str> {
    PRESETS.iter().map(|(n, _)| *n).collect()
}

/// The preset called `name`.
pub fn get(name: &str) -> Result<TransferTable, String> {
    let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
        format!(
            "no built-in preset '{name}' (there are: {})",
            names().join(", ")
        )
    })?;
    slicer::parse(text).map_err(|e| format!("built-in preset '{name}': {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_builtin_parses_with_slicers_points() {
        for n in names() {
            let t = get(n).unwrap();
            assert!(t.opacity.points.len() >= 4, "{n}");
            assert!(t.shading.is_some(), "{n}");
        }
        // Spot checks against Slicer's presets.xml (CT-Bone): the bone
        // ramp, the gradient opacity and the last colour.
        let b = get("ct-bone").unwrap();
        assert_eq!(b.opacity.points[2], [641.385, 0.715686]);
        assert_eq!(
            b.gradient_opacity.unwrap().points,
            vec![[0.0, 1.0], [255.0, 1.0]]
        );
        assert_eq!(b.colour.points[3], [3071.0, 1.0, 1.0, 1.0]);
        let s = get("ct-soft-tissue").unwrap().shading.unwrap();
        assert!(!s.shade && s.diffuse == 1.0 && s.ambient == 0.2);
        assert!(get("ct-lung").unwrap_err().contains("there are: ct-bone"));
    }
}
