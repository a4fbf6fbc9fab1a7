//! The `precast` binary on bad input: every case must exit with status 1 and
//! one clear message on stderr that names the problem (and the file, where a
//! file is involved), never a panic, a signal or a Vulkan crash.
//!
//! Inputs are written to a fresh folder under `std::env::temp_dir()` per
//! test. Checks that happen before rendering use `--backend cpu` and tiny
//! images so the suite is fast; the device-limit case uses the GPU backend
//! with `PRECAST_VALIDATE=1`.

use std::ffi::OsStr;
use std::path::Path;
use std::process::Command;

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

// --- baseline ---------------------------------------------------------------

/// Guards the fixtures: the unmodified scenes must render, or every failure below proves nothing.
#[test]
fn good_scenes_render() {
    let dir = temp_dir("good");
    let scene = write(&dir, "scene.toml", good_scene());
    let out = render_cpu(&dir, &scene, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let data = write(&dir, "volume.raw", [7u8; 64]);
    let scene = write(
        &dir,
        "raw.toml",
        raw_scene(&data, "[4, 4, 4]", "[1.0, 1.0, 1.0]"),
    );
    let out = render_cpu(&dir, &scene, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

// --- scene files ------------------------------------------------------------

/// Guards a missing scene file: the error names the path and says it does not exist.
#[test]
fn missing_scene_file() {
    let dir = temp_dir("missing-scene");
    let scene = dir.join("nope.toml");
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene), "No such file or directory"]);
}

/// Guards against the OS error being printed twice ("...: No such file (os error 2): No such file (os error 2)").
#[test]
fn missing_file_message_is_not_repeated() {
    let dir = temp_dir("missing-once");
    let scene = dir.join("nope.toml");
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");

    let (data, out) = render_raw("missing-once-data", None, "[4, 4, 4]", "[1.0, 1.0, 1.0]");
    assert_fails(&out, &[&s(&data)]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(stderr.matches("os error 2").count(), 1, "{stderr}");
}

/// Guards a scene that is not TOML at all: a TOML parse error naming the file.
#[test]
fn scene_not_toml() {
    let dir = temp_dir("not-toml");
    let scene = write(&dir, "scene.toml", "this is [not toml\n");
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene), "TOML parse error", "line 1"]);
}

/// Guards strict parsing of the top level: an unknown key is named, not ignored.
#[test]
fn unknown_top_level_key() {
    let dir = temp_dir("unknown-top");
    let scene = write(&dir, "scene.toml", format!("colour = 1\n{}", good_scene()));
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene), "unknown field `colour`"]);
}

/// Guards strict parsing inside [camera]: an unknown key is named with the valid ones.
#[test]
fn unknown_camera_key() {
    let (scene, out) = render_camera(
        "unknown-camera",
        &format!("{GOOD_CAMERA}\nzoom = 2.0"),
        GOOD_HEIGHT,
    );
    assert_fails(&out, &[&s(&scene), "unknown field `zoom`", "projection"]);
}

/// Guards a scene without [camera]: the missing table is named.
#[test]
fn missing_camera() {
    let dir = temp_dir("missing-camera");
    let text = good_scene();
    let start = text.find("[camera]").unwrap();
    let end = text.find("[[iso]]").unwrap();
    let text = format!("{}{}", &text[..start], &text[end..]);
    let scene = write(&dir, "scene.toml", text);
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene), "missing field `camera`"]);
}

/// Guards a wrongly typed camera value (`eye = "x"`): the type error is shown.
#[test]
fn camera_wrong_type() {
    let (scene, out) = render_camera(
        "wrong-type",
        "eye = \"x\"\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]",
        GOOD_HEIGHT,
    );
    assert_fails(
        &out,
        &[
            &s(&scene),
            "invalid type",
            "expected an array of length 3",
            "eye",
        ],
    );
}

/// Guards a NaN camera vector (valid TOML): rejected as not finite, not rendered as garbage.
#[test]
fn camera_nan_eye() {
    let (scene, out) = render_camera(
        "nan-eye",
        "eye = [nan, 0, 0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]",
        GOOD_HEIGHT,
    );
    assert_fails(&out, &[&s(&scene), "camera.eye is not finite"]);
}

