//! The walk-through viewer in a real window, under an Xvfb X server this
//! test starts (lavapipe presents through its X11 WSI): a scripted orbit
//! ends at the scene camera and its screenshot equals the headless render;
//! moving only the camera runs the attribute pass once (counted); a
//! scripted resize recreates the swapchain; validation (leaks at shutdown
//! included) stays clean. Xvfb is installed by scripts/setup.sh; without it
//! the test fails rather than skips.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use precast::params::RenderOptions;
use precast::render::{Backend, Renderer};

/// An Xvfb server on a free display, killed on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Xvfb {
    fn start() -> Xvfb {
        let n = (0..200)
            .map(|i| 100 + (std::process::id() + i) % 400)
            .find(|n| !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists())
            .expect("a free X display number");
        let display = format!(":{n}");
        let child = Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "640x480x24",
                "-nolisten",
                "tcp",
                // No server reset when the last client leaves: a test's
                // next window would otherwise race the reset and fail to
                // connect (seen once on a loaded 2-core VM).
                "-noreset",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb must be installed to test the viewer (scripts/setup.sh installs it)");
        let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
        let t = Instant::now();
        while !socket.exists() {
            assert!(t.elapsed() < Duration::from_secs(20), "Xvfb did not start");
            std::thread::sleep(Duration::from_millis(50));
        }
        Xvfb { child, display }
    }
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Runs `precast view` on the display; returns the parsed JSON report.
fn view(x: &Xvfb, args: &[&str]) -> serde_json::Value {
    let out = Command::new(env!("CARGO_BIN_EXE_precast"))
        .arg("view")
        .args(args)
        .args(["--json", "--validate"])
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "precast view {args:?} failed: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

#[test]
fn viewer_renders_the_headless_image_and_recreates_on_resize() {
    let x = Xvfb::start();
    let shot = std::env::temp_dir().join(format!("precast-view-{}.png", std::process::id()));
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/jaw.toml");
    let scene_arg = scene.to_str().unwrap();

    // Four frames orbiting 40 degrees onto the scene camera; the first three
    // move (half resolution), the last rests at full resolution.
    let r = view(
        &x,
        &[
            scene_arg,
            "--size",
            "64x64",
            "--frames",
            "4",
            "--orbit",
            "40",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    );
    assert_eq!(r["frames"], 4);
    // The first frame has no timing yet, so it is coarse (half size); the
    // others are coarse only if full frames are slow (coarse_divisor).
    let coarse = r["coarse_frames"].as_u64().unwrap();
    assert!((1..=3).contains(&coarse), "{r}");
    // Four cameras, one attribute pass: only the view changed.
    assert_eq!(r["attribute_passes"], 1);
    assert_eq!(r["validation_errors"], 0, "{}", r["validation_messages"]);
    assert_eq!(r["final_size"], serde_json::json!([64, 64]));

    let s = common::shipped("jaw.toml");
    let mut headless = Renderer::new(&s, Backend::Gpu, Some(common::ctx())).unwrap();
    let o = RenderOptions {
        width: 64,
        height: 64,
        ..s.render.clone()
    };
    let want = headless.render(&s.camera, &o).unwrap().image.to_u8();
    let (w, h, got) = precast::picture::load_gray_png(&shot).unwrap();
    assert_eq!((w, h), (64, 64));
    // Same passes on the same device: identical, well within the 1-level
    // RMS the viewer is allowed.
    let rms = precast::picture::rms_u8(&want, &got).unwrap();
    assert!(
        rms <= 1.0,
        "screenshot differs from the headless render: RMS {rms}"
    );
    eprintln!("viewer screenshot vs headless: RMS {rms}");
    common::assert_validation_clean(&common::ctx());

    // A scripted resize after frame 2 recreates the swapchain once, and the
    // later frames have the new size.
    let r = view(
        &x,
        &[
            scene_arg, "--size", "64x48", "--frames", "5", "--resize", "2:96x80",
        ],
    );
    assert_eq!(r["swapchains"], 2, "{r}");
    assert_eq!(r["final_size"], serde_json::json!([96, 80]));
    assert_eq!(r["validation_errors"], 0, "{}", r["validation_messages"]);

    // The per-pixel mode in the viewer: its frames render, one attribute
    // pass, and the last frame is the headless per-pixel render.
    let r = view(
        &x,
        &[
            scene_arg,
            "--size",
            "48x48",
            "--frames",
            "3",
            "--pixel-error",
            "1",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    );
    assert_eq!(r["frames"], 3);
    assert_eq!(r["attribute_passes"], 1);
    assert_eq!(r["validation_errors"], 0, "{}", r["validation_messages"]);
    let o = RenderOptions {
        width: 48,
        height: 48,
        method: precast::params::Method::Adaptive,
        pixel_error: Some(1.0),
        ..s.render.clone()
    };
    let want = headless.render(&s.camera, &o).unwrap().image.to_u8();
    let (_, _, got) = precast::picture::load_gray_png(&shot).unwrap();
    assert!(precast::picture::rms_u8(&want, &got).unwrap() <= 1.0);
    let _ = std::fs::remove_file(&shot);
}

/// A colour scene in the viewer: one attribute pass (all three components
/// at once) for the whole scripted path (only the view changes), and the screenshot is
/// the headless colour render (RGBA, straight alpha) within 1 level RMS
/// per channel, as for gray.
#[test]
fn viewer_shows_colour_scenes_as_rendered_headless() {
    let x = Xvfb::start();
    let shot = std::env::temp_dir().join(format!("precast-view-colour-{}.png", std::process::id()));
    let want_png = std::env::temp_dir().join(format!(
        "precast-view-colour-want-{}.png",
        std::process::id()
    ));
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/marschner_colour.toml");
    let r = view(
        &x,
        &[
            scene.to_str().unwrap(),
            "--size",
            "48x48",
            "--frames",
            "3",
            "--orbit",
            "20",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    );
    assert_eq!(r["frames"], 3);
    // One colour attribute pass serves the three components of every frame.
    assert_eq!(r["attribute_passes"], 1, "{r}");
    assert_eq!(r["validation_errors"], 0, "{}", r["validation_messages"]);
    let s = common::shipped("marschner_colour.toml");
    let mut headless = Renderer::new(&s, Backend::Gpu, Some(common::ctx())).unwrap();
    let o = RenderOptions {
        width: 48,
        height: 48,
        ..s.render.clone()
    };
    headless
        .render(&s.camera, &o)
        .unwrap()
        .save_png(&want_png, false)
        .unwrap();
    let (a, b) = (
        precast::picture::load_picture(&want_png).unwrap(),
        precast::picture::load_picture(&shot).unwrap(),
    );
    assert!(a.is_colour() && b.is_colour());
    for c in 0..3 {
        let rms = precast::picture::rms(a.channel(c), b.channel(c)).unwrap();
        assert!(rms <= 1.0, "channel {c}: RMS {rms}");
    }
    let _ = std::fs::remove_file(&shot);
    let _ = std::fs::remove_file(&want_png);
}

#[test]
fn viewer_refuses_bad_arguments_clearly() {
    // No display server reachable: a clear error, not a panic.
    let out = Command::new(env!("CARGO_BIN_EXE_precast"))
        .args(["view", "scenes/jaw.toml", "--frames", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("DISPLAY", ":9999")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("error: ") && !err.contains("panicked"),
        "{err}"
    );
    for (args, needle) in [
        (&["--frames", "0"][..], "--frames must be at least 1"),
        (
            &["--screenshot", "x.png"][..],
            "--screenshot needs --frames",
        ),
        (
            &["--frames", "2", "--resize", "oops"][..],
            "--resize must look like",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_precast"))
            .args(["view", "scenes/jaw.toml"])
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// A view changed interactively (camera, iso surface, light, E_b) and saved
/// with `scene::with_view` (the viewer's C key) loads back to the same
/// camera, transfer function and options, and renders the same image.
#[test]
fn saved_view_loads_back_and_renders_identically() {
    use precast::viewer::controls;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let text = std::fs::read_to_string(root.join("jaw.toml")).unwrap();
    let mut s = common::shipped("jaw.toml");
    let camera = controls::zoom(&controls::orbit(&s.camera, s.camera.up, 0.8, 0.3), 0.7);
    s.transfer.surfaces[0].value += 3.0;
    s.transfer.surfaces[0].opacity = 0.6;
    s.transfer.shading.lights[0].direction = glam::DVec3::new(0.0, -1.0, 1.0).normalize();
    let opts = RenderOptions {
        eb: 2.0,
        width: 32,
        height: 32,
        ..s.render.clone()
    };
    let saved = precast::scene::with_view(&text, &s, &camera, &s.transfer, &opts).unwrap();
    let back = precast::scene::Scene::parse(&saved, Path::new("jaw.view.toml"), &root).unwrap();
    assert_eq!(back.camera, camera);
    assert_eq!(back.transfer, s.transfer);
    assert_eq!(back.render, opts);
    let ctx = common::ctx();
    let mut a = Renderer::new(&s, Backend::Gpu, Some(ctx.clone())).unwrap();
    let mut b = Renderer::new(&back, Backend::Gpu, Some(ctx.clone())).unwrap();
    assert_eq!(
        a.render(&camera, &opts).unwrap().image.data,
        b.render(&back.camera, &back.render).unwrap().image.data
    );
    common::assert_validation_clean(&ctx);
}

/// Faults while the viewer runs are errors naming the pass (injected with
/// the PRECAST_INJECT_FAULT test hook, since no driver loses a surface or a
/// device on demand), with exit status 1 and no panic.
#[test]
fn viewer_faults_name_the_pass() {
    let x = Xvfb::start();
    for (fault, needle) in [
        (
            "presentation=surface-lost",
            "window surface lost during presentation (vkQueuePresentKHR)",
        ),
        (
            "presentation=device-lost",
            "device lost during presentation",
        ),
        (
            "attribute pass=device-lost",
            "device lost during attribute pass",
        ),
        (
            "ray casting=out-of-memory",
            "ray casting: vkQueueSubmit failed",
        ),
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_precast"))
            .args([
                "view",
                "scenes/jaw.toml",
                "--size",
                "32x32",
                "--frames",
                "3",
            ])
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("DISPLAY", &x.display)
            .env_remove("WAYLAND_DISPLAY")
            .env("PRECAST_INJECT_FAULT", fault)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{fault}: {err}");
        assert!(
            err.contains(needle) && !err.contains("panicked"),
            "{fault}: {err}"
        );
    }
}
