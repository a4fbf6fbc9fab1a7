//! Scene files (TOML): a volume source, a camera, the classification and
//! shading, and default render options. Parsing is strict: unknown keys,
//! wrong types, missing required keys and out-of-range numbers are errors
//! that name the file, the key and the problem. Paths inside a scene are
//! relative to the scene file's folder.
//!
//! See docs/scene-format.md for the schema with examples.
//!
//! The module is split by concern: `schema` (the serde structs of the
//! text), `camera`, `volume` (loading the volume and the map between the
//! scene's physical values and the renderer's raw ones), `transfer` (the
//! transfer function and how presets map in) and `view` (writing a view
//! back as scene text). This file holds [`Scene`], its loading and its
//! public API.

use std::path::{Path, PathBuf};

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::orientation::{Orientation, Placement, View};
use crate::params::RenderOptions;
use crate::source::VolumeSource;
use crate::transfer::{Table, Transfer};
use crate::transfer_table::TransferTable;

mod camera;
mod schema;
mod transfer;
mod view;
mod volume;

use camera::camera_from;
use schema::SceneFile;
use transfer::transfer_of;
pub use volume::SceneVolume;

pub use schema::Space;
pub use transfer::PresetContext;
pub use view::with_view;

/// How a scene's volume is loaded.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoadOptions {
    /// Host memory budget for the volume (overrides the scene's
    /// `[volume] host_memory_budget`; default: [`crate::source::default_host_budget`]).
    /// A file volume beyond it is streamed brick by brick.
    pub host_memory_budget: Option<u64>,
}

/// A loaded scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The file it came from (or a label for built-in scenes).
    pub path: PathBuf,
    /// Shared with the renderers made from the scene (a GPU renderer keeps
    /// it to cut bricks from): in host memory, or streamed from its file
    /// when it is larger than the host memory budget (`source`).
    pub volume: VolumeSource,
    pub camera: Camera,
    /// The renderer's transfer function: its iso values are raw values (the
    /// scene file's physical ones through the volume's window;
    /// [`Scene::physical_value`] maps them back).
    pub transfer: Transfer,
    /// Defaults for the CLI; flags override them.
    pub render: RenderOptions,
    /// How presets map into this scene (`Scene::preset_table`).
    pub presets: PresetContext,
    /// Where the volume lies in the patient (`orientation`).
    pub orientation: Orientation,
    /// What the scene file's camera, lights and clip are given in; `camera`,
    /// `transfer` and `render.clip` above are always in the world.
    pub space: Space,
    /// Whether the headlight and shading view are the camera's (the scene
    /// gives no `[[light]]` and no `shading.view`).
    pub lights_follow_camera: bool,
}