/// Guards a zero `up` vector (would normalise to NaN).
#[test]
fn camera_zero_up() {
    let (scene, out) = render_camera(
        "zero-up",
        "eye = [0.0, -10.0, 0.0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 0.0]",
        GOOD_HEIGHT,
    );
    assert_fails(&out, &[&s(&scene), "camera.up is the zero vector"]);
}

/// Guards eye == target (no view direction).
#[test]
fn camera_eye_equals_target() {
    let (scene, out) = render_camera(
        "eye-target",
        "eye = [1.0, 2.0, 3.0]\ntarget = [1.0, 2.0, 3.0]\nup = [0.0, 0.0, 1.0]",
        GOOD_HEIGHT,
    );
    assert_fails(&out, &[&s(&scene), "camera.eye equals camera.target"]);
}

/// Guards `up` parallel to the view direction (degenerate frame).
#[test]
fn camera_up_parallel_to_view() {
    let (scene, out) = render_camera(
        "up-parallel",
        "eye = [0.0, -10.0, 0.0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 3.0, 0.0]",
        GOOD_HEIGHT,
    );
    assert_fails(
        &out,
        &[&s(&scene), "camera.up is parallel to the view direction"],
    );
}

/// Guards a negative orthographic `camera.height`.
#[test]
fn camera_negative_height() {
    let (scene, out) = render_camera("neg-height", GOOD_CAMERA, "height = -1.0");
    assert_fails(
        &out,
        &[&s(&scene), "camera.height must be a positive number", "-1"],
    );
}

/// Guards a zero orthographic `camera.height`.
#[test]
fn camera_zero_height() {
    let (scene, out) = render_camera("zero-height", GOOD_CAMERA, "height = 0.0");
    assert_fails(
        &out,
        &[
            &s(&scene),
            "camera.height must be a positive number",
            "got 0",
        ],
    );
}

// --- raw volumes ------------------------------------------------------------

/// Guards a raw file shorter than its dims: "truncated", with both byte counts and the path.
#[test]
fn raw_truncated() {
    let (data, out) = render_raw("raw-truncated", Some(63), "[4, 4, 4]", "[1.0, 1.0, 1.0]");
    assert_fails(
        &out,
        &[
            &s(&data),
            "file is truncated",
            "expected 64 bytes",
            "has 63 bytes",
        ],
    );
}

/// Guards a raw file longer than its dims (wrong dims or type): never read silently.
#[test]
fn raw_too_long() {
    let (data, out) = render_raw("raw-long", Some(65), "[4, 4, 4]", "[1.0, 1.0, 1.0]");
    assert_fails(
        &out,
        &[
            &s(&data),
            "file is longer than expected",
            "expected 64 bytes",
            "has 65 bytes",
        ],
    );
}

/// Guards dims whose product overflows: rejected before any allocation.
/// (A raw volume beyond `Volume::MAX_VOXELS` streams from its file, so the
/// count that must fit is the file's: 64 bits.)
#[test]
fn raw_dims_overflow() {
    let (data, out) = render_raw(
        "raw-overflow",
        Some(64),
        "[4294967295, 4294967295, 4294967295]",
        "[1.0, 1.0, 1.0]",
    );
    assert_fails(
        &out,
        &[
            &s(&data),
            "4294967295x4294967295x4294967295",
            "overflow a 64-bit voxel count",
        ],
    );
}

/// Guards a zero dimension.
#[test]
fn raw_zero_dim() {
    let (data, out) = render_raw("raw-zero-dim", Some(64), "[4, 0, 4]", "[1.0, 1.0, 1.0]");
    assert_fails(&out, &[&s(&data), "dims 4x0x4 contain a zero"]);
}

/// Guards a negative spacing.
#[test]
fn raw_negative_spacing() {
    let (data, out) = render_raw("raw-neg-spacing", Some(64), "[4, 4, 4]", "[1.0, -1.0, 1.0]");
    assert_fails(&out, &[&s(&data), "spacing", "must be finite and > 0"]);
}

/// Guards a scene whose raw data file is missing: the data path (not just the scene) is named.
#[test]
fn raw_missing_data_file() {
    let (data, out) = render_raw("raw-missing", None, "[4, 4, 4]", "[1.0, 1.0, 1.0]");
    assert_fails(&out, &[&s(&data), "No such file or directory"]);
}

// --- device limits ----------------------------------------------------------

