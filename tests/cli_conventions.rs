//! The command line's shared conventions through the binary: exit codes
//! (2 for a command line clap refuses, 1 for bad input, with one `error:`
//! line), `-o`/`--out` on the commands that write files, `--size WxH`,
//! the orbit default that `batch` shares with `view`, `rms --min-share`,
//! and `--quiet` with progress bars that never reach a pipe. CPU renders
//! of tiny scenes, but for one `bench --pixel` run on the device.

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

use std::path::{Path, PathBuf};

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn succeeds(out: &std::process::Output) {
    assert!(
        out.status.success(),
        "status {:?}\nstderr:\n{}",
        out.status,
        stderr(out)
    );
}

/// An 8^3 volume bright in its three lowest x planes only: its image
/// changes under a turn about the camera's up axis (z), unlike a symmetric
/// volume, so frames of an orbit are told apart.
fn lopsided_scene(dir: &Path) -> PathBuf {
    let mut v = vec![0u8; 512];
    for z in 0..8 {
        for y in 0..8 {
            for x in 0..3 {
                v[(z * 8 + y) * 8 + x] = 200;
            }
        }
    }
    let data = write(dir, "lopsided.raw", v);
    write(
        dir,
        "lopsided.toml",
        raw_scene(&data, "[8, 8, 8]", "[1.0, 1.0, 1.0]"),
    )
}

// --- exit codes -------------------------------------------------------------

/// A command line clap refuses is a usage error: exit 2 and clap's
/// message pointing to `--help`, with the usage line where the shape of
/// the line is wrong (an unknown flag or command, a missing argument); a
/// value of the wrong type is refused the same way.
#[test]
fn usage_errors_exit_2() {
    for (args, usage) in [
        (
            &["render", "x.toml", "-o", "x.png", "--no-such-flag"][..],
            true,
        ),
        (&["rms", "a.png"][..], true),
        (&["no-such-command"][..], true),
        (&["batch", "list.txt", "--frames", "many"][..], false),
    ] {
        let out = precast(args, false);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.starts_with("error: "), "{args:?}: {err}");
        assert!(err.contains("try '--help'"), "{args:?}: {err}");
        if usage {
            assert!(err.contains("Usage: precast"), "{args:?}: {err}");
        }
    }
}

/// Bad input (here a scene file that does not exist) exits 1 with exactly
/// one line on stderr, the `error:` line naming the file.
#[test]
fn bad_input_exits_1_with_one_error_line() {
    let dir = temp_dir("conv-missing");
    let scene = dir.join("absent.toml");
    let out = render_cpu(&dir, &scene, &[]);
    assert_fails(&out, &[&s(&scene)]);
    let err = stderr(&out);
    let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{err}");
    assert!(lines[0].starts_with("error: "), "{err}");
}

// --- -o / --out ---------------------------------------------------------------

/// `-o` and `--out` are one option wherever files are written: the same
/// outputs under either spelling (render, attributes, batch).
#[test]
fn out_has_both_spellings() {
    let dir = temp_dir("conv-out");
    let scene = lopsided_scene(&dir);
    let list = write(&dir, "list.txt", s(&scene));
    // `cmd INPUT FLAG OUT` on the CPU, with `extra`.
    let run = |cmd: &str, input: &Path, flag: &str, out: &Path, extra: &[&str]| {
        let mut args = vec![cmd.to_string(), s(input), flag.into(), s(out)];
        args.extend(
            ["--backend", "cpu"]
                .iter()
                .chain(extra)
                .map(|a| a.to_string()),
        );
        succeeds(&precast(&args, false));
    };
    for flag in ["-o", "--out"] {
        let png = dir.join(format!("render{flag}.png"));
        run("render", &scene, flag, &png, &["--size", "8"]);
        assert!(png.is_file(), "render {flag}");

        let slices = dir.join(format!("attr{flag}"));
        run("attributes", &scene, flag, &slices, &[]);
        assert!(slices.join("rmf_z4.png").is_file(), "attributes {flag}");

        let jobs = dir.join(format!("batch{flag}"));
        run("batch", &list, flag, &jobs, &["--size", "8x6"]);
        let written: Vec<_> = std::fs::read_dir(&jobs).unwrap().collect();
        assert_eq!(written.len(), 1, "batch {flag}");
    }
    assert_eq!(
        std::fs::read(dir.join("render-o.png")).unwrap(),
        std::fs::read(dir.join("render--out.png")).unwrap()
    );
}

// --- --size -------------------------------------------------------------------

