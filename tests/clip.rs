//! Clipping on the shipped jaw: every caster on the GPU against the f64
//! reference with a clip box and two oblique planes, a clip that keeps the
//! whole volume changes nothing, one that keeps nothing renders black,
//! moving the clip never reruns the attribute pass, and the scene's
//! `[clip]` table, the CLI flags and the viewer's saved view carry it. The
//! closed-form case (a clipped chord of constant tau and sigma) is in
//! `analytic.rs`.

#[path = "common/cli.rs"]
mod cli_common;
mod common;

use cli_common::{assert_fails, render_cpu, temp_dir, write};
use precast::clip::{Clip, ClipPlane};
use precast::params::{Method, RenderOptions};
use precast::render::{Backend, Renderer};

/// The jaw spans x, y in [-102.4, 102.4] and z in [-48, 48] (world, mm).
/// This keeps x >= -30 and z <= 20 and cuts two oblique faces through
/// the teeth, so every caster's walk starts and ends inside regions.
fn jaw_clip() -> Clip {
    Clip {
        min: Some([-30.0, -200.0, -200.0]),
        max: Some([200.0, 200.0, 20.0]),
        plane: vec![
            ClipPlane {
                normal: [0.3, -1.0, 0.5],
                point: [0.0, 10.0, 0.0],
            },
            ClipPlane {
                normal: [-1.0, 0.2, -0.1],
                point: [25.0, 0.0, 0.0],
            },
        ],
    }
}

fn opts(base: &RenderOptions, method: Method, clip: Clip) -> RenderOptions {
    RenderOptions {
        method,
        step: 0.25,
        width: 64,
        height: 64,
        clip,
        ..base.clone()
    }
}

/// GPU against CPU with the clip, for R(SC), (SC)R, the adaptive method and
/// its per-pixel mode, within the bound `gpu_vs_cpu.rs` states for the
/// unclipped renders (f32 against f64 arithmetic: at most one 8-bit level
/// at any pixel, RMS below 0.1), and the per-pixel bound within the budget.
/// Each clipped image must differ from the unclipped one by far more than
/// that bound, so a caster that ignored the clip fails.
#[test]
fn clipped_gpu_matches_cpu_for_every_caster() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let mut c = Renderer::new(&s, Backend::Cpu, None).unwrap();
    // Refined: the second pass's pixel list under the clip too.
    let pixel = RenderOptions {
        pixel_error: Some(1.0),
        refine: 4.0,
        ..opts(&s.render, Method::Adaptive, Clip::default())
    };
    let cases = [
        ("R(SC)", opts(&s.render, Method::Rsc, Clip::default())),
        ("(SC)R", opts(&s.render, Method::Scr, Clip::default())),
        (
            "adaptive",
            opts(&s.render, Method::Adaptive, Clip::default()),
        ),
        ("per-pixel", pixel),
    ];
    for (what, whole) in cases {
        let clipped = RenderOptions {
            clip: jaw_clip(),
            ..whole.clone()
        };
        let gi = g.render(&s.camera, &clipped).unwrap();
        let ci = c.render(&s.camera, &clipped).unwrap();
        let (rms, max) = common::diff_u8(&gi.image, &ci.image);
        eprintln!("{what} clipped: rms {rms:.4} max {max}");
        assert!(rms < 0.1 && max <= 1, "{what} clipped: rms {rms} max {max}");
        let unclipped = g.render(&s.camera, &whole).unwrap();
        let (moved, _) = common::diff_u8(&gi.image, &unclipped.image);
        assert!(
            moved > 5.0,
            "{what}: the clip changed the image by RMS {moved} only"
        );
        assert!(
            gi.stats.samples < unclipped.stats.samples,
            "{what}: a clipped ray takes fewer samples"
        );
        if let Some(e) = clipped.pixel_error {
            // Every estimate (if made) within E, every bound within the
            // first pass's budget (E itself unless refined).
            if let Some(est) = gi.stats.error_estimate_max {
                assert!(
                    est <= e * (1.0 + 1e-5),
                    "{what}: estimate {est} over budget {e}"
                );
            }
            let max_bound = gi.stats.error_bound_max.unwrap_or(f64::INFINITY);
            let first = clipped.refine * e * (1.0 + 1e-5);
            assert!(max_bound <= first, "{what}: bound {max_bound} over {first}");
        }
    }
    common::assert_validation_clean(&ctx);
}

/// A clip box around the whole volume, and planes with the whole volume on
/// their kept side, give the unclipped image bit for bit (the chord is the
/// volume's), and a box beside the volume gives a black one; none of it
/// reruns the attribute pass.
#[test]
fn clips_that_keep_all_or_nothing() {
    let ctx = common::ctx();
    let s = common::shipped("jaw.toml");
    let mut g = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        let whole = opts(&s.render, m, Clip::default());
        let base = g.render(&s.camera, &whole).unwrap();
        let passes = g.attribute_passes();
        let all = Clip {
            min: Some([-500.0; 3]),
            max: Some([500.0; 3]),
            plane: vec![ClipPlane {
                normal: [0.0, 0.0, 1.0],
                point: [0.0, 0.0, -400.0],
            }],
        };
        let kept = g.render(&s.camera, &opts(&s.render, m, all)).unwrap();
        assert_eq!(kept.image.data, base.image.data, "{m:?}: keep-all clip");
        let none = Clip {
            min: Some([300.0, -500.0, -500.0]),
            ..Clip::default()
        };
        let black = g.render(&s.camera, &opts(&s.render, m, none)).unwrap();
        assert!(base.image.data.iter().any(|&v| v > 10.0), "{m:?}: visible");
        assert!(
            black.image.data.iter().all(|&v| v == 0.0),
            "{m:?}: nothing kept"
        );
        assert_eq!(black.stats.samples, 0, "{m:?}: no samples outside the clip");
        let moved = g
            .render(&s.camera, &opts(&s.render, m, jaw_clip()))
            .unwrap();
        assert!(moved.stats.samples > 0);
        assert_eq!(
            g.attribute_passes(),
            passes,
            "{m:?}: the clip reran the attribute pass"
        );
    }
    common::assert_validation_clean(&ctx);
}

