//! Shared helpers of the integration tests: one validation-enabled Vulkan
//! context per test binary, scene loading, and image comparisons.
#![allow(dead_code)]

pub mod files;

use std::path::Path;
use std::sync::{Arc, OnceLock};

use precast::gpu::{Context, ContextOptions};
use precast::picture::FloatImage;
use precast::scene::Scene;

/// The context every GPU test of this binary shares, validation on (the
/// suite must run on lavapipe in CI: failing to create it fails the test).
pub fn ctx() -> Arc<Context> {
    static CTX: OnceLock<Arc<Context>> = OnceLock::new();
    CTX.get_or_init(|| {
        Context::new(&ContextOptions {
            device: None,
            validation: true,
            window: None,
            ..Default::default()
        })
        .unwrap_or_else(|e| {
            panic!("no Vulkan device with validation (is lavapipe installed?): {e}")
        })
    })
    .clone()
}

/// A context of the calling test's own, validation on: for tests that set
/// a memory budget (the context's) or inject faults, which must not reach
/// the shared one.
pub fn own_ctx() -> Arc<Context> {
    Context::new(&ContextOptions {
        device: None,
        validation: true,
        window: None,
        ..Default::default()
    })
    .expect("no Vulkan device with validation (is lavapipe installed?)")
}

/// Fails the test if the validation layer reported anything.
pub fn assert_validation_clean(ctx: &Context) {
    assert!(
        ctx.validation_enabled(),
        "validation layer must be on in tests"
    );
    assert_eq!(
        ctx.validation_errors(),
        0,
        "Vulkan validation errors:\n{}",
        ctx.validation_messages().join("\n")
    );
}

pub fn shipped(name: &str) -> Scene {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name);
    Scene::load(&p).unwrap_or_else(|e| panic!("{e}"))
}

pub fn parse(toml: &str) -> Scene {
    Scene::parse(
        toml,
        Path::new("<test scene>"),
        Path::new(env!("CARGO_MANIFEST_DIR")),
    )
    .unwrap_or_else(|e| panic!("{e}"))
}

/// RMS and max of the 8-bit difference of two images.
pub fn diff_u8(a: &FloatImage, b: &FloatImage) -> (f64, u8) {
    let (a, b) = (a.to_u8(), b.to_u8());
    (
        precast::picture::rms_u8(&a, &b).expect("same size"),
        precast::picture::max_diff_u8(&a, &b),
    )
}

/// RMS of the float difference.
pub fn rms_f(a: &FloatImage, b: &FloatImage) -> f64 {
    assert_eq!(a.data.len(), b.data.len());
    let s: f64 = a
        .data
        .iter()
        .zip(&b.data)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum();
    (s / a.data.len() as f64).sqrt()
}

/// The analytic block of tests/analytic.rs and tests/precision_formulas.rs:
/// a ramp f = 20 + 12 x (8-bit, 16^3, spacing 1) with one Levoy surface at
/// 110.5 (opacity 0.6, thickness 2) and fixed Phong shading, seen along -z
/// by an orthographic camera 16 voxels high centred on world x = `x`.
pub fn ramp_block(x: f64) -> Scene {
    parse(&format!(
        r#"
[volume]
kind = "ramp"
dims = [16, 16, 16]
bits = 8
axis = 0
offset = 20.0
slope = 12.0

[camera]
projection = "orthographic"
eye = [{x:?}, 0.0, 50.0]
target = [{x:?}, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
height = 16.0

[[iso]]
value = 110.5
opacity = 0.6
thickness = 2.0

[shading]
ambient = 0.1
diffuse = 0.6
specular = 0.3
shininess = 8.0
view = [0.0, 0.0, 1.0]

[[light]]
direction = [0.6, 0.0, 0.8]
"#
    ))
}