/// `--size` reads WxH and N (NxN) in every command that takes a size; the
/// image has the size asked for.
#[test]
fn size_is_wxh_or_n() {
    let dir = temp_dir("conv-size");
    let scene = lopsided_scene(&dir);
    for (size, want) in [("12x7", (12, 7)), ("9", (9, 9))] {
        let out = render_cpu(&dir, &scene, &["--size", size]);
        succeeds(&out);
        let img = image::open(dir.join("out.png")).unwrap();
        assert_eq!((img.width(), img.height()), want, "--size {size}");
    }
}

/// `bench --pixel --size` takes WxH as well as N, with each side at least
/// 8; both refusals come before any device is opened.
#[test]
fn bench_size_is_checked_as_wxh() {
    for (size, needle) in [
        ("16x4", "at least 8 on each side, got 16x4"),
        ("4", "at least 8 on each side, got 4"),
        ("abc", "--size must look like 256x256"),
    ] {
        let out = precast(["bench", "--pixel", "--size", size], false);
        assert_fails(&out, &["--size", needle]);
    }
}

/// `bench --pixel --size WxH` renders its rows at W x H: a row's `size` is
/// the width and `height` is written beside it (a square row, as in
/// tests/bench.rs, has `size` alone). One small scene on the device.
#[test]
fn bench_pixel_rows_take_wxh() {
    let dir = temp_dir("conv-bench-wxh");
    let scene = dir.join("small.toml");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/scenes/marschner.toml"),
        &scene,
    )
    .unwrap();
    let out = precast(
        [
            "bench",
            "--pixel",
            "--quick",
            "--json",
            "--size",
            "16x8",
            "--scene",
            &s(&scene),
        ],
        true,
    );
    succeeds(&out);
    let rep: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(rep["validation_errors"], 0);
    let rows = rep["pixel"].as_array().expect("pixel rows");
    assert_eq!(rows.len(), 1, "{rows:?}");
    assert_eq!(rows[0]["size"], 16);
    assert_eq!(rows[0]["height"], 8);
}

// --- orbit ----------------------------------------------------------------------

/// `batch --frames K` without `--orbit` turns a full 360 degrees over the
/// frames (the default `view --orbit` shares): byte for byte the frames of
/// `--orbit 360`, and not those of a still camera (frame 0, the scene's
/// camera, is the same in all three).
#[test]
fn batch_orbit_defaults_to_a_full_turn() {
    let dir = temp_dir("conv-orbit");
    let scene = lopsided_scene(&dir);
    let frames = |name: &str, extra: &[&str]| -> Vec<Vec<u8>> {
        let out_dir = dir.join(name);
        let mut args = vec![
            "batch".to_string(),
            s(&scene),
            "-o".into(),
            s(&out_dir),
            "--frames".into(),
            "4".into(),
            "--backend".into(),
            "cpu".into(),
            "--size".into(),
            "12".into(),
        ];
        args.extend(extra.iter().map(|a| a.to_string()));
        succeeds(&precast(&args, false));
        (0..4)
            .map(|k| std::fs::read(out_dir.join(format!("lopsided-{k:04}.png"))).unwrap())
            .collect()
    };
    let default = frames("default", &[]);
    let full = frames("full", &["--orbit", "360"]);
    let still = frames("still", &["--orbit", "0"]);
    assert_eq!(default, full, "the default orbit is 360 degrees");
    assert_eq!(default[0], still[0], "frame 0 is the scene's camera");
    assert_ne!(default[1], still[1], "frame 1 is turned 90 degrees");
}

// --- rms --min-share --------------------------------------------------------------

/// Two 10-pixel gray PNGs that differ by 5 gray levels on 2 pixels: 80 %
/// of pixels are within 1.
fn rms_pair(dir: &Path) -> (String, String) {
    let a = image::GrayImage::from_raw(10, 1, vec![100; 10]).unwrap();
    let mut px = vec![100u8; 10];
    px[3] = 105;
    px[7] = 95;
    let b = image::GrayImage::from_raw(10, 1, px).unwrap();
    let (pa, pb) = (dir.join("a.png"), dir.join("b.png"));
    a.save(&pa).unwrap();
    b.save(&pb).unwrap();
    (s(&pa), s(&pb))
}

