//! Pipelines are built when a render first needs them, only those, once per
//! renderer; the persistent pipeline cache survives damage to its file.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use common::{assert_validation_clean, ctx, shipped};
use precast::gpu::vulkan::pipeline_cache::{CacheSetting, CacheStatus};
use precast::gpu::{Context, ContextOptions, GpuRenderer};
use precast::params::{Method, RenderOptions, TexFormat};
use precast::scene::Scene;
use precast::stats::Rendered;

fn small(sc: &Scene, method: Method) -> RenderOptions {
    RenderOptions {
        method,
        width: 24,
        height: 24,
        step: 0.5,
        ..sc.render.clone()
    }
}

fn names(r: &Rendered) -> Vec<String> {
    r.stats.pipelines.iter().map(|b| b.name.clone()).collect()
}

#[test]
fn a_render_builds_only_the_pipelines_it_dispatches() {
    let ctx = ctx();
    let sc = shipped("marschner.toml");
    let mut g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    assert_eq!(g.pipelines_built(), 0, "nothing is built before a render");

    // R(SC) dispatches one pipeline: only that one is built.
    let r = g
        .render(&sc.camera, &sc.transfer, &small(&sc, Method::Rsc))
        .unwrap();
    assert_eq!(names(&r), ["raycast R(SC)"]);
    assert!(r.stats.first_use && r.stats.pipeline_ms > 0.0);
    // Again: nothing new, and no first dispatch.
    let r = g
        .render(&sc.camera, &sc.transfer, &small(&sc, Method::Rsc))
        .unwrap();
    assert!(names(&r).is_empty() && !r.stats.first_use && r.stats.pipeline_ms == 0.0);

    // The adaptive method: the three attribute-pass pipelines of its format
    // and one ray caster (which variant depends on the attributes).
    let r = g
        .render(&sc.camera, &sc.transfer, &small(&sc, Method::Adaptive))
        .unwrap();
    let built = names(&r);
    assert_eq!(built.len(), 4, "{built:?}");
    assert_eq!(
        &built[..3],
        [
            "attributes (R8)",
            "attributes, work list (R8)",
            "rmf support (R8)"
        ]
    );
    assert!(built[3].starts_with("adaptive"), "{built:?}");
    assert_eq!(g.pipelines_built(), 5);

    // Another tau/sigma format builds its own attribute pipelines only.
    let mut o = small(&sc, Method::Adaptive);
    o.tau_sigma_format = TexFormat::R16;
    let r = g.render(&sc.camera, &sc.transfer, &o).unwrap();
    assert_eq!(
        names(&r),
        [
            "attributes (R16)",
            "attributes, work list (R16)",
            "rmf support (R16)"
        ]
    );

    // Another transfer-function shape (one more light) re-specialises the
    // shading pipelines it uses, and only those.
    let mut tf = sc.transfer.clone();
    let mut light = tf.shading.lights[0];
    light.direction = -light.direction;
    tf.shading.lights.push(light);
    let r = g.render(&sc.camera, &tf, &small(&sc, Method::Rsc)).unwrap();
    assert_eq!(names(&r), ["raycast R(SC)"]);
    assert_validation_clean(&ctx);
}

/// A fresh folder under the system temporary folder.
fn temp_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("precast-pipelines-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn context_with_cache(dir: &std::path::Path) -> Arc<Context> {
    Context::new(&ContextOptions {
        validation: true,
        pipeline_cache: CacheSetting::Dir(dir.to_path_buf()),
        ..Default::default()
    })
    .expect("no Vulkan device with validation (is lavapipe installed?)")
}

/// One render through a context using the cache in `dir`; returns the
/// cache's status and the image, and checks validation, after which the
/// context (and with it the cache file) is dropped.
fn render_with_cache(dir: &std::path::Path) -> (CacheStatus, Vec<f32>) {
    let ctx = context_with_cache(dir);
    let status = ctx.pipeline_cache_status().clone();
    let sc = shipped("marschner.toml");
    let mut g = GpuRenderer::new(&ctx, &sc.volume).unwrap();
    let r = g
        .render(&sc.camera, &sc.transfer, &small(&sc, Method::Rsc))
        .unwrap();
    assert_eq!(
        r.stats.pipeline_cache.as_deref(),
        Some(status.to_string().as_str())
    );
    assert_validation_clean(&ctx);
    drop(g);
    let counters = ctx.validation_counters().expect("validation is on");
    drop(ctx);
    assert_eq!(counters.errors(), 0, "{:?}", counters.messages());
    (status, r.image.data)
}

/// The only file in `dir`.
fn cache_file(dir: &std::path::Path) -> PathBuf {
    let files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(
        files.len(),
        1,
        "one cache file (no temporary left): {files:?}"
    );
    files[0].clone()
}

#[test]
fn a_damaged_pipeline_cache_is_ignored_and_rewritten() {
    let dir = temp_dir("damaged");
    let (status, reference) = render_with_cache(&dir);
    assert_eq!(status, CacheStatus::New);
    let file = cache_file(&dir);
    assert!(file
        .file_name()
        .unwrap()
        .to_string_lossy()
        .starts_with("pipelines-"));
    let good = std::fs::read(&file).unwrap();
    assert!(!good.is_empty());

    // A sound file is loaded.
    let (status, image) = render_with_cache(&dir);
    assert!(matches!(status, CacheStatus::Loaded(_)), "{status:?}");
    assert_eq!(image, reference);

    // Each damage: the file is ignored (with a reason), the render is the
    // same, validation stays clean, and the file is rewritten sound.
    let mut flipped = good.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0x5a;
    let mut foreign = good.clone();
    foreign[8] ^= 0xff; // the vendor id in precast's header
    let damages: Vec<(&str, Vec<u8>)> = vec![
        ("empty", Vec::new()),
        ("truncated", good[..good.len() / 2].to_vec()),
        (
            "garbage",
            (0..4096u32)
                .map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8)
                .collect(),
        ),
        ("bit flip", flipped),
        ("foreign device", foreign),
    ];
    for (what, bytes) in damages {
        std::fs::write(&file, &bytes).unwrap();
        let (status, image) = render_with_cache(&dir);
        assert!(
            matches!(status, CacheStatus::Ignored(_)),
            "{what}: expected the file to be ignored, got {status:?}"
        );
        assert_eq!(image, reference, "{what}: the image changed");
        let (status, _) = render_with_cache(&dir);
        assert!(
            matches!(status, CacheStatus::Loaded(_)),
            "{what}: the file was not rewritten sound: {status:?}"
        );
    }
    // A folder where the file should be: ignored, and nothing is written.
    std::fs::remove_file(&file).unwrap();
    std::fs::create_dir(&file).unwrap();
    let (status, _) = render_with_cache(&dir);
    assert!(matches!(status, CacheStatus::Ignored(_)), "{status:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
