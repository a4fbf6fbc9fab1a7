//! The repository is self-contained: no scene, test input or script points
//! outside the crate. `.ci/run` proves it for the whole suite by testing a
//! clone with nothing beside it; this test names the offending file when a
//! scene's volume path or a source line reaches out, on any checkout.

use std::path::{Component, Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `dir`, skipping build output and VCS metadata.
fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        let name = e.file_name();
        if p.is_dir() {
            if name != "target" && name != ".git" {
                files(&p, out);
            }
        } else {
            out.push(p);
        }
    }
}

/// `base/rel` with `.` and `..` resolved lexically (the target need not
/// exist); `None` if it climbs above the filesystem root.
fn normalise(base: &Path, rel: &Path) -> Option<PathBuf> {
    let mut out = PathBuf::new();
    for c in base.join(rel).components() {
        match c {
            Component::ParentDir => {
                if !out.pop() {
                    return None;
                }
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    Some(out)
}

#[test]
fn normalise_sees_an_escape() {
    // The check below relies on this: a path that leaves the crate is seen.
    let r = root();
    let inside = normalise(&r.join("scenes"), Path::new("data/x.mhd")).unwrap();
    assert!(inside.starts_with(&r));
    let outside = normalise(&r.join("scenes"), Path::new("../../shared/data/x.mhd")).unwrap();
    assert!(!outside.starts_with(&r), "{}", outside.display());
}

#[test]
fn scene_volume_paths_stay_inside_the_crate() {
    let r = root();
    let mut all = Vec::new();
    files(&r, &mut all);
    let mut scenes = 0;
    for f in all
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
    {
        let Ok(text) = std::fs::read_to_string(f) else {
            continue;
        };
        let Ok(doc) = text.parse::<toml::Table>() else {
            continue; // the corpus holds scenes that do not parse, on purpose
        };
        let Some(path) = doc
            .get("volume")
            .and_then(|v| v.get("path"))
            .and_then(|p| p.as_str())
        else {
            continue;
        };
        scenes += 1;
        let dir = f.parent().expect("a file has a folder");
        let target = normalise(dir, Path::new(path));
        assert!(
            Path::new(path).is_relative() && target.as_ref().is_some_and(|t| t.starts_with(&r)),
            "{} reads its volume from {path}, outside the repository",
            f.display()
        );
    }
    // The shipped scenes and the corpus's file scenes were all seen.
    assert!(scenes >= 8, "only {scenes} scenes with a volume path found");
}

#[test]
fn no_source_reaches_beside_the_checkout() {
    let r = root();
    let mut all = Vec::new();
    for d in [
        "src", "tests", "scripts", ".ci", "fuzz", "scenes", "shaders",
    ] {
        files(&r.join(d), &mut all);
    }
    all.push(r.join("build.rs"));
    all.push(r.join("Cargo.toml"));
    // Built from parts so this file does not match itself.
    let needles = [format!("../{}", "shared"), format!("{}/data", "shared")];
    let this = r.join("tests/hermetic.rs");
    for f in all.iter().filter(|f| **f != this) {
        let Ok(text) = std::fs::read_to_string(f) else {
            continue; // binary data
        };
        for (n, line) in text.lines().enumerate() {
            for needle in &needles {
                assert!(
                    !line.contains(needle.as_str()),
                    "{}:{}: refers to {needle}, outside the repository: {line}",
                    f.display(),
                    n + 1
                );
            }
        }
    }
}