/// `--min-share P` passes at or below the share within E (P in percent,
/// with or without '%'), and fails with exit 1 above it, after the usual
/// report on stdout.
#[test]
fn min_share_passes_and_fails() {
    let dir = temp_dir("conv-share");
    let (a, b) = rms_pair(&dir);
    for p in ["80", "79.9", "80%", "0"] {
        let out = precast(["rms", &a, &b, "--within", "1", "--min-share", p], false);
        succeeds(&out);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("within 1: 80.0000% of pixels"), "{p}: {text}");
    }
    for p in ["80.1", "100"] {
        let out = precast(["rms", &a, &b, "--within", "1", "--min-share", p], false);
        assert_fails(&out, &["80.0000% of pixels are within 1", "--min-share"]);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains("within 1: 80.0000% of pixels"), "{p}: {text}");
    }
    // Every pixel within 5: 100 % meets 100.
    let out = precast(
        ["rms", &a, &b, "--within", "5", "--min-share", "100"],
        false,
    );
    succeeds(&out);
}

/// `--min-share` out of 0..=100 or not a number is bad input (exit 1,
/// naming the flag and the range); without `--within` it is a usage error
/// (exit 2: there is no share to check).
#[test]
fn min_share_is_validated() {
    let dir = temp_dir("conv-share-bad");
    let (a, b) = rms_pair(&dir);
    for p in ["101", "-1", "abc", "nan", "0.5.1"] {
        let out = precast(["rms", &a, &b, "--within", "1", "--min-share", p], false);
        assert_fails(&out, &["--min-share", "0 to 100", p]);
    }
    let out = precast(["rms", &a, &b, "--min-share", "50"], false);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("--within"), "{err}");
}

// --- --quiet and progress -----------------------------------------------------------

/// `--quiet` is global (before or after the command) and changes nothing
/// on stdout; a batch whose stderr is a pipe prints no progress bar there
/// with or without it (indicatif hides a bar off a terminal).
#[test]
fn quiet_and_progress_leave_stdout_alone() {
    let dir = temp_dir("conv-quiet");
    let scene = lopsided_scene(&dir);
    let list = write(&dir, "list.txt", format!("{}\n{}\n", s(&scene), s(&scene)));
    let run = |flags: &[&str]| {
        let mut args: Vec<String> = flags.iter().map(|f| f.to_string()).collect();
        args.extend(
            [
                "batch",
                &s(&list),
                "-o",
                &s(&dir.join("out")),
                "--backend",
                "cpu",
                "--size",
                "8",
            ]
            .map(String::from),
        );
        let out = precast(&args, false);
        succeeds(&out);
        out
    };
    let plain = run(&[]);
    assert!(
        stderr(&plain).is_empty(),
        "no bar off a terminal: {}",
        stderr(&plain)
    );
    let text = String::from_utf8_lossy(&plain.stdout).into_owned();
    assert_eq!(text.lines().filter(|l| l.starts_with("job ")).count(), 2);
    assert!(text.contains("shard 0/1: 2 of 2 jobs"), "{text}");
    // The same lines, but for the wall times each job reports.
    let shape = |o: &std::process::Output| -> Vec<String> {
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .map(|l| l.split(" (").next().unwrap_or(l).to_string())
            .collect()
    };
    for q in [&["--quiet"][..], &["-q"][..]] {
        let out = run(q);
        assert!(stderr(&out).is_empty(), "{q:?}: {}", stderr(&out));
        assert_eq!(shape(&out), shape(&plain), "{q:?}");
    }
    let (a, b) = rms_pair(&dir);
    let loud = precast(["rms", &a, &b], false);
    let quiet = precast(["rms", &a, &b, "--quiet"], false);
    succeeds(&quiet);
    assert_eq!(quiet.stdout, loud.stdout);
}

// --- help -----------------------------------------------------------------------------

/// `precast help SUB` and `SUB --help` print the command's help, exit 0;
/// the output option reads `-o, --out` in each command that writes files.
#[test]
fn help_prints_for_every_command() {
    for sub in [
        "render",
        "rms",
        "info",
        "attributes",
        "experiment",
        "inspect",
        "convert",
        "view",
        "bench",
        "batch",
        "composite",
    ] {
        let out = precast(["help", sub], false);
        succeeds(&out);
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(text.contains(&format!("Usage: precast {sub}")), "{text}");
        assert!(text.contains("-q, --quiet"), "{sub}: {text}");
        if ["render", "composite", "batch", "attributes", "experiment"].contains(&sub) {
            assert!(text.contains("-o, --out <"), "{sub}: {text}");
        }
        let again = precast([sub, "--help"], false);
        assert_eq!(again.stdout, out.stdout, "{sub}");
    }
}
