//! The transmittance and depth images (`Rendered::transmittance`,
//! `Rendered::depth`) on the GPU against the f64 reference, on the shipped
//! scenes (the head CT for a perspective camera), for every caster. The
//! closed-form cases are in `analytic.rs`.

#[path = "common/cli.rs"]
mod cli_common;
mod common;

use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};

// Bounds. The GPU runs the reference's arithmetic in f32, and a ray's
// subinterval count (a ceiling of an f32 or f64 length) can differ by one:
// `gpu_vs_cpu.rs` bounds the intensity by one 8-bit level of 255, so T
// (on [0, 1]) by 1/255 at any pixel. The depth is where T passes 1/2 inside
// one subinterval: with the same subdivision the two agree to f32 rounding
// (1e-4 relative, with margin), with a different one by at most a
// subinterval (the step, in world units, for the constant-step casters; a
// voxel for the adaptive one); the first holds at 99 % of the pixels with
// a depth at least. Where T ends within 1/255 of 1/2 one backend may find
// a crossing the other does not.
#[test]
fn transmittance_and_depth_gpu_match_cpu() {
    let ctx = common::ctx();
    for name in ["jaw.toml", "marschner.toml", "head_ct.toml"] {
        let s = common::shipped(name);
        let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
        let unit = s
            .volume
            .spacing()
            .iter()
            .cloned()
            .fold(f64::INFINITY, f64::min);
        let voxel = s.volume.spacing().iter().cloned().fold(0.0, f64::max);
        for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
            let o = RenderOptions {
                method: m,
                step: 0.25,
                width: 48,
                height: 48,
                ..s.render.clone()
            };
            let gi = g.render(&s.camera, &o).unwrap();
            let ci = c.render(&s.camera, &o).unwrap();
            let (mut close, mut finite, mut opaque) = (0, 0, 0);
            for i in 0..gi.image.data.len() {
                let (gt, ct) = (gi.transmittance.data[i], ci.transmittance.data[i]);
                assert!(
                    (gt - ct).abs() <= 1.0 / 255.0,
                    "{name} {m:?} T {i}: {gt} vs {ct}"
                );
                let (gd, cd) = (gi.depth.data[i] as f64, ci.depth.data[i] as f64);
                if gd.is_finite() != cd.is_finite() {
                    assert!(
                        (ct - 0.5).abs() <= 1.0 / 255.0,
                        "{name} {m:?} {i}: {gd} vs {cd}"
                    );
                    continue;
                }
                if !cd.is_finite() {
                    continue;
                }
                finite += 1;
                opaque += usize::from(ct < 0.5);
                let slack = if m == Method::Adaptive {
                    voxel
                } else {
                    0.25 * unit
                };
                assert!(
                    (gd - cd).abs() <= slack + 1e-4 * cd,
                    "{name} {m:?} depth {i}: {gd} vs {cd}"
                );
                close += usize::from((gd - cd).abs() <= 1e-4 * cd);
            }
            eprintln!("{name} {m:?}: {finite} depths, {close} within 1e-4");
            assert!(
                finite > 100,
                "{name} {m:?}: only {finite} pixels have a depth"
            );
            assert_eq!(opaque, finite, "a depth means T passed 1/2");
            assert!(
                close as f64 >= 0.99 * finite as f64,
                "{name} {m:?}: {close} of {finite}"
            );
            // Rays that miss everything keep T = 1 and no depth.
            assert!(gi.transmittance.data.contains(&1.0));
        }
    }
    common::assert_validation_clean(&ctx);
}