impl Scene {
    /// Loads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene> {
        Scene::load_with(path, &LoadOptions::default())
    }

    /// [`Scene::load`] with `opts`.
    pub fn load_with(path: &Path, opts: &LoadOptions) -> Result<Scene> {
        let text = std::fs::read(path).map_err(|e| Error::Io {
            path: path.to_path_buf(),
            cause: e,
        })?;
        let text = String::from_utf8(text).map_err(|e| Error::Scene {
            path: path.to_path_buf(),
            msg: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        Scene::parse_with(&text, path, base, opts)
    }

    /// Parses scene text; `label` names it in errors and `base` resolves
    /// relative paths.
    pub fn parse(text: &str, label: &Path, base: &Path) -> Result<Scene> {
        Scene::parse_with(text, label, base, &LoadOptions::default())
    }

    /// [`Scene::parse`] with `opts`.
    pub fn parse_with(text: &str, label: &Path, base: &Path, opts: &LoadOptions) -> Result<Scene> {
        let err = |msg: String| Error::Scene {
            path: label.to_path_buf(),
            msg,
        };
        let file: SceneFile =
            toml::from_str(text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        Scene::from_file(file, None, label, base, opts)
    }

    /// A scene from `value`, a tree with the scene file's structure (the
    /// Python package's dicts: tables are objects, keys as the file's), and
    /// `volume` in place of its `[volume]` table where given. `label` names
    /// it in errors and `base` resolves relative paths.
    pub fn from_value(
        value: serde_json::Value,
        volume: Option<SceneVolume>,
        label: &Path,
        base: &Path,
        opts: &LoadOptions,
    ) -> Result<Scene> {
        let file: SceneFile = crate::tree::from_tree(value).map_err(|msg| Error::Scene {
            path: label.to_path_buf(),
            msg,
        })?;
        Scene::from_file(file, volume, label, base, opts)
    }

    /// The scene `file` describes, its volume given (`volume`) or loaded
    /// from its `[volume]` table.
    fn from_file(
        file: SceneFile,
        given: Option<SceneVolume>,
        label: &Path,
        base: &Path,
        opts: &LoadOptions,
    ) -> Result<Scene> {
        let err = |msg: String| Error::Scene {
            path: label.to_path_buf(),
            msg,
        };
        let loaded = match (given, file.volume.clone()) {
            (Some(_), Some(_)) => {
                return Err(err(
                    "the volume is given twice: as a volume and as a [volume] table".into(),
                ))
            }
            (Some(v), None) => v,
            (None, Some(spec)) => SceneVolume::load(spec, base, opts)?,
            (None, None) => return Err(err("missing field `volume`".into())),
        };
        let SceneVolume {
            source: volume,
            values,
            orientation,
        } = loaded;
        let space = file.camera.space();
        let placement = orientation.placement(volume.dims(), volume.spacing());
        let to_world = (space == Space::Patient).then_some(placement);

        let bounds = orientation.bounding_box(volume.dims(), volume.spacing());
        let aspect = f64::from(file.render.width) / f64::from(file.render.height.max(1));
        let scene_camera = camera_from(&file.camera, bounds, aspect).map_err(err)?;
        scene_camera.validate().map_err(err)?;
        let camera = to_world.map_or(scene_camera, |p| p.camera(&scene_camera));

        let unit_length = volume
            .spacing()
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let (transfer, presets) = transfer_of(
            &file,
            &scene_camera,
            base,
            unit_length,
            values,
            volume.bits(),
        )
        .map_err(err)?;
        let transfer = placed_shading(transfer, to_world.as_ref());
        transfer.validate().map_err(err)?;
        file.clip
            .validate()
            .map_err(|m| err(format!("[clip]: {m}")))?;
        let mut render = file.render;
        render.clip = match &to_world {
            Some(p) => file
                .clip
                .placed(p)
                .map_err(|m| err(format!("[clip]: {m}")))?,
            None => file.clip,
        };
        let lights_follow_camera =
            file.light.is_empty() && file.shading.as_ref().and_then(|s| s.view).is_none();
        render
            .validate()
            .map_err(|m| err(format!("[render]: {m}")))?;
        Ok(Scene {
            path: label.to_path_buf(),
            volume,
            camera,
            transfer,
            render,
            presets,
            orientation,
            space,
            lights_follow_camera,
        })
    }

    /// The scene's volume as loaded, shared rather than copied: what
    /// [`Scene::from_value`] takes to make another scene of this volume
    /// (other iso surfaces, another transfer table).
    pub fn scene_volume(&self) -> SceneVolume {
        SceneVolume {
            source: self.volume.clone(),
            values: self.presets.values,
            orientation: self.orientation,
        }
    }

    /// The rigid map from patient space to the renderer's world.
    pub fn patient_to_world(&self) -> Placement {
        self.orientation
            .placement(self.volume.dims(), self.volume.spacing())
    }

    /// The map from the scene file's coordinates to the world: `None` for
    /// a scene in volume space (they are the world).
    pub fn to_world(&self) -> Option<Placement> {
        (self.space == Space::Patient).then(|| self.patient_to_world())
    }

    /// The world camera of the anatomical `view` framing the volume's
    /// patient box, for an image of `aspect` (width / height).
    pub fn anatomical_camera(&self, view: View, aspect: f64) -> Camera {
        let bounds = self
            .orientation
            .bounding_box(self.volume.dims(), self.volume.spacing());
        self.patient_to_world().camera(&view.camera(bounds, aspect))
    }

    /// The world camera of a `[camera]` table given as a tree (`value`,
    /// keys as the scene file's, in its own `space`), framed for an image
    /// of `aspect` (width / height) where it is an anatomical `view`.
    pub fn camera_from_value(&self, value: serde_json::Value, aspect: f64) -> Result<Camera> {
        let err = |msg: String| Error::Scene {
            path: self.path.clone(),
            msg: format!("camera: {msg}"),
        };
        let spec: schema::CameraSpec = crate::tree::from_tree(value).map_err(err)?;
        let bounds = self
            .orientation
            .bounding_box(self.volume.dims(), self.volume.spacing());
        let camera = camera_from(&spec, bounds, aspect).map_err(err)?;
        camera.validate().map_err(err)?;
        Ok(match spec.space() {
            Space::Patient => self.patient_to_world().camera(&camera),
            Space::Volume => camera,
        })
    }

    /// Makes `camera` (world) the scene's camera; where the scene's light
    /// and shading view follow the camera (no `[[light]]`, no `shading.view`)
    /// they follow this one.
    pub fn set_camera(&mut self, camera: Camera) {
        self.camera = camera;
        if self.lights_follow_camera {
            let view = (camera.eye - camera.target).normalize();
            self.transfer.shading.view = view;
            if let Some(l) = self.transfer.shading.lights.first_mut() {
                l.direction = view;
            }
        }
    }

    /// The scene's (physical) value of the renderer's raw value `raw`:
    /// what `[[iso]]` values are written in (`transfer.surfaces` holds raw
    /// values).
    pub fn physical_value(&self, raw: f64) -> f64 {
        self.presets.values.physical(raw)
    }

    /// [`Scene::physical_value`] for people ([`value_text`]: the inverse of
    /// the window's map would show as `90.50000000000001`).
    pub fn physical_value_text(&self, raw: f64) -> String {
        value_text(self.physical_value(raw))
    }

    /// `table` (a preset, in its own values) as this scene's renderer
    /// table: its values through the scene's `rescale` map (the affine that
    /// took the scene's base preset's span onto `rescale`; none without
    /// one) and the volume's window, its opacity per the scene's
    /// `unit_distance` (default: the smallest voxel spacing). The viewer
    /// cycles the built-in presets so.
    pub fn preset_table(&self, table: &TransferTable) -> Table {
        let c = &self.presets;
        let (offset, scale) = c.preset_to_physical;
        let mut t = TransferTable {
            opacity: table.opacity.map_x(|x| offset + scale * x),
            colour: table.colour.map_x(|x| offset + scale * x),
            ..table.clone()
        };
        t.unit_distance = c.unit_distance.unwrap_or(c.unit_length);
        Table::from_preset(
            &t,
            |v| c.values.raw(v),
            c.values.scale() * c.unit_length,
            c.unit_length,
        )
    }

    /// The files the scene's transfer function comes from: the scene file
    /// and its preset or Slicer file, if any (the viewer reloads the
    /// transfer function when one changes).
    pub fn transfer_files(&self) -> Vec<PathBuf> {
        let mut v = vec![self.path.clone()];
        v.extend(self.presets.file.clone());
        v
    }

    /// Reads the scene file again for its transfer function and shading
    /// (the volume, camera and render options stay).
    pub fn reload_transfer(&mut self) -> Result<()> {
        let err = |msg: String| Error::Scene {
            path: self.path.clone(),
            msg,
        };
        let text = std::fs::read_to_string(&self.path).map_err(|e| Error::Io {
            path: self.path.clone(),
            cause: e,
        })?;
        let file: SceneFile =
            toml::from_str(&text).map_err(|e| err(e.to_string().trim_end().to_string()))?;
        let base = self.path.parent().unwrap_or(Path::new(".")).to_path_buf();
        let to_world = self.to_world();
        let bounds = self
            .orientation
            .bounding_box(self.volume.dims(), self.volume.spacing());
        let aspect = f64::from(file.render.width) / f64::from(file.render.height.max(1));
        let camera = camera_from(&file.camera, bounds, aspect).map_err(err)?;
        let c = self.presets.clone();
        let (transfer, presets) = transfer_of(
            &file,
            &camera,
            &base,
            c.unit_length,
            c.values,
            self.volume.bits(),
        )
        .map_err(err)?;
        let transfer = placed_shading(transfer, to_world.as_ref());
        transfer.validate().map_err(err)?;
        self.transfer = transfer;
        self.presets = presets;
        Ok(())
    }
}

/// `transfer` with its shading view and light directions mapped by `p`
/// (from the scene file's space to the world).
fn placed_shading(mut transfer: Transfer, p: Option<&Placement>) -> Transfer {
    if let Some(p) = p {
        let sh = &mut transfer.shading;
        sh.view = p.vector(sh.view);
        for l in &mut sh.lights {
            l.direction = p.vector(l.direction);
        }
    }
    transfer
}

/// A value for people: at most 6 decimals, trailing zeros dropped.
pub fn value_text(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::camera::Projection;
    use glam::DVec3;

    /// The smallest complete scene: a constant 4^3 volume (no file, no
    /// window, so its values are its raw values), an orthographic camera
    /// and one surface. Other modules' tests build on it.
    pub(crate) const MINIMAL: &str = r#"
[volume]
kind = "constant"
dims = [4, 4, 4]
bits = 8
value = 100

[camera]
projection = "orthographic"
eye = [0.0, -10.0, 0.0]
up = [0.0, 0.0, 1.0]
height = 8.0

[[iso]]
value = 99.5
opacity = 0.5
thickness = 1.0
"#;

    pub(crate) fn parse(text: &str) -> Result<Scene> {
        Scene::parse(text, Path::new("test.toml"), Path::new("."))
    }

    /// The error text of a scene that must be refused.
    pub(crate) fn refusal(text: &str) -> String {
        match parse(text) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => e.to_string(),
        }
    }

    #[test]
    fn parses_a_minimal_scene() {
        let s = parse(MINIMAL).unwrap();
        assert_eq!(s.volume.dims(), [4, 4, 4]);
        assert_eq!(s.volume.bits(), 8);
        // `target` defaults to the origin.
        assert_eq!(s.camera.eye, DVec3::new(0.0, -10.0, 0.0));
        assert_eq!(s.camera.target, DVec3::ZERO);
        assert_eq!(
            s.camera.projection,
            Projection::Orthographic { height: 8.0 }
        );
        // A volume without a window holds its values as they are: the iso
        // value is the raw value, and maps back to itself.
        assert_eq!(s.transfer.surfaces.len(), 1);
        assert_eq!(s.transfer.surfaces[0].value, 99.5);
        assert_eq!(s.physical_value(99.5), 99.5);
        // No [[light]]: one headlight along the view vector, itself the
        // unit vector from the target to the eye.
        let view = DVec3::new(0.0, -1.0, 0.0);
        assert_eq!(s.transfer.shading.view, view);
        assert_eq!(s.transfer.shading.lights.len(), 1);
        assert_eq!(s.transfer.shading.lights[0].direction, view);
        assert!(s.transfer.table.is_none());
        assert_eq!(s.render, RenderOptions::default());
        assert_eq!(s.transfer_files(), vec![PathBuf::from("test.toml")]);
    }

    /// Strict parsing: a misspelt key anywhere (top level, a table, an
    /// array of tables) is refused with the key named, not ignored (an
    /// ignored `fvo` would render a silently different image).
    #[test]
    fn refuses_unknown_keys_naming_them() {
        for (bad, key) in [
            ("colour = 1\n", "colour"),
            ("[shading]\nambiant = 0.1\n", "ambiant"),
            ("[render]\nwidht = 64\n", "widht"),
            (
                "[[light]]\ndirection = [0.0, 1.0, 0.0]\nintensty = 1.0\n",
                "intensty",
            ),
        ] {
            let e = refusal(&format!("{MINIMAL}{bad}"));
            assert!(e.starts_with("scene test.toml: "), "{e}");
            assert!(e.contains(&format!("unknown field `{key}`")), "{bad}: {e}");
        }
        let e = refusal(&MINIMAL.replace("height = 8.0", "height = 8.0\nfvo = 30.0"));
        assert!(e.contains("unknown field `fvo`"), "{e}");
        let e = refusal(&MINIMAL.replace("value = 100", "value = 100\nvalu = 1"));
        assert!(e.contains("unknown field `valu`"), "{e}");
    }

    /// Values for people: six decimals at most, no trailing zeros, and no
    /// `-0` (a value a window's inverse gives as -0.0 is shown as 0).
    #[test]
    fn value_text_is_short() {
        assert_eq!(value_text(90.50000000000001), "90.5");
        assert_eq!(value_text(-1000.0), "-1000");
        assert_eq!(value_text(0.1234567), "0.123457");
        assert_eq!(value_text(-0.0), "0");
        assert_eq!(value_text(-0.0000001), "0");
    }
}