/// A volume wider than maxImageDimension3D renders in bricks on the GPU
/// (no Vulkan error, no refusal), and its image is the CPU reference's:
/// within 1 gray level at every 8-bit pixel (the GPU-vs-CPU tolerance of
/// R(SC): f32 against f64 rounding).
#[test]
fn volume_beyond_device_3d_limit_renders_in_bricks() {
    // 5000 exceeds lavapipe's 4096; on a device with a larger limit use one more than it.
    let ctx = precast::gpu::Context::new(&precast::gpu::ContextOptions {
        device: None,
        validation: false,
        window: None,
        ..Default::default()
    })
    .expect("a Vulkan device (lavapipe) is needed for this test");
    let limit = ctx.limits().max_image_dimension3_d;
    drop(ctx);
    let n = 5000.max(limit as usize + 1);

    let dir = temp_dir("device-limit");
    // 40, but 60 on the middle row (y = 1) of a band 3 world units wide in
    // x around the middle: the camera looks along y at the iso surfaces
    // (50.5) in front of and behind that row, with empty space either side.
    let bytes: Vec<u8> = (0..9 * n)
        .map(|i| {
            let (x, y) = (i % n, (i / n) % 3);
            if y == 1 && x + 150 >= n / 2 && x < n / 2 + 150 {
                60
            } else {
                40
            }
        })
        .collect();
    let data = write(&dir, "volume.raw", bytes);
    let scene = write(
        &dir,
        "scene.toml",
        raw_scene(&data, &format!("[{n}, 3, 3]"), "[0.01, 1.0, 1.0]"),
    );
    let mut pngs = Vec::new();
    for backend in ["gpu", "cpu"] {
        let png = dir.join(format!("{backend}.png"));
        let args: [&OsStr; 9] = [
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            png.as_os_str(),
            "--size".as_ref(),
            "16x16".as_ref(),
            "--validate".as_ref(),
            "--backend".as_ref(),
            backend.as_ref(),
        ];
        let out = precast(args, true);
        assert!(
            out.status.success(),
            "{backend}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        if backend == "gpu" {
            let text = String::from_utf8_lossy(&out.stdout);
            assert!(text.contains(" bricks"), "not bricked: {text}");
        }
        pngs.push(image::open(&png).unwrap().to_luma8().into_raw());
    }
    let worst = pngs[0]
        .iter()
        .zip(&pngs[1])
        .map(|(&a, &b)| a.abs_diff(b))
        .max()
        .unwrap_or(0);
    assert!(worst <= 1, "GPU bricked vs CPU: {worst} gray levels");
    assert!(
        pngs[1].iter().any(|&v| v > 0),
        "the reference image is empty"
    );
}

/// Guards `--memory-budget` and `[render] memory_budget`: text that is not
/// a byte count names the flag or the scene field, and a budget too small
/// for one brick with its ghost layers says so and what would do.
#[test]
fn memory_budget_errors() {
    let out = render_with_flags("budget-unit", &["--memory-budget", "12 parsecs"]);
    assert_fails(
        &out,
        &["--memory-budget", "not a byte count", "unit must be one of"],
    );
    let out = render_with_flags("budget-zero", &["--memory-budget", "0"]);
    assert_fails(&out, &["--memory-budget", "at least 1 byte"]);

    let dir = temp_dir("budget-scene");
    let bad = good_scene() + "\n[render]\nmemory_budget = \"lots\"\n";
    let scene = write(&dir, "bad.toml", bad);
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &["bad.toml", "memory_budget", "not a byte count"]);
    let fine = good_scene() + "\n[render]\nmemory_budget = \"1 GiB\"\n";
    let scene = write(&dir, "fine.toml", fine);
    let out = render_cpu(&dir, &scene, &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let png = dir.join("tiny.png");
    let args: [&OsStr; 9] = [
        "render".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        png.as_os_str(),
        "--size".as_ref(),
        "8x8".as_ref(),
        "--validate".as_ref(),
        "--memory-budget".as_ref(),
        "1K".as_ref(),
    ];
    let out = precast(args, true);
    assert_fails(
        &out,
        &[
            "memory budget of 0.00 MiB is too small",
            "ghost layers",
            "give --memory-budget at least",
        ],
    );
    assert!(!png.exists(), "no image may be written");
}

