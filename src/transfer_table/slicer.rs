//! 3D Slicer volume property files (`.vp`), as
//! `vtkMRMLVolumePropertyStorageNode` reads and writes them: nine lines,
//! the interpolation type, shading on/off, diffuse, ambient, specular,
//! specular power, then the scalar opacity, gradient opacity and colour
//! functions, each as the count of the numbers that follow and then the
//! numbers (pairs `x y` for the two opacities, quadruples `x r g b` for
//! the colour). Slicer's presets (`presets.xml`) use the same function
//! strings. Slicer interpolates colour in RGB and its opacities per unit
//! distance 1 (VTK's default).

use super::colour::ColourSpace;
use super::{numbers, ColourMap, Piecewise, PresetShading, TransferTable};

/// One function string: `N v1 ... vN`, grouped by `arity`.
pub fn function(text: &str, arity: usize, what: &str) -> Result<Vec<Vec<f64>>, String> {
    let v = numbers(text, what)?;
    let Some((&n, rest)) = v.split_first() else {
        return Err(format!("{what} is empty"));
    };
    if n.fract() != 0.0 || n < 0.0 || n as usize != rest.len() {
        return Err(format!(
            "{what} announces {n} numbers but has {}",
            rest.len()
        ));
    }
    if rest.len() % arity != 0 || rest.is_empty() {
        return Err(format!(
            "{what} needs groups of {arity} numbers, got {}",
            rest.len()
        ));
    }
    Ok(rest.chunks(arity).map(|c| c.to_vec()).collect())
}

fn piecewise(text: &str, what: &str) -> Result<Piecewise, String> {
    Ok(Piecewise {
        points: function(text, 2, what)?
            .into_iter()
            .map(|c| [c[0], c[1]])
            .collect(),
    })
}

/// A colour function string (`N x r g b ...`).
pub fn colour(text: &str, what: &str) -> Result<ColourMap, String> {
    Ok(ColourMap {
        points: function(text, 4, what)?
            .into_iter()
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect(),
        space: ColourSpace::Rgb,
    })
}

/// The three function strings and the shading constants of a Slicer
/// volume property, as a transfer function (validated).
pub fn from_parts(
    scalar_opacity: &str,
    gradient_opacity: &str,
    colour_transfer: &str,
    shading: PresetShading,
) -> Result<TransferTable, String> {
    let t = TransferTable {
        opacity: piecewise(scalar_opacity, "scalar opacity")?,
        colour: colour(colour_transfer, "colour transfer")?,
        gradient_opacity: Some(piecewise(gradient_opacity, "gradient opacity")?),
        unit_distance: 1.0,
        shading: Some(shading),
    };
    t.validate()?;
    Ok(t)
}

/// Parses the text of a `.vp` file.
pub fn parse(text: &str) -> Result<TransferTable, String> {
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    if lines.len() < 9 || lines[..9].iter().any(|l| l.is_empty()) {
        return Err(format!(
            "a Slicer volume property has nine non-empty lines (interpolation, shade, diffuse, \
             ambient, specular, specular power, scalar opacity, gradient opacity, colour), got {}",
            lines.iter().take_while(|l| !l.is_empty()).count()
        ));
    }
    let scalar = |i: usize, what: &str| -> Result<f64, String> {
        match numbers(lines[i], what)?.as_slice() {
            [v] if v.is_finite() => Ok(*v),
            _ => Err(format!(
                "line {}: {what} must be one number, got '{}'",
                i + 1,
                lines[i]
            )),
        }
    };
    let _interpolation = scalar(0, "interpolation type")?;
    let shade = scalar(1, "shade")?;
    let shading = PresetShading {
        shade: shade != 0.0,
        diffuse: scalar(2, "diffuse")?,
        ambient: scalar(3, "ambient")?,
        specular: scalar(4, "specular")?,
        specular_power: scalar(5, "specular power")?,
    };
    let line = |i: usize, e: String| format!("line {}: {e}", i + 1);
    let opacity = piecewise(lines[6], "scalar opacity").map_err(|e| line(6, e))?;
    let gradient = piecewise(lines[7], "gradient opacity").map_err(|e| line(7, e))?;
    let colour = colour(lines[8], "colour transfer").map_err(|e| line(8, e))?;
    let t = TransferTable {
        opacity,
        colour,
        gradient_opacity: Some(gradient),
        unit_distance: 1.0,
        shading: Some(shading),
    };
    t.validate()?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    // The example of Slicer's developer guide (volume rendering, "Format
    // of Volume Property (.vp) file"), written here by hand.
    const EXAMPLE: &str = "1\n1\n0.9\n0.1\n0.2\n10\n\
        14 -3024 0 -86.9767 0 45.3791 0.169643 139.919 0.589286 347.907 0.607143 1224.16 0.607143 3071 0.616071\n\
        4 0 1 255 1\n\
        28 -3024 0 0 0 -86.9767 0 0.25098 1 45.3791 1 0 0 139.919 1 0.894893 0.894893 347.907 1 1 0.25098 1224.16 1 1 1 3071 0.827451 0.658824 1\n";

    #[test]
    fn the_guide_example_imports_to_its_points() {
        let t = parse(EXAMPLE).unwrap();
        let s = t.shading.unwrap();
        assert!(s.shade);
        assert_eq!(
            (s.diffuse, s.ambient, s.specular, s.specular_power),
            (0.9, 0.1, 0.2, 10.0)
        );
        assert_eq!(t.opacity.points.len(), 7);
        assert_eq!(t.opacity.points[1], [-86.9767, 0.0]);
        assert_eq!(t.opacity.points[6], [3071.0, 0.616071]);
        assert_eq!(
            t.gradient_opacity.as_ref().unwrap().points,
            vec![[0.0, 1.0], [255.0, 1.0]]
        );
        assert_eq!(t.colour.points.len(), 7);
        assert_eq!(t.colour.points[2], [45.3791, 1.0, 0.0, 0.0]);
        assert_eq!(t.colour.space, ColourSpace::Rgb);
        assert_eq!(t.unit_distance, 1.0);
        // Between points: linear (45.3791 .. 139.919 is 0.169643 ..
        // 0.589286).
        let mid = 0.5 * (45.3791 + 139.919);
        assert!((t.opacity.eval(mid) - 0.5 * (0.169643 + 0.589286)).abs() < 1e-12);
    }

    #[test]
    fn malformed_files_say_what_and_where() {
        let cases = [
            ("1\n1\n0.9\n", "nine non-empty lines"),
            (
                &EXAMPLE.replace("\n10\n", "\nten\n"),
                "'ten' is not a number",
            ),
            (
                &EXAMPLE.replace("14 -3024", "15 -3024"),
                "line 7: scalar opacity announces 15",
            ),
            (
                &EXAMPLE.replace("4 0 1 255 1", "3 0 1 255"),
                "line 8: gradient opacity needs groups of 2",
            ),
            (
                &EXAMPLE.replace("28 -3024 0 0 0", "28 -3024 0 0 2"),
                "outside [0, 1]",
            ),
            (
                &EXAMPLE.replace("-86.9767 0 45", "-86.9767 0 -4000"),
                "increasing order",
            ),
            (
                &EXAMPLE.replace("\n0.2\n", "\n0.2 0.3\n"),
                "line 5: specular must be one number",
            ),
        ];
        for (text, needle) in cases {
            let e = parse(text).unwrap_err();
            assert!(e.contains(needle), "{needle:?} not in {e:?}");
        }
    }
}
