//! Bricked rendering across processes: `render --brick i/N -o part.exr`
//! parts composited by `precast composite` equal the single render (with
//! no early termination, which a part cannot do) within 1/256 gray level at
//! every pixel (16-bit output), for every method, orthographic and
//! perspective; parts that do not belong together are clear errors.

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

use std::path::{Path, PathBuf};

fn scene(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenes")
        .join(name)
}

fn ok(args: &[String]) -> String {
    let o = precast(args, true);
    assert!(
        o.status.success(),
        "{args:?}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn args(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

/// 16-bit gray pixels of a PNG.
fn pixels16(p: &Path) -> Vec<u16> {
    image::open(p).unwrap().to_luma16().into_raw()
}

fn parts(dir: &Path, sc: &Path, n: u32, flags: &[&str]) -> Vec<String> {
    (0..n)
        .map(|i| {
            let out = s(&dir.join(format!("part{i}.exr")));
            let mut a = args(&["render", &s(sc), "-o", &out, &format!("--brick={i}/{n}")]);
            a.extend(args(flags));
            ok(&a);
            out
        })
        .collect()
}

#[test]
fn composited_parts_equal_the_single_render() {
    for (name, size) in [("jaw.toml", "40x32"), ("head_ct.toml", "32")] {
        for method in ["rsc", "scr", "adaptive"] {
            let dir = temp_dir(&format!("bricks_{name}_{method}"));
            let sc = scene(name);
            let flags = ["--size", size, "--method", method, "--step", "0.5"];
            let list = parts(&dir, &sc, 4, &flags);
            let whole = dir.join("whole.png");
            let mut a = args(&["render", &s(&sc), "-o", &s(&whole), "--no-ert", "--png16"]);
            a.extend(args(&flags));
            ok(&a);
            // Any order of the parts composites the same.
            let mut shuffled = list.clone();
            shuffled.reverse();
            shuffled.swap(0, 2);
            for (k, order) in [list, shuffled].iter().enumerate() {
                let out = dir.join(format!("composite{k}.png"));
                let mut a = args(&["composite"]);
                a.extend(order.iter().cloned());
                a.extend(args(&["-o", &s(&out), "--png16"]));
                ok(&a);
                let (c, w) = (pixels16(&out), pixels16(&whole));
                let worst = c.iter().zip(&w).map(|(a, b)| a.abs_diff(*b)).max().unwrap();
                // One 16-bit step is 1/256 gray level.
                assert!(worst <= 1, "{name} {method}: worst {worst}/256 gray level");
                assert!(
                    w.iter().any(|&v| v > 256 * 20),
                    "{name} {method}: the render shows something"
                );
            }
        }
    }
}

#[test]
fn bad_parts_and_bricks_are_clear_errors() {
    let dir = temp_dir("bricks_bad");
    let jaw = scene("jaw.toml");
    let run = |a: &[String]| precast(a, false);
    let out = s(&dir.join("p.exr"));
    assert_fails(
        &run(&args(&["render", &s(&jaw), "-o", &out, "--brick=4/4"])),
        &["--brick", "0 <= i < N"],
    );
    assert_fails(
        &run(&args(&[
            "render",
            &s(&jaw),
            "-o",
            &s(&dir.join("p.png")),
            "--brick=0/2",
        ])),
        &["--brick", "PART.exr"],
    );
    assert_fails(
        &run(&args(&[
            "render",
            &s(&jaw),
            "-o",
            &out,
            "--brick=0/2",
            "--pixel-error",
            "1",
        ])),
        &["per-pixel mode cannot render a brick part"],
    );
    assert_fails(
        &run(&args(&["render", &s(&jaw), "-o", &out, "--brick=0/65"])),
        &["65 parts", "at most 64"],
    );
    // Two parts of one render, and parts of others.
    std::fs::create_dir_all(dir.join("a")).unwrap();
    let a = parts(&dir.join("a"), &jaw, 2, &["--size", "16"]);
    std::fs::create_dir_all(dir.join("b")).unwrap();
    let b = parts(&dir.join("b"), &jaw, 2, &["--size", "24"]);
    std::fs::create_dir_all(dir.join("c")).unwrap();
    let c = parts(
        &dir.join("c"),
        &scene("marschner.toml"),
        2,
        &["--size", "16"],
    );
    let comp = |list: &[&String]| {
        let mut v = args(&["composite"]);
        v.extend(list.iter().map(|s| s.to_string()));
        v.extend(args(&["-o", &s(&dir.join("c.png"))]));
        run(&v)
    };
    assert_fails(&comp(&[&a[0]]), &["part 1 of 2 is given 0 times"]);
    assert_fails(&comp(&[&a[0], &a[0]]), &["part 0 of 2 is given 2 times"]);
    assert_fails(&comp(&[&a[0], &b[1]]), &["does not belong", "16x16"]);
    assert_fails(&comp(&[&a[0], &c[1]]), &["does not belong", "of render"]);
    // An EXR that is not a part, and a file that is not an EXR.
    let plain = s(&dir.join("plain.exr"));
    ok(&args(&["render", &s(&jaw), "-o", &plain, "--size", "16"]));
    assert_fails(&comp(&[&a[0], &plain]), &["plain.exr", "not a part"]);
    let png = write(&dir, "x.exr", "not an exr");
    assert_fails(
        &comp(&[&a[0], &s(&png)]),
        &["x.exr", "not a readable OpenEXR"],
    );
}