/// `info SCENE` says whether the scene's render runs whole on the device
/// or in how many bricks under its `[render] memory_budget`.
#[test]
fn info_reports_whole_or_bricks() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let jaw = std::fs::read_to_string(root.join("jaw.toml")).unwrap();
    let run = |scene: &Path| {
        let out = precast(["info".as_ref(), scene.as_os_str()], true);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        String::from_utf8_lossy(&out.stdout).into_owned()
    };
    let whole = run(&root.join("jaw.toml"));
    assert!(whole.contains("device     renders whole on"), "{whole}");
    let dir = temp_dir("info-bricks");
    let data = root.join("data/jaw_64x64x64_u8.mhd");
    let small = jaw
        .replace("data/jaw_64x64x64_u8.mhd", &s(&data))
        .replace("[render]\n", "[render]\nmemory_budget = \"4 MiB\"\n");
    let scene = write(&dir, "jaw_small.toml", small);
    let bricked = run(&scene);
    assert!(bricked.contains("renders in "), "{bricked}");
    assert!(bricked.contains("memory budget 4.0 MiB"), "{bricked}");
}

/// A file volume beyond the host memory budget streams: the render is the
/// in-memory render byte for byte (16-bit PNG), `info` says so, the scene
/// key does the same as the flag, and the CPU reference, which needs the
/// whole volume, refuses with the numbers.
#[test]
fn host_memory_budget_streams_the_volume() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let jaw = root.join("jaw.toml");
    let dir = temp_dir("host-budget");
    let render = |scene: &Path, name: &str, extra: &[&str]| {
        let png = dir.join(name);
        let mut args: Vec<&OsStr> = vec![
            "render".as_ref(),
            scene.as_os_str(),
            "-o".as_ref(),
            png.as_os_str(),
            "--size".as_ref(),
            "24x20".as_ref(),
            "--png16".as_ref(),
            "--validate".as_ref(),
        ];
        args.extend(extra.iter().map(|a| OsStr::new(*a)));
        let out = precast(args, true);
        (out, png)
    };
    let (out, whole) = render(&jaw, "whole.png", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The jaw's 64^3 bytes take 768 KiB to read whole.
    let (out, streamed) = render(&jaw, "streamed.png", &["--host-memory-budget", "96K"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("bricks"));
    assert_eq!(
        std::fs::read(&whole).unwrap(),
        std::fs::read(&streamed).unwrap()
    );

    let text = std::fs::read_to_string(&jaw).unwrap().replace(
        "path = \"data/jaw_64x64x64_u8.mhd\"",
        &format!(
            "path = {:?}\nhost_memory_budget = \"96 KiB\"",
            root.join("data/jaw_64x64x64_u8.mhd")
        ),
    );
    let scene = write(&dir, "jaw_streamed.toml", text);
    let (out, keyed) = render(&scene, "keyed.png", &[]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(&whole).unwrap(),
        std::fs::read(&keyed).unwrap()
    );
    let info = precast(["info".as_ref(), scene.as_os_str()], true);
    let info = String::from_utf8_lossy(&info.stdout).into_owned();
    assert!(
        info.contains("streamed brick by brick") && info.contains("host memory budget 96.00 KiB"),
        "{info}"
    );

    let (out, _) = render(&scene, "cpu.png", &["--backend", "cpu"]);
    assert_fails(
        &out,
        &[
            "needs the whole 64x64x64 volume",
            "host memory budget of 96.00 KiB",
        ],
    );
    let (out, _) = render(&jaw, "bad.png", &["--host-memory-budget", "much"]);
    assert_fails(&out, &["--host-memory-budget", "not a byte count"]);
}

// --- render options ---------------------------------------------------------

/// Guards `--step 0` (would never advance along the ray).
#[test]
fn step_zero() {
    let out = render_with_flags("step-zero", &["--step", "0"]);
    assert_fails(
        &out,
        &["invalid option", "step must be a number >=", "got 0"],
    );
}

/// Guards `--step -1` written with a space: clap must take -1 as the value, and the range check reject it.
#[test]
fn step_negative() {
    let out = render_with_flags("step-neg", &["--step", "-1"]);
    assert_fails(&out, &["step must be a number >=", "got -1"]);
}

/// Guards a negative step given as `--step=-1`, which does reach the range check.
#[test]
fn step_negative_with_equals() {
    let out = render_with_flags("step-neg-eq", &["--step=-1"]);
    assert_fails(
        &out,
        &["invalid option", "step must be a number >=", "got -1"],
    );
}

/// Guards `--step nan` (parses as f64, must still be rejected).
#[test]
fn step_nan() {
    let out = render_with_flags("step-nan", &["--step", "nan"]);
    assert_fails(
        &out,
        &["invalid option", "step must be a number >=", "got NaN"],
    );
}

/// Guards `--eb -1` written with a space: clap must take -1 as the value, and the range check reject it.
#[test]
fn eb_negative() {
    let out = render_with_flags("eb-neg", &["--eb", "-1"]);
    assert_fails(
        &out,
        &["error bound E_b must be a finite number >= 0", "got -1"],
    );
}

/// Guards a negative error bound given as `--eb=-1`, which does reach the range check.
#[test]
fn eb_negative_with_equals() {
    let out = render_with_flags("eb-neg-eq", &["--eb=-1"]);
    assert_fails(
        &out,
        &[
            "invalid option",
            "error bound E_b must be a finite number >= 0",
            "got -1",
        ],
    );
}

/// Guards `--eb nan`.
#[test]
fn eb_nan() {
    let out = render_with_flags("eb-nan", &["--eb", "nan"]);
    assert_fails(
        &out,
        &[
            "invalid option",
            "error bound E_b must be a finite number >= 0",
            "got NaN",
        ],
    );
}

/// Guards `--bits 0` (below the RRL range).
#[test]
fn bits_zero() {
    let out = render_with_flags("bits-zero", &["--bits", "0"]);
    assert_fails(
        &out,
        &["invalid option", "RRL bits must be in 1..=7", "got 0"],
    );
}

/// Guards `--bits 8` (the attribute byte has room for 7 RRL bits only).
#[test]
fn bits_eight() {
    let out = render_with_flags("bits-eight", &["--bits", "8"]);
    assert_fails(
        &out,
        &["invalid option", "RRL bits must be in 1..=7", "got 8"],
    );
}

/// Guards a zero-width image size.
#[test]
fn size_zero_width() {
    let out = render_with_flags("size-zero", &["--size", "0x10"]);
    assert_fails(&out, &["invalid option", "image size must be", "got 0x10"]);
}

/// Guards a size that is not WxH.
#[test]
fn size_not_wxh() {
    let out = render_with_flags("size-abc", &["--size", "abc"]);
    assert_fails(&out, &["--size must look like 256x256", "got 'abc'"]);
}

// --- rms --------------------------------------------------------------------

/// Guards `precast rms` with a missing image: the path and the cause are named.
#[test]
fn rms_missing_file() {
    let dir = temp_dir("rms-missing");
    let a = dir.join("a.png");
    image::GrayImage::new(4, 4).save(&a).unwrap();
    let b = dir.join("missing.png");
    let out = precast([OsStr::new("rms"), a.as_os_str(), b.as_os_str()], false);
    assert_fails(&out, &[&s(&b), "No such file or directory"]);
}

/// Guards `precast rms` on images of different sizes: both sizes and both paths are named.
#[test]
fn rms_size_mismatch() {
    let dir = temp_dir("rms-size");
    let a = dir.join("a.png");
    let b = dir.join("b.png");
    image::GrayImage::new(8, 8).save(&a).unwrap();
    image::GrayImage::new(4, 6).save(&b).unwrap();
    let out = precast([OsStr::new("rms"), a.as_os_str(), b.as_os_str()], false);
    assert_fails(
        &out,
        &[
            "images differ in size",
            &format!("{} is 8x8", a.display()),
            &format!("{} is 4x6", b.display()),
        ],
    );
}

/// Guards against a panic when stdout is a pipe its reader has closed
/// (`precast rms a b | head -c0`): the process ends as Unix tools do (by
/// SIGPIPE), with nothing on stderr. Rust's runtime ignores SIGPIPE, so
/// without `main`'s reset the print panicked with "failed printing to
/// stdout".
#[test]
fn closed_stdout_is_not_a_panic() {
    use std::process::Stdio;
    let dir = temp_dir("closed-stdout");
    let a = dir.join("a.png");
    image::GrayImage::new(4, 4).save(&a).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_precast"))
        .args([OsStr::new("rms"), a.as_os_str(), a.as_os_str()])
        .env_remove("RUST_BACKTRACE")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("cannot run the precast binary");
    // Close the reading end before the child gets to print.
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        !stderr.contains("panicked") && stderr.trim().is_empty(),
        "status {:?}, stderr: {stderr}",
        out.status
    );
}
