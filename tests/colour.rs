//! Colour transfer tables (`[transfer]`, `transfer::Table`): a colour
//! render is three components sharing sigma and one attribute pass, cast
//! in one walk on the GPU and one by one by the CPU reference. Checked here:
//! a constant-colour block against its closed form (CPU and GPU, every
//! method), the GPU against the CPU reference per channel on the shipped
//! colour scenes (every caster), and the adaptive method's precision
//! control per channel (RMS falls with E_b; the per-pixel budget holds).

mod common;

use glam::DVec3;
use precast::integral::constant_integral;
use precast::params::{Method, RenderOptions, TexFormat};
use precast::render::{Backend, Renderer};

const N: u32 = 16;

/// Runs the precast binary with `args` in the crate root.
fn precast(args: &[&std::ffi::OsStr]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_precast"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cannot run the precast binary")
}

/// The ramp block of `tests/analytic.rs` (f = 20 + 12 x, gradient (12, 0,
/// 0), 16 voxels deep along the rays) classified by a table whose values
/// at each column are written out in `column` below.
fn block() -> precast::scene::Scene {
    common::parse(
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
eye = [0.0, 0.0, 50.0]
target = [0.0, 0.0, 0.0]
up = [0.0, 1.0, 0.0]
height = 16.0

[transfer]
opacity = [[20.0, 0.0], [200.0, 0.9]]
gradient_opacity = [[0.0, 0.5], [24.0, 1.0]]
colour = [[20.0, 1.0, 0.0, 0.2], [200.0, 0.0, 1.0, 0.8]]
unit_distance = 2.0

[shading]
ambient = 0.1
diffuse = 0.6
specular = 0.3
shininess = 8.0
view = [0.0, 0.0, 1.0]

[[light]]
direction = [0.6, 0.0, 0.8]
"#,
    )
}

/// Column x's (tau_r, tau_g, tau_b, sigma), from the table's definition
/// written out: alpha = 0.9 (12 x / 180) times the gradient factor 0.75 at
/// |g| = 12; sigma = -ln(1 - alpha) / 2 (unit distance 2, spacing 1); the
/// colour at t = 12 x / 180 between its two points; Phong as in
/// `tests/analytic.rs` (normal +-x, light (0.6, 0, 0.8), view z).
fn column(x: u32) -> ([f64; 3], f64) {
    let t = 12.0 * f64::from(x) / 180.0;
    let alpha = 0.9 * t * 0.75;
    let sigma = -(1.0 - alpha).ln() / 2.0;
    let colour = [1.0 - t, t, 0.2 + 0.6 * t];
    let h = (DVec3::new(0.6, 0.0, 0.8) + DVec3::Z).normalize();
    let shade = 255.0 * (0.1 + 0.6 * 0.6 + 0.3 * h.x.abs().powf(8.0));
    (colour.map(|c| shade * c * sigma), sigma)
}

fn opts(method: Method, step: f64) -> RenderOptions {
    RenderOptions {
        method,
        step,
        eb: 0.5,
        bits: 3,
        width: N,
        height: N,
        tau_sigma_format: TexFormat::R32f,
        pixel_error: None,
        // The closed form integrates the whole ray.
        ert_residual: 0.0,
        ..RenderOptions::default()
    }
}

