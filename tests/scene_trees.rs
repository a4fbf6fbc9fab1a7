//! Scenes and options given as trees (the Python package's dicts) are the
//! scene file's: every shipped scene, read from its TOML text turned into
//! a tree, is the scene `Scene::load` reads, and `RenderOptions::with_keys`
//! changes exactly the keys it is given.

use std::path::Path;

use precast::params::{Method, RenderOptions};
use precast::scene::{LoadOptions, Scene, SceneVolume};

fn scenes() -> Vec<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .collect();
    v.sort();
    assert!(v.len() >= 6, "{v:?}");
    v
}

/// The TOML text of `path` as a tree.
fn tree_of(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap();
    let t: toml::Value = toml::from_str(&text).unwrap();
    serde_json::to_value(t).unwrap()
}

#[test]
fn every_shipped_scene_reads_the_same_as_a_tree() {
    for path in scenes() {
        let file = Scene::load(&path).unwrap();
        let base = path.parent().unwrap();
        let tree =
            Scene::from_value(tree_of(&path), None, &path, base, &LoadOptions::default()).unwrap();
        let name = path.display();
        assert_eq!(file.camera, tree.camera, "{name}");
        assert_eq!(file.render, tree.render, "{name}");
        assert_eq!(
            format!("{:?}", file.transfer),
            format!("{:?}", tree.transfer),
            "{name}"
        );
        assert_eq!(file.volume.dims(), tree.volume.dims(), "{name}");
        assert_eq!(file.orientation, tree.orientation, "{name}");
        assert_eq!(file.space, tree.space, "{name}");
    }
}

/// A volume given apart replaces the `[volume]` table: the tree without
/// it, with the volume its table loads, is the same scene; with both, or
/// with neither, it is an error naming the problem.
#[test]
fn a_volume_given_apart() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jaw.toml");
    let base = path.parent().unwrap();
    let mut tree = tree_of(&path);
    let table = tree.as_object_mut().unwrap().remove("volume").unwrap();
    let label = Path::new("<dict>");
    let vol = SceneVolume::from_value(table.clone(), label, base, &LoadOptions::default()).unwrap();
    let opts = LoadOptions::default();
    let given = Scene::from_value(tree.clone(), Some(vol.clone()), label, base, &opts).unwrap();
    let file = Scene::load(&path).unwrap();
    assert_eq!(given.camera, file.camera);
    assert_eq!(
        format!("{:?}", given.transfer),
        format!("{:?}", file.transfer)
    );
    let none = Scene::from_value(tree.clone(), None, label, base, &opts).unwrap_err();
    assert!(
        none.to_string().contains("missing field `volume`"),
        "{none}"
    );
    tree.as_object_mut().unwrap().insert("volume".into(), table);
    let both = Scene::from_value(tree, Some(vol), label, base, &opts).unwrap_err();
    assert!(both.to_string().contains("given twice"), "{both}");
}

#[test]
fn with_keys_changes_only_its_keys() {
    let mut base = RenderOptions {
        method: Method::Adaptive,
        width: 77,
        ..RenderOptions::default()
    };
    base.clip.min = Some([1.0, 2.0, 3.0]);
    // No keys: the same options, the clip kept.
    assert_eq!(base.with_keys(serde_json::json!({})).unwrap(), base);
    let o = base
        .with_keys(serde_json::json!({"pixel_error": 0.5, "height": 9, "method": "adaptive"}))
        .unwrap();
    assert_eq!(
        o,
        RenderOptions {
            pixel_error: Some(0.5),
            height: 9,
            ..base.clone()
        }
    );
    // A key set to null takes its default back where it is optional.
    let back = o
        .with_keys(serde_json::json!({"pixel_error": null}))
        .unwrap();
    assert_eq!(back.pixel_error, None);
    for (keys, needle) in [
        (serde_json::json!({"colour": 1}), "unknown field `colour`"),
        (
            serde_json::json!({"method": "x"}),
            "method: unknown variant `x`",
        ),
        (serde_json::json!({"width": 1.5}), "width: invalid type"),
        (serde_json::json!({"step": 0.0}), "step must be"),
        (serde_json::json!({"clip": {}}), "unknown field `clip`"),
        (serde_json::json!([1]), "a table of keys"),
    ] {
        let e = base.with_keys(keys.clone()).unwrap_err();
        assert!(e.contains(needle), "{keys}: {e}");
    }
}

/// `PngOut::Memory` holds the bytes the file gets (the Python package's
/// `_repr_png_` is `Result.save`'s file), for gray, 16-bit and colour.
#[test]
fn png_in_memory_is_the_file() {
    use precast::picture::{FloatImage, PngOut};
    let img = FloatImage {
        width: 5,
        height: 3,
        data: (0..15).map(|i| i as f32 * 17.3).collect(),
    };
    let t = FloatImage {
        data: (0..15).map(|i| 1.0 - i as f32 / 15.0).collect(),
        ..img.clone()
    };
    let dir = std::env::temp_dir().join(format!("precast-png-mem-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for sixteen in [false, true] {
        let file = dir.join("a.png");
        let mut buf = vec![1, 2, 3];
        img.write_png(PngOut::File(&file), sixteen).unwrap();
        img.write_png(PngOut::Memory(&mut buf), sixteen).unwrap();
        assert_eq!(
            std::fs::read(&file).unwrap(),
            buf,
            "gray, sixteen = {sixteen}"
        );
        let rgb = [img.clone(), t.clone(), img.clone()];
        precast::picture::write_colour_png(PngOut::File(&file), &rgb, &t, sixteen).unwrap();
        precast::picture::write_colour_png(PngOut::Memory(&mut buf), &rgb, &t, sixteen).unwrap();
        assert_eq!(
            std::fs::read(&file).unwrap(),
            buf,
            "colour, sixteen = {sixteen}"
        );
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `Scene::scene_volume` shares the volume (the Python package's
/// `Renderer.update` relies on telling one volume from an equal copy).
#[test]
fn a_scene_volume_is_the_scenes_own() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jaw.toml");
    let a = Scene::load(&path).unwrap();
    let b = Scene::load(&path).unwrap();
    assert!(a.scene_volume().source.is(&a.volume));
    assert!(
        !b.volume.is(&a.volume),
        "an equal volume read again is another"
    );
    let mut tree = tree_of(&path);
    tree.as_object_mut().unwrap().remove("volume");
    let opts = LoadOptions::default();
    let c = Scene::from_value(
        tree,
        Some(a.scene_volume()),
        &path,
        path.parent().unwrap(),
        &opts,
    )
    .unwrap();
    assert!(c.volume.is(&a.volume));
}