/// `render -o OUT.exr` writes R = G = B = intensity / 255, A = 1 - T and Z
/// = depth as f32, exactly the library's render of the same options (read
/// back with the `exr` crate).
#[test]
fn exr_output_holds_intensity_alpha_and_depth() {
    use exr::prelude::{read_first_flat_layer_from_file, FlatSamples};
    let dir = cli_common::temp_dir("exr_out");
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jaw.toml");
    let out = dir.join("jaw.exr");
    let o = cli_common::precast(
        [
            "render",
            &cli_common::s(&scene),
            "-o",
            &cli_common::s(&out),
            "--size",
            "40x32",
        ],
        true,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let layer = read_first_flat_layer_from_file(&out).unwrap();
    let size = layer.layer_data.size;
    assert_eq!((size.0, size.1), (40, 32));
    let plane = |name: &str| -> Vec<f32> {
        let c = layer
            .layer_data
            .channel_data
            .list
            .iter()
            .find(|c| c.name.to_string() == name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        match &c.sample_data {
            FlatSamples::F32(v) => v.clone(),
            other => panic!("{name} is not f32: {other:?}"),
        }
    };
    let s = common::shipped("jaw.toml");
    let ctx = common::ctx();
    let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let want = g
        .render(
            &s.camera,
            &RenderOptions {
                width: 40,
                height: 32,
                ..s.render.clone()
            },
        )
        .unwrap();
    let r: Vec<f32> = want.image.data.iter().map(|v| v / 255.0).collect();
    assert_eq!(plane("R"), r);
    assert_eq!(plane("G"), r);
    assert_eq!(plane("B"), r);
    let a: Vec<f32> = want.transmittance.data.iter().map(|t| 1.0 - t).collect();
    assert_eq!(plane("A"), a);
    assert_eq!(plane("Z"), want.depth.data);
    assert!(want.depth.data.iter().any(|d| d.is_finite()));
    assert!(want.depth.data.iter().any(|d| d.is_infinite()));
    common::assert_validation_clean(&ctx);
}

/// `render --alpha`: gray + straight alpha, alpha = round(255 (1 - T))
/// exactly, and gray x alpha within the rounding of both of the intensity
/// (8-bit: half a level of gray times alpha <= 1, plus gray times half an
/// alpha step: at most 1 level; 16-bit: 1/256 level plus 255 / 131070).
#[test]
fn alpha_png_is_straight_gray_and_coverage() {
    let dir = cli_common::temp_dir("alpha_png");
    let scene = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jaw.toml");
    let s = common::shipped("jaw.toml");
    let ctx = common::ctx();
    let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let want = g
        .render(
            &s.camera,
            &RenderOptions {
                width: 32,
                height: 24,
                ..s.render.clone()
            },
        )
        .unwrap();
    for sixteen in [false, true] {
        let out = dir.join(format!("a{sixteen}.png"));
        let mut args = vec![
            "render".to_string(),
            cli_common::s(&scene),
            "-o".into(),
            cli_common::s(&out),
            "--size".into(),
            "32x24".into(),
            "--alpha".into(),
        ];
        if sixteen {
            args.push("--png16".into());
        }
        let o = cli_common::precast(&args, true);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let img = image::open(&out).unwrap();
        assert_eq!(img.color().channel_count(), 2, "gray + alpha");
        let px = img.to_luma_alpha16().into_raw();
        let (mut partial, mut opaque) = (0, 0);
        for (i, p) in px.chunks_exact(2).enumerate() {
            let t = f64::from(want.transmittance.data[i]);
            let intensity = f64::from(want.image.data[i]);
            let (gray, alpha, tol) = if sixteen {
                (f64::from(p[0]) / 256.0, f64::from(p[1]) / 65535.0, 0.01)
            } else {
                // to_luma_alpha16 widens 8-bit values by 257.
                (f64::from(p[0] / 257), f64::from(p[1] / 257) / 255.0, 1.0)
            };
            let steps = if sixteen { 65535.0 } else { 255.0 };
            assert_eq!(alpha, ((1.0 - t) * steps).round() / steps, "pixel {i}");
            assert!(
                (gray * alpha - intensity).abs() <= tol,
                "pixel {i}: {gray} x {alpha} vs {intensity}"
            );
            partial += usize::from(alpha > 0.05 && alpha < 0.95);
            opaque += usize::from(alpha >= 0.95);
        }
        assert!(
            partial > 0 && opaque > 0,
            "both kinds of pixel: {partial} {opaque}"
        );
    }
    common::assert_validation_clean(&ctx);
}