/// Every method, CPU and GPU, each channel and alpha against
/// tau_c (1 - e^{-sigma L}) / sigma and 1 - e^{-sigma L} (L = 16), on the
/// columns 2 ..= 13 (the derivative filter reads two voxels each side, so
/// at the outer two the clamp-to-edge gradient is not the ramp's). CPU:
/// within 1e-5 of the peak (the image is f32, and (SC)R reads R32F voxel
/// tau/sigma: 6e-8 relative each, ~1e-6 over a ray; 10x margin). GPU:
/// within 1e-4 of the peak (`tests/analytic.rs`' f32 bound).
#[test]
fn constant_colour_block_matches_closed_form() {
    let scene = block();
    assert!(scene.transfer.is_colour());
    let ctx = common::ctx();
    let mut cpu = Renderer::new(&scene, Backend::Cpu, None).unwrap();
    let mut gpu = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    let cols: Vec<_> = (0..N).map(column).collect();
    let peak = cols
        .iter()
        .flat_map(|(t, s)| t.map(|t| constant_integral(t, *s, f64::from(N))))
        .fold(0.0, f64::max);
    assert!(peak > 50.0, "the block must be visible (peak {peak})");
    for m in [Method::Rsc, Method::Scr, Method::Adaptive] {
        for (backend, r, tol) in [("cpu", &mut cpu, 1e-5), ("gpu", &mut gpu, 1e-4)] {
            for step in [1.0, 0.3] {
                let out = r.render(&scene.camera, &opts(m, step)).unwrap();
                let rgb = out.colour.as_ref().expect("a colour render");
                for i in 0..(N * N) as usize {
                    if !(2..=13).contains(&(i % N as usize)) {
                        continue;
                    }
                    let (tau, sigma) = cols[i % N as usize];
                    for c in 0..3 {
                        let want = constant_integral(tau[c], sigma, f64::from(N));
                        let got = f64::from(rgb[c].data[i]);
                        assert!(
                            (got - want).abs() <= tol * peak,
                            "{backend} {m:?} step {step} pixel {i} channel {c}: {got} vs {want}"
                        );
                    }
                    let alpha = 1.0 - f64::from(out.transmittance.data[i]);
                    let want = 1.0 - (-sigma * f64::from(N)).exp();
                    assert!((alpha - want).abs() <= 1e-5, "{backend} {m:?} alpha {i}");
                }
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// The GPU (one walk for the three components) against the f64 reference
/// (a walk per component), per channel, on the shipped colour scenes at
/// 64x64 for every caster: the gray bound of
/// `tests/gpu_vs_cpu.rs` (RMS below 0.1 and at most 1 level in 8 bits),
/// for the same reason: each channel is a gray render of the same
/// arithmetic in f32.
#[test]
fn colour_gpu_matches_cpu_per_channel() {
    let ctx = common::ctx();
    for name in ["head_ct_colour.toml", "marschner_colour.toml"] {
        let scene = common::shipped(name);
        let mut g = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
        let mut c = Renderer::new(&scene, Backend::Cpu, None).unwrap();
        for (m, step) in [
            (Method::Rsc, 0.5),
            (Method::Scr, 0.5),
            (Method::Adaptive, 0.5),
        ] {
            let o = RenderOptions {
                method: m,
                step,
                width: 64,
                height: 64,
                ..scene.render.clone()
            };
            let (a, b) = (
                g.render(&scene.camera, &o).unwrap(),
                c.render(&scene.camera, &o).unwrap(),
            );
            // The GPU casts the three components in one walk, the CPU one
            // by one; their walks are the same (shared sigma and
            // attributes), so the counts agree: within 0.1 %, the few rays
            // whose early termination f32 and f64 transmittance decide
            // differently (measured: equal, or 3 of 103832 samples apart).
            let (gs, cs) = (a.stats.samples as f64, b.stats.samples as f64);
            eprintln!("{name} {m:?}: samples gpu {gs} cpu {cs}");
            assert!(
                (gs - cs).abs() <= 1e-3 * cs,
                "{name} {m:?}: samples {gs} vs {cs}"
            );
            let (ga, cb) = (a.colour.unwrap(), b.colour.unwrap());
            for ch in 0..3 {
                let (rms, max) = common::diff_u8(&ga[ch], &cb[ch]);
                eprintln!("{name} {m:?} channel {ch}: rms {rms:.4} max {max}");
                assert!(
                    rms < 0.1 && max <= 1,
                    "{name} {m:?} channel {ch}: rms {rms} max {max}"
                );
            }
        }
    }
    common::assert_validation_clean(&ctx);
}

/// Precision control per channel on the shipped colour scenes at 48x48
/// against R(SC) at step 0.01 (the paper's reference): in the
/// paper's mode each channel's RMS falls as E_b falls (4 -> 1 -> 0.25: the
/// RRL rises, so every segment takes at least as many subintervals), and
/// in the per-pixel mode at E = 1 at least 99.9 % of each channel's pixels
/// are within 1 gray level (the per-pixel criterion, as `tests/pixel_budget.rs`
/// checks it for gray).
#[test]
fn adaptive_precision_holds_per_channel() {
    let ctx = common::ctx();
    for name in ["head_ct_colour.toml", "marschner_colour.toml"] {
        eprintln!("{name}");
        let scene = common::shipped(name);
        let mut g = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
        let base = RenderOptions {
            width: 48,
            height: 48,
            ert_residual: 0.0,
            ..scene.render.clone()
        };
        let reference = g
            .render(
                &scene.camera,
                &RenderOptions {
                    method: Method::Rsc,
                    step: 0.01,
                    ..base.clone()
                },
            )
            .unwrap()
            .colour
            .unwrap();
        let mut last = [f64::INFINITY; 3];
        for eb in [4.0, 1.0, 0.25] {
            let out = g
                .render(
                    &scene.camera,
                    &RenderOptions {
                        method: Method::Adaptive,
                        eb,
                        bits: 7,
                        pixel_error: None,
                        ..base.clone()
                    },
                )
                .unwrap()
                .colour
                .unwrap();
            for c in 0..3 {
                let rms = common::rms_f(&out[c], &reference[c]);
                eprintln!("E_b {eb} channel {c}: rms {rms:.4}");
                assert!(
                    rms <= last[c],
                    "E_b {eb} channel {c}: rms {rms} after {}",
                    last[c]
                );
                last[c] = rms;
            }
        }
        let out = g
            .render(
                &scene.camera,
                &RenderOptions {
                    method: Method::Adaptive,
                    pixel_error: Some(1.0),
                    ..base.clone()
                },
            )
            .unwrap();
        let rgb = out.colour.unwrap();
        for c in 0..3 {
            let within = rgb[c]
                .data
                .iter()
                .zip(&reference[c].data)
                .filter(|(&a, &b)| (a - b).abs() <= 1.0)
                .count() as f64
                / rgb[c].data.len() as f64;
            eprintln!("E = 1 channel {c}: {:.4} within", within);

            assert!(
                within >= 0.999,
                "{name} channel {c}: {within} within 1 gray level"
            );
        }
    }
    common::assert_validation_clean(&ctx);
}

/// A built-in preset through `Scene::preset_table` (the viewer's preset
/// cycling) is the table the scene makes of it with the same `rescale`;
/// and `Scene::reload_transfer` picks up an edited scene file.
#[test]
fn presets_map_through_the_scene_and_reload() {
    let dir = common::files::temp_dir("colour_presets");
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes/data/headsq_64x64x93_u16le.mhd");
    let text = |tf: &str| {
        format!(
            "[volume]\nkind = \"file\"\npath = {data:?}\n\n[camera]\nprojection = \"orthographic\"\n\
             eye = [0.0, -400.0, 0.0]\nup = [0.0, 0.0, 1.0]\nheight = 300.0\n\n[transfer]\n{tf}"
        )
    };
    let path = dir.join("s.toml");
    std::fs::write(
        &path,
        text("builtin = \"ct-bone\"\nrescale = [-1619.2, 3256.8]\n"),
    )
    .unwrap();
    let mut sc = precast::scene::Scene::load(&path).unwrap();
    let own = sc.transfer.table.clone().unwrap();
    let again = sc.preset_table(&precast::transfer_table::builtin::get("ct-bone").unwrap());
    assert_eq!(own.opacity.len(), again.opacity.len());
    for (a, b) in own
        .opacity
        .iter()
        .chain(&own.colour.iter().map(|c| [c[0], c[1]]).collect::<Vec<_>>())
        .zip(
            again.opacity.iter().chain(
                &again
                    .colour
                    .iter()
                    .map(|c| [c[0], c[1]])
                    .collect::<Vec<_>>(),
            ),
        )
    {
        assert!(
            (a[0] - b[0]).abs() <= 1e-9 * a[0].abs().max(1.0),
            "{a:?} {b:?}"
        );
        assert_eq!(a[1], b[1]);
    }
    assert_eq!((own.density, own.shade), (again.density, again.shade));

    std::fs::write(
        &path,
        text("opacity = [[0.0, 0.0], [1000.0, 0.5]]\ncolour = [[0.0, 1.0, 0.0, 0.0]]\n"),
    )
    .unwrap();
    sc.reload_transfer().unwrap();
    let t = sc.transfer.table.as_ref().unwrap();
    assert_eq!(t.opacity.len(), 2);
    assert_eq!(t.colour.len(), 1);
    // A scene that no longer parses keeps what it had and says why.
    std::fs::write(&path, text("opacity = [[5.0, 0.0], [1.0, 0.5]]\n")).unwrap();
    let e = sc.reload_transfer().unwrap_err().to_string();
    assert!(
        e.contains("increasing order") && e.contains("s.toml"),
        "{e}"
    );
    assert_eq!(sc.transfer.table.as_ref().unwrap().opacity.len(), 2);
}

/// `batch` writes a colour scene's frames as RGBA and `info` describes
/// its table (64 colour points: the diverging map resampled); the paper's
/// gray experiment refuses colour, saying so.
#[test]
fn colour_batches_and_refusals() {
    let dir = common::files::temp_dir("colour_batch");
    let out = precast(&[
        "batch".as_ref(),
        "scenes/marschner_colour.toml".as_ref(),
        "--frames".as_ref(),
        "1".as_ref(),
        "--size".as_ref(),
        "16x16".as_ref(),
        "--out".as_ref(),
        dir.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let frames: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(frames.len(), 1, "{frames:?}");
    let p = precast::picture::load_picture(&frames[0]).unwrap();
    assert!(p.is_colour() && p.alpha.is_some());
    let info = precast(&["info".as_ref(), "scenes/marschner_colour.toml".as_ref()]);
    let info = String::from_utf8_lossy(&info.stdout);
    assert!(
        info.contains("table of 6 opacity, 0 gradient and 64 colour points (colour"),
        "{info}"
    );

    let scene = common::shipped("marschner_colour.toml");
    let ctx = common::ctx();
    let out = common::files::temp_dir("colour_experiment");
    let cfg = precast::experiment::ExperimentConfig {
        out: out.to_path_buf(),
        ..precast::experiment::ExperimentConfig::default()
    };
    let Err(e) = precast::experiment::run(&scene, &cfg, ctx, None) else {
        panic!("the experiment took a colour scene");
    };
    let e = e.to_string();
    assert!(
        e.contains("gray evaluation") && e.contains("marschner_colour"),
        "{e}"
    );
}

/// `render --brick i/N` parts of a colour render carry its red, green and
/// blue, and composite channel by channel (one transmittance and entry:
/// the components share sigma) to the whole render within 1/256 gray level
/// at every pixel and channel, the criterion of `tests/bricks.rs` for gray
/// parts (the whole render without early termination, which a part cannot
/// do); `precast composite` writes them as RGBA.
#[test]
fn colour_parts_composite_to_the_whole_render() {
    let dir = common::files::temp_dir("colour_parts");
    let scene = common::shipped("marschner_colour.toml");
    for method in ["scr", "adaptive"] {
        let parts: Vec<std::path::PathBuf> = (0..3)
            .map(|i| {
                let p = dir.join(format!("{method}{i}.exr"));
                let out = precast(&[
                    "render".as_ref(),
                    "scenes/marschner_colour.toml".as_ref(),
                    "--brick".as_ref(),
                    format!("{i}/3").as_ref(),
                    "--size".as_ref(),
                    "24".as_ref(),
                    "--method".as_ref(),
                    method.as_ref(),
                    "--step".as_ref(),
                    "0.5".as_ref(),
                    "-o".as_ref(),
                    p.as_os_str(),
                ]);
                assert!(
                    out.status.success(),
                    "{}",
                    String::from_utf8_lossy(&out.stderr)
                );
                p
            })
            .collect();
        let loaded: Vec<_> = parts
            .iter()
            .map(|p| precast::parts::load(p).unwrap())
            .collect();
        assert!(loaded.iter().all(|p| p.intensity.len() == 3));
        let (rgb, trans) = precast::parts::composite_parts(&loaded).unwrap();
        let mut r = Renderer::new(&scene, Backend::Gpu, Some(common::ctx())).unwrap();
        let o = RenderOptions {
            method: if method == "scr" {
                Method::Scr
            } else {
                Method::Adaptive
            },
            step: 0.5,
            width: 24,
            height: 24,
            ert_residual: 0.0,
            ..scene.render.clone()
        };
        let whole = r.render(&scene.camera, &o).unwrap();
        let want = whole.colour.unwrap();
        for c in 0..3 {
            let worst = (0..rgb[c].data.len())
                .map(|i| (rgb[c].data[i] - want[c].data[i]).abs())
                .fold(0.0f32, f32::max);
            assert!(worst <= 1.0 / 256.0, "{method} channel {c}: {worst}");
        }
        let worst_t = (0..trans.data.len())
            .map(|i| (trans.data[i] - whole.transmittance.data[i]).abs())
            .fold(0.0f32, f32::max);
        assert!(worst_t <= 1e-5, "{method} transmittance: {worst_t}");
        let png = dir.join(format!("{method}.png"));
        let mut args: Vec<&std::ffi::OsStr> = vec!["composite".as_ref()];
        args.extend(parts.iter().map(|p| p.as_os_str()));
        args.extend(["-o".as_ref(), png.as_os_str(), "--png16".as_ref()]);
        let out = precast(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let img = image::open(&png).unwrap();
        assert_eq!(img.color(), image::ColorType::Rgba16);
    }
}

/// A colour scene bricked on one device (a memory budget of 300 KiB cuts
/// the Marschner-Lobb volume) writes the same 16-bit RGBA PNG byte for
/// byte as the whole render: each component's bricked render is the whole
/// one (`tests/bricked.rs`).
#[test]
fn colour_renders_in_bricks_as_whole() {
    let dir = common::files::temp_dir("colour_bricks");
    let render = |name: &str, extra: &[&str]| {
        let png = dir.join(name);
        let mut args: Vec<&std::ffi::OsStr> = vec![
            "render".as_ref(),
            "scenes/marschner_colour.toml".as_ref(),
            "--size".as_ref(),
            "24x24".as_ref(),
            "--png16".as_ref(),
            "-o".as_ref(),
            png.as_os_str(),
        ];
        args.extend(extra.iter().map(std::ffi::OsStr::new));
        let out = precast(&args);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        (
            std::fs::read(&png).unwrap(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    let (whole, _) = render("whole.png", &[]);
    let (bricked, said) = render("bricked.png", &["--memory-budget", "300K"]);
    assert!(said.contains("bricks"), "{said}");
    assert!(whole == bricked, "the bricked colour render differs");
}

/// The RGBA PNG of a colour render holds straight colour (intensity /
/// alpha) and alpha = 1 - T, on the gray PNGs' scales: I = (100, 50, 0) at
/// T = 0.5 is (200, 100, 0, 128) in 8 bits (255 x 0.5 = 127.5 rounds up)
/// and (51200, 25600, 0, 32768) in 16 (65535 x 0.5 = 32767.5 rounds up).
#[test]
fn colour_png_is_straight_rgba() {
    use precast::picture::{save_colour_png, FloatImage};
    let dir = common::files::temp_dir("colour_png");
    let one = |v: f32| FloatImage {
        width: 1,
        height: 1,
        data: vec![v],
    };
    let rgb = [one(100.0), one(50.0), one(0.0)];
    let p8 = dir.join("c8.png");
    save_colour_png(&p8, &rgb, &one(0.5), false).unwrap();
    let img = image::open(&p8).unwrap().into_rgba8();
    assert_eq!(img.get_pixel(0, 0).0, [200, 100, 0, 128]);
    let p16 = dir.join("c16.png");
    save_colour_png(&p16, &rgb, &one(0.5), true).unwrap();
    let img = image::open(&p16).unwrap().into_rgba16();
    assert_eq!(img.get_pixel(0, 0).0, [51200, 25600, 0, 32768]);
    // No opacity: no colour either (0 where alpha is 0).
    save_colour_png(&p8, &rgb, &one(1.0), false).unwrap();
    assert_eq!(
        image::open(&p8).unwrap().into_rgba8().get_pixel(0, 0).0,
        [0, 0, 0, 0]
    );
}

/// A colour table's attribute pass computes its three components at once:
/// one RGBA texture of tau red, green, blue and sigma, and one attribute
/// byte per region whose D(c) is the largest component's and whose RMF is
/// (SC)R only where every component is constant. Checked: that byte is
/// exactly the combination of the components' own (CPU, on a sample of
/// regions); the GPU's textures and bytes equal the CPU's per component
/// (as `tests/gpu_vs_cpu.rs` checks gray ones: RMF identical, a D code off
/// by one only at a code boundary, tau and sigma within one texel step);
/// one pass serves every component's render and a changed view; and the
/// adaptive method reads 6 B per voxel at 8 bits (1 volume, 4 tau/sigma,
/// 1 attribute), as `Memory` reports.
#[test]
fn one_colour_attribute_pass_serves_every_component() {
    let ctx = common::ctx();
    let scene = common::shipped("marschner_colour.toml");
    let tf = &scene.transfer;
    let vol = scene.volume.whole().unwrap();
    let o = RenderOptions {
        method: Method::Adaptive,
        width: 32,
        height: 32,
        tau_sigma_format: TexFormat::R8,
        ..scene.render.clone()
    };
    let cpu = precast::cpu::attributes::compute(vol, &tf.channel(1), &o, true);
    // The combination, against each component's own pass, region by region.
    let grid = precast::grid::Grid::new(vol.dims, vol.spacing);
    let all = precast::cpu::attributes::components(tf);
    let [nx, ny, nz] = vol.dims;
    let (mut checked, mut differ) = (0, 0);
    for i in (0..nx * ny * nz).step_by(7) {
        let v = [i % nx, (i / nx) % ny, i / (nx * ny)];
        let both = precast::cpu::attributes::attribute_voxel(vol, &grid, &all, &o, true, v);
        let one: Vec<_> = (0..3)
            .map(|c| {
                precast::cpu::attributes::attribute_voxel(
                    vol,
                    &grid,
                    std::slice::from_ref(&all[c]),
                    &o,
                    true,
                    v,
                )
            })
            .collect();
        let d = one.iter().map(|r| r.d).fold(0.0, f64::max);
        assert_eq!(both.d, d, "region {v:?}");
        let scr = one
            .iter()
            .all(|r| u32::from(r.attr) == precast::layout::ATTR_SCR);
        assert_eq!(both.attr, precast::attributes::pack_attribute(scr, d));
        for (c, own) in one.iter().enumerate() {
            assert_eq!(both.tau[c], own.tau[0]);
        }
        differ += (one[0].attr != one[2].attr) as usize;
        checked += 1;
    }
    // The components' own bytes differ (else the test shows nothing).
    assert!(differ * 20 > checked, "{differ} of {checked}");

    let mut g = precast::gpu::GpuRenderer::new(&ctx, &scene.volume).unwrap();
    let step = 1.0 / 255.0;
    let mut bytes = None;
    for c in 0..3 {
        let ga = g
            .read_attributes(&scene.camera, &tf.channel(c), &o)
            .unwrap();
        let n = ga.attr.len();
        let mut code_diff = 0;
        for i in 0..n {
            let (cc, gc) = (cpu.attr[i], ga.attr[i]);
            let rmf = |b: u8| precast::attributes::unpack_attribute(b).0;
            assert_eq!(rmf(cc), rmf(gc), "RMF at {i}");
            if cc != gc {
                code_diff += 1;
                assert_eq!(cc.abs_diff(gc), 1, "voxel {i}: code {cc} vs {gc}");
            }
            let t = cpu.tau_of(c as usize)[i];
            assert!(
                (f64::from(ga.tau[i]) - t).abs() <= step * 1.01,
                "tau {c} at {i}"
            );
            let s = cpu.voxels.sigma[i];
            assert!(
                (f64::from(ga.sigma[i]) - s).abs() <= step * 1.01,
                "sigma at {i}"
            );
        }
        eprintln!("component {c}: D code differs at {code_diff} of {n}");
        assert!(code_diff * 200 <= n, "{code_diff} code differences");
        // The same bytes for every component: one set.
        assert!(bytes.as_ref().is_none_or(|b| *b == ga.attr));
        bytes = Some(ga.attr);
    }
    assert_eq!(g.attribute_passes, 1);

    for backend in [Backend::Gpu, Backend::Cpu] {
        let mut r = Renderer::new(&scene, backend, Some(ctx.clone())).unwrap();
        let out = r.render(&scene.camera, &o).unwrap();
        let mut moved = scene.camera;
        moved.eye += DVec3::new(0.5, 0.0, 0.0);
        r.render(&moved, &o).unwrap();
        assert_eq!(r.attribute_passes(), 1, "{backend:?}");
        if backend == Backend::Gpu {
            let m = out.stats.memory.unwrap();
            eprintln!(
                "memory: {} B/voxel allocated, {} B/voxel of texels",
                m.bytes_per_voxel(),
                m.texel_bytes_per_voxel
            );
            assert_eq!(m.texel_bytes_per_voxel, 6.0);
            assert_eq!(m.tau_sigma_bytes, 4 * m.voxels);
        }
    }
    common::assert_validation_clean(&ctx);
}
