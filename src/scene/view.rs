//! The view writer: a scene file's text with the viewer's camera,
//! surfaces, shading, lights, render options and clip written in, so that a
//! view saved interactively renders the same image headless.

use glam::DVec3;

use super::Scene;
use crate::camera::{Camera, Projection};
use crate::error::{Error, Result};
use crate::params::RenderOptions;
use crate::transfer::Transfer;

/// The text of a scene file that reproduces an interactive view: `original`
/// (the scene's own text, so the volume, comments-free, stays as written)
/// with `[camera]`, `[[iso]]`, `[shading]` (the view vector made explicit,
/// since its default follows the camera), `[[light]]`, the `[render]`
/// options and `[clip]` replaced by `camera`, `transfer` and `render`, iso
/// values written in `scene`'s physical values. Loading the result
/// renders the same image headless as the viewer showed (tested).
pub fn with_view(
    original: &str,
    scene: &Scene,
    camera: &Camera,
    transfer: &Transfer,
    render: &RenderOptions,
) -> Result<String> {
    use toml::{Table, Value};
    let label = scene.path.as_path();
    let mut doc: Table = original
        .parse()
        .map_err(|e: toml::de::Error| Error::Scene {
            path: label.to_path_buf(),
            msg: e.to_string(),
        })?;
    let v3 = |v: DVec3| Value::Array(vec![v.x.into(), v.y.into(), v.z.into()]);
    // The viewer's objects are in the world; a scene in patient space is
    // written back in patient coordinates.
    let from_world = scene.to_world().map(|p| p.inverse());
    let camera = &from_world.map_or(*camera, |p| p.camera(camera));
    let vector = |v: DVec3| from_world.map_or(v, |p| p.vector(v));
    let mut cam = Table::new();
    if from_world.is_some() {
        cam.insert("space".into(), "patient".into());
    }
    match camera.projection {
        Projection::Orthographic { height } => {
            cam.insert("projection".into(), "orthographic".into());
            cam.insert("height".into(), height.into());
        }
        Projection::Perspective { fov_y } => {
            cam.insert("projection".into(), "perspective".into());
            cam.insert("fov".into(), fov_y.into());
        }
    }
    cam.insert("eye".into(), v3(camera.eye));
    cam.insert("target".into(), v3(camera.target));
    cam.insert("up".into(), v3(camera.up));
    doc.insert("camera".into(), Value::Table(cam));
    let iso = transfer
        .surfaces
        .iter()
        .map(|s| {
            let mut t = Table::new();
            t.insert("value".into(), scene.physical_value(s.value).into());
            t.insert("opacity".into(), s.opacity.into());
            t.insert("thickness".into(), s.thickness.into());
            Value::Table(t)
        })
        .collect();
    doc.insert("iso".into(), Value::Array(iso));
    let sh = &transfer.shading;
    let mut shading = Table::new();
    shading.insert("ambient".into(), sh.ambient.into());
    shading.insert("diffuse".into(), sh.diffuse.into());
    shading.insert("specular".into(), sh.specular.into());
    shading.insert("shininess".into(), sh.shininess.into());
    shading.insert("view".into(), v3(vector(sh.view)));
    doc.insert("shading".into(), Value::Table(shading));
    let lights = sh
        .lights
        .iter()
        .map(|l| {
            let mut t = Table::new();
            t.insert("direction".into(), v3(vector(l.direction)));
            t.insert("intensity".into(), l.intensity.into());
            Value::Table(t)
        })
        .collect();
    doc.insert("light".into(), Value::Array(lights));
    let r = Value::try_from(render).map_err(|e| Error::Scene {
        path: label.to_path_buf(),
        msg: format!("cannot write the render options: {e}"),
    })?;
    doc.insert("render".into(), r);
    let clip = match &from_world {
        Some(p) => render.clip.placed(p).map_err(|msg| Error::Scene {
            path: label.to_path_buf(),
            msg,
        })?,
        None => render.clip.clone(),
    };
    if clip.is_none() {
        doc.remove("clip");
    } else {
        let c = Value::try_from(&clip).map_err(|e| Error::Scene {
            path: label.to_path_buf(),
            msg: format!("cannot write the clip: {e}"),
        })?;
        doc.insert("clip".into(), c);
    }
    toml::to_string(&doc).map_err(|e| Error::Scene {
        path: label.to_path_buf(),
        msg: format!("cannot write the view: {e}"),
    })
}

