//! Anisotropic spacing is respected: a ball sampled with spacing (1, 1, 2.5)
//! renders as a circle, not an ellipse, on the GPU and on the CPU reference.

mod common;

use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};
use precast::volume::sphere;

/// Width and height in pixels of the silhouette (pixels brighter than 25 of
/// 255), from the bounding box of the lit pixels.
fn extents(img: &precast::picture::FloatImage) -> (usize, usize) {
    let (w, h) = (img.width as usize, img.height as usize);
    let lit = |x: usize, y: usize| img.data[y * w + x] > 25.0;
    let cols: Vec<usize> = (0..w).filter(|&x| (0..h).any(|y| lit(x, y))).collect();
    let rows: Vec<usize> = (0..h).filter(|&y| (0..w).any(|x| lit(x, y))).collect();
    assert!(!cols.is_empty(), "the ball must be visible");
    (
        cols[cols.len() - 1] - cols[0] + 1,
        rows[rows.len() - 1] - rows[0] + 1,
    )
}

#[test]
fn ball_with_anisotropic_spacing_renders_round() {
    // 33 x 33 x 14 voxels at (1, 1, 2.5): 32 x 32 x 32.5 world units, a ball
    // of radius 12 in the middle. The camera looks along +y, so image columns
    // are world x and rows world z: if the z spacing were ignored, the disc
    // would be 2.5x narrower in z than in x.
    let mut scene = common::parse(
        r#"
        [volume]
        kind = "constant"
        dims = [2, 2, 2]
        bits = 8
        value = 0
        [camera]
        projection = "orthographic"
        eye = [0.0, -100.0, 0.0]
        up = [0.0, 0.0, 1.0]
        height = 44.0
        [[iso]]
        value = 127.5
        opacity = 1.0
        thickness = 1.0
        "#,
    );
    scene.volume = sphere([33, 33, 14], [1.0, 1.0, 2.5], 8, 12.0, 1.5)
        .unwrap()
        .into();
    let o = RenderOptions {
        width: 64,
        height: 64,
        step: 0.25,
        ..scene.render.clone()
    };
    // Levoy's opacity is non-zero where |f - f_v| < r |grad f|, i.e. within
    // r = 1 unit (the smallest spacing) of the iso surface at radius 12 on
    // this linear edge ramp: a lit disc of diameter 2 (12 + 1) = 26 world
    // units, at 44 / 64 world units per pixel.
    let expected = 26.0 / (44.0 / 64.0);
    let ctx = common::ctx();
    for (backend, method) in [
        (Backend::Gpu, Method::Rsc),
        (Backend::Gpu, Method::Adaptive),
        (Backend::Cpu, Method::Rsc),
    ] {
        let ctx = (backend == Backend::Gpu).then(|| ctx.clone());
        let mut r = Renderer::new(&scene, backend, ctx).unwrap();
        let img = r
            .render(
                &scene.camera,
                &RenderOptions {
                    method,
                    ..o.clone()
                },
            )
            .unwrap()
            .image;
        let (w, h) = extents(&img);
        eprintln!("{backend:?} {method:?}: silhouette {w} x {h} px (expected ~{expected:.1})");
        // Each extent is the lit diameter up to the pixel quantisation of a
        // bounding box (1 px) and the faint outer fringe of the shell, whose
        // opacity falls to 0 and is under the 25-of-255 threshold for up to
        // 1 px on each side. Squashing by the z spacing would make the
        // height 2.5x smaller (~15 px), far outside these bounds.
        assert!(
            w.abs_diff(h) <= 1,
            "{backend:?} {method:?}: {w} x {h} is not round"
        );
        for (name, e) in [("width", w), ("height", h)] {
            let e = e as f64;
            assert!(
                e >= expected - 3.0 && e <= expected + 1.0,
                "{backend:?} {method:?}: {name} {e} px, expected ~{expected:.1}"
            );
        }
    }
    common::assert_validation_clean(&common::ctx());
}