const CLIP_TABLE: &str = r#"
[clip]
min = [-30.0, -200.0, -200.0]
max = [200.0, 200.0, 20.0]

[[clip.plane]]
normal = [0.3, -1.0, 0.5]
point = [0.0, 10.0, 0.0]

[[clip.plane]]
normal = [-1.0, 0.2, -0.1]
point = [25.0, 0.0, 0.0]
"#;

fn jaw_text() -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(root.join("scenes/jaw.toml")).unwrap()
}

/// The `[clip]` table parses to the clip the flags give, the flags override
/// it, and a view saved with a clip loads with the same clip.
#[test]
fn scene_table_flags_and_saved_view_carry_the_clip() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let text = jaw_text() + CLIP_TABLE;
    let s = precast::scene::Scene::parse(&text, "clip.toml".as_ref(), &root).unwrap();
    assert_eq!(s.render.clip, jaw_clip());
    let view = precast::scene::with_view(&text, &s, &s.camera, &s.transfer, &s.render).unwrap();
    let back = precast::scene::Scene::parse(&view, "v.toml".as_ref(), &root).unwrap();
    assert_eq!(back.render.clip, jaw_clip());
    // Saving a view without a clip drops the table.
    let mut none = s.render.clone();
    none.clip = Clip::default();
    let view = precast::scene::with_view(&text, &s, &s.camera, &s.transfer, &none).unwrap();
    let back = precast::scene::Scene::parse(&view, "v.toml".as_ref(), &root).unwrap();
    assert!(back.render.clip.is_none());

    // The CLI: the table renders as the flags do; --no-clip undoes it.
    let dir = temp_dir("clip_flags");
    let data = root.join("data/jaw_64x64x64_u8.mhd");
    let here = jaw_text().replace(
        "data/jaw_64x64x64_u8.mhd",
        &data.to_string_lossy().replace('\\', "/"),
    );
    let with_table = write(&dir, "table.toml", here.clone() + CLIP_TABLE);
    let plain = write(&dir, "plain.toml", here);
    let png = |p: &std::path::Path, extra: &[&str]| {
        let out = render_cpu(&dir, p, extra);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        std::fs::read(dir.join("out.png")).unwrap()
    };
    let from_table = png(&with_table, &[]);
    let from_flags = png(
        &plain,
        &[
            "--clip-min=-30,-200,-200",
            "--clip-max=200,200,20",
            "--clip-plane=0.3,-1,0.5,0,10,0",
            "--clip-plane=-1,0.2,-0.1,25,0,0",
        ],
    );
    assert_eq!(from_table, from_flags);
    assert_ne!(from_table, png(&plain, &[]));
    assert_eq!(png(&with_table, &["--no-clip"]), png(&plain, &[]));
}

/// Bad clips end with one error naming the table or flag and the problem.
#[test]
fn bad_clips_are_clear_errors() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let parse = |extra: &str| {
        let text = if let Some(key) = extra.strip_prefix("[render]\n") {
            jaw_text().replace("[render]\n", &format!("[render]\n{key}"))
        } else {
            jaw_text() + extra
        };
        precast::scene::Scene::parse(&text, "bad.toml".as_ref(), &root)
            .unwrap_err()
            .to_string()
    };
    for (extra, needles) in [
        (
            "[clip]\nmin = [0.0, 0.0, 0.0]\nmax = [1.0, -1.0, 1.0]\n",
            &["bad.toml", "[clip]", "below clip.max"][..],
        ),
        (
            "[clip]\nmin = [0.0, nan, 0.0]\n",
            &["[clip]", "clip.min", "finite"],
        ),
        (
            "[clip]\ncorner = [0.0, 0.0, 0.0]\n",
            &["bad.toml", "corner"],
        ),
        (
            "[[clip.plane]]\nnormal = [0.0, 0.0, 0.0]\npoint = [0.0, 0.0, 0.0]\n",
            &["clip.plane[0]", "non-zero normal"],
        ),
        (
            "[[clip.plane]]\nnormal = [1.0, 0.0]\npoint = [0.0, 0.0, 0.0]\n",
            &["bad.toml", "normal"],
        ),
        ("[render]\nclip = 1\n", &["bad.toml", "clip"]),
    ] {
        let e = parse(extra);
        for n in needles {
            assert!(e.contains(n), "{extra:?}: {e:?} lacks {n:?}");
        }
    }
    let five = "[[clip.plane]]\nnormal = [1.0, 0.0, 0.0]\npoint = [0.0, 0.0, 0.0]\n".repeat(5);
    assert!(parse(&five).contains("at most 4 clip planes"));

    let dir = temp_dir("clip_bad_flags");
    let scene = root.join("jaw.toml");
    for (flag, needles) in [
        ("--clip-min=1,2", &["--clip-min", "3 comma-separated"][..]),
        (
            "--clip-plane=1,0,0,0,0",
            &["--clip-plane", "6 comma-separated"],
        ),
        ("--clip-max=1,x,3", &["--clip-max", "'x' is not a number"]),
        (
            "--clip-plane=0,0,0,1,1,1",
            &["clip.plane[0]", "non-zero normal"],
        ),
        ("--clip-min=NaN,0,0", &["clip.min", "finite"]),
    ] {
        assert_fails(&render_cpu(&dir, &scene, &[flag]), needles);
    }
}