#[cfg(test)]
mod tests {
    use super::super::tests::{parse, MINIMAL};
    use super::*;
    use crate::formats::{mhd, FileVolume, Samples};
    use crate::transfer::{IsoSurface, Light};

    /// A view saved from the viewer loads back to the same camera,
    /// surfaces, shading, lights and render options, bit for bit: the
    /// headless render of a saved view is then the viewer's image. The
    /// values are chosen off the original ones so that nothing passes by
    /// being left as it was.
    #[test]
    fn a_written_view_parses_back() {
        let s = parse(MINIMAL).unwrap();
        let camera = Camera {
            eye: DVec3::new(3.0, -7.5, 2.25),
            target: DVec3::new(0.5, 0.0, 0.0),
            up: DVec3::new(0.0, 0.0, 1.0),
            projection: Projection::Perspective { fov_y: 35.0 },
            mirrored: false,
        };
        let mut transfer = s.transfer.clone();
        transfer.surfaces[0].value = 120.25;
        transfer.surfaces.push(IsoSurface {
            value: 200.5,
            opacity: 1.0,
            thickness: 2.0,
        });
        transfer.shading.ambient = 0.3;
        transfer.shading.shininess = 7.0;
        transfer.shading.lights = vec![Light {
            direction: DVec3::new(0.0, 0.6, 0.8),
            intensity: 0.75,
        }];
        let mut render = s.render.clone();
        render.width = 48;
        render.height = 32;
        render.step = 0.25;
        let text = with_view(MINIMAL, &s, &camera, &transfer, &render).unwrap();
        let back = parse(&text).unwrap();
        assert_eq!(back.camera, camera);
        assert_eq!(back.transfer, transfer);
        assert_eq!(back.render, render);
        assert_eq!(back.volume.dims(), s.volume.dims());
    }

    /// Iso values are written in the scene's physical values (the units the
    /// scene was written in, through its window), not the renderer's raw
    /// ones: 500 HU of a -1000..=2000 window at 16 bits is raw 32767.5 and
    /// is written back as 500.
    #[test]
    fn writes_iso_values_in_physical_units() {
        let dir = std::env::temp_dir().join(format!("precast-scene-view-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("ct.mhd");
        let samples = Samples::I16((0..8).map(|i| i * 300 - 1000).collect());
        let v = FileVolume::new(&file, [2, 2, 2], [1.0; 3], samples, (1.0, 0.0)).unwrap();
        mhd::write_samples(&file, &v, false).unwrap();
        let text = MINIMAL
            .replace(
                "kind = \"constant\"\ndims = [4, 4, 4]\nbits = 8\nvalue = 100",
                "kind = \"file\"\npath = \"ct.mhd\"\nwindow = [-1000.0, 2000.0]",
            )
            .replace("value = 99.5", "value = 500.0");
        let s = Scene::parse(&text, &dir.join("ct.toml"), &dir).unwrap();
        assert_eq!(s.transfer.surfaces[0].value, 32767.5);
        let written = with_view(&text, &s, &s.camera, &s.transfer, &s.render).unwrap();
        let doc: toml::Table = written.parse().unwrap();
        let iso = doc["iso"].as_array().unwrap()[0].as_table().unwrap();
        assert_eq!(iso["value"].as_float(), Some(500.0));
        let back = Scene::parse(&written, &dir.join("ct.toml"), &dir).unwrap();
        assert_eq!(back.transfer.surfaces, s.transfer.surfaces);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
