//! Helpers of the CLI tests: scenes in temporary folders, runs of the
//! binary, and the check of a clean failure.
#![allow(dead_code)]

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

// Also loaded by files.rs: a test binary may include either helper or both.
#[allow(clippy::duplicate_mod)]
#[path = "temp.rs"]
mod temp;
pub use temp::TempDir;

/// A fresh, empty folder for one test, removed when the test passes.
pub fn temp_dir(test: &str) -> TempDir {
    TempDir::new(&format!("precast-cli-{}-{test}", std::process::id()))
}

/// Writes `contents` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, contents: impl AsRef<[u8]>) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, contents).unwrap();
    p
}

/// Runs the binary with `args`; `gpu` turns the validation layer on.
pub fn precast<I, S>(args: I, gpu: bool) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_precast"));
    cmd.args(args).env_remove("RUST_BACKTRACE");
    if gpu {
        cmd.env("PRECAST_VALIDATE", "1");
    } else {
        cmd.env_remove("PRECAST_VALIDATE");
    }
    cmd.output().expect("cannot run the precast binary")
}

/// Renders `scene` on the CPU with the `extra` flags (at 8x8 unless they set `--size`).
pub fn render_cpu(dir: &Path, scene: &Path, extra: &[&str]) -> Output {
    let out = dir.join("out.png");
    let mut args: Vec<&OsStr> = vec![
        "render".as_ref(),
        scene.as_os_str(),
        "-o".as_ref(),
        out.as_os_str(),
        "--backend".as_ref(),
        "cpu".as_ref(),
    ];
    if !extra.iter().any(|a| a.starts_with("--size")) {
        args.extend(["--size", "8x8"].map(OsStr::new));
    }
    args.extend(extra.iter().map(|s| OsStr::new(*s)));
    precast(args, false)
}

/// Asserts a clean failure: exit code 1 (not a signal, not clap's 2, not a
/// panic's 101), no panic text, and every one of `needles` on stderr.
pub fn assert_fails(out: &Output, needles: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    #[cfg(unix)]
    {
        use std::os::unix::process::ExitStatusExt;
        assert!(
            out.status.signal().is_none(),
            "killed by signal {:?}\nstderr:\n{stderr}",
            out.status.signal()
        );
    }
    assert_eq!(
        out.status.code(),
        Some(1),
        "expected exit code 1\nstdout:\n{stdout}\nstderr:\n{stderr}"
    );
    for bad in ["panicked", "RUST_BACKTRACE"] {
        assert!(!stderr.contains(bad), "stderr mentions {bad:?}:\n{stderr}");
    }
    for n in needles {
        assert!(stderr.contains(n), "stderr should contain {n:?}:\n{stderr}");
    }
}

/// A small constant volume whose camera block is `camera` (without the
/// `[camera]` header and without `height`, which `height` supplies).
pub fn scene_with_camera(camera: &str, height: &str) -> String {
    format!(
        r#"[volume]
kind = "constant"
dims = [4, 4, 4]
bits = 8
value = 100

[camera]
projection = "orthographic"
{camera}
{height}

[[iso]]
value = 50.5
opacity = 1.0
thickness = 1.0
"#
    )
}

pub const GOOD_CAMERA: &str =
    "eye = [0.0, -10.0, 0.0]\ntarget = [0.0, 0.0, 0.0]\nup = [0.0, 0.0, 1.0]";
pub const GOOD_HEIGHT: &str = "height = 10.0";

/// A valid scene (the baseline every malformed case departs from).
pub fn good_scene() -> String {
    scene_with_camera(GOOD_CAMERA, GOOD_HEIGHT)
}

/// Writes a camera-variant scene and renders it on the CPU.
pub fn render_camera(test: &str, camera: &str, height: &str) -> (PathBuf, Output) {
    let dir = temp_dir(test);
    let scene = write(&dir, "scene.toml", scene_with_camera(camera, height));
    let out = render_cpu(&dir, &scene, &[]);
    (scene, out)
}

/// Writes a raw scene plus a data file of `bytes` bytes (`None`: no file).
pub fn render_raw(
    test: &str,
    bytes: Option<usize>,
    dims: &str,
    spacing: &str,
) -> (PathBuf, Output) {
    let dir = temp_dir(test);
    let data = dir.join("volume.raw");
    if let Some(n) = bytes {
        std::fs::write(&data, vec![7u8; n]).unwrap();
    }
    let scene = write(&dir, "scene.toml", raw_scene(&data, dims, spacing));
    let out = render_cpu(&dir, &scene, &[]);
    (data, out)
}

/// Renders the good scene on the CPU with extra render flags.
pub fn render_with_flags(test: &str, flags: &[&str]) -> Output {
    let dir = temp_dir(test);
    let scene = write(&dir, "scene.toml", good_scene());
    render_cpu(&dir, &scene, flags)
}

pub fn s(p: &Path) -> String {
    p.display().to_string()
}

/// A scene with a u8 raw volume at `data` (absolute path).
pub fn raw_scene(data: &Path, dims: &str, spacing: &str) -> String {
    format!(
        r#"[volume]
kind = "raw"
path = "{}"
dims = {dims}
type = "u8"
spacing = {spacing}

[camera]
projection = "orthographic"
{GOOD_CAMERA}
{GOOD_HEIGHT}

[[iso]]
value = 50.5
opacity = 1.0
thickness = 1.0
"#,
        data.display()
    )
}
