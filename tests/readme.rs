//! README.md as a user reads it: the commands of its "First five minutes"
//! walk run as written, its library example compiles and is the one shown,
//! and it stays a page for users (at most 250 lines, no commit hashes or
//! dates: measurements with their provenance live in docs/).

#[allow(clippy::duplicate_mod)]
#[path = "common/temp.rs"]
mod temp;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The most lines the README may have: a page a newcomer reads through,
/// with everything longer in docs/.
const MAX_LINES: usize = 250;

/// The one walk command that is not run: the viewer needs a display (and
/// waits for a user to close it). `tests/viewer.rs` runs the viewer under
/// an Xvfb server it starts.
const NEEDS_A_DISPLAY: &str = "precast view ";

/// The image size the walk's renders and batches are run at, appended to
/// each `precast render` and `precast batch` line that sets none. The walk
/// renders at the scenes' own 256x256, as a user would to see the pictures;
/// there its reference (R(SC) at step 0.01) alone takes about 40 s on two
/// llvmpipe cores. At 32x32 every command takes the same passes, pipelines
/// and files in about a second, and what this test checks (that the
/// commands as written parse, run and write their outputs) does not depend
/// on the size; the images' content is the other suites' concern.
const WALK_SIZE: &str = "32x32";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn readme() -> String {
    std::fs::read_to_string(repo().join("README.md")).expect("README.md")
}

/// The lines of the `## heading` section, up to the next `## ` heading.
fn section<'a>(text: &'a str, heading: &str) -> Vec<&'a str> {
    let title = format!("## {heading}");
    let mut lines = text.lines().skip_while(|l| l.trim_end() != title);
    assert!(lines.next().is_some(), "README.md has no {title:?} section");
    lines.take_while(|l| !l.starts_with("## ")).collect()
}

/// The bodies of the fenced blocks of `lines` whose info string is `info`.
fn fenced(lines: &[&str], info: &str) -> Vec<Vec<String>> {
    let mut blocks = Vec::new();
    let mut open: Option<(bool, Vec<String>)> = None;
    for line in lines {
        match (&mut open, line.strip_prefix("```")) {
            (None, Some(tag)) => open = Some((tag.trim() == info, Vec::new())),
            (Some(_), Some("")) => {
                let (wanted, body) = open.take().unwrap();
                if wanted {
                    blocks.push(body);
                }
            }
            (Some((_, body)), _) => body.push(line.to_string()),
            (None, None) => {}
        }
    }
    assert!(open.is_none(), "a fenced block in README.md is not closed");
    blocks
}

/// The shell commands of a block: one per line, blank lines and `#`
/// comments left out, a here-document (`<<'EOF'` ... `EOF`) kept with the
/// line that opens it.
fn commands(block: &[String]) -> Vec<String> {
    let mut out = Vec::new();
    let mut lines = block.iter();
    while let Some(line) = lines.next() {
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let mut cmd = t.to_string();
        if let Some((_, rest)) = t.split_once("<<") {
            let delimiter = rest.trim().trim_matches(|c| c == '\'' || c == '"');
            assert!(
                !delimiter.is_empty(),
                "a here-document without a delimiter: {t}"
            );
            loop {
                let body = lines
                    .next()
                    .unwrap_or_else(|| panic!("here-document {delimiter} is not closed"));
                cmd.push('\n');
                cmd.push_str(body);
                if body.trim() == delimiter {
                    break;
                }
            }
        }
        out.push(cmd);
    }
    out
}

/// What a walk command is run as: at [`WALK_SIZE`] if it renders.
fn as_run(cmd: &str) -> String {
    let renders = cmd.starts_with("precast render ") || cmd.starts_with("precast batch ");
    if renders && !cmd.contains("--size") {
        format!("{cmd} --size {WALK_SIZE}")
    } else {
        cmd.to_string()
    }
}

/// The files and folders a command names as its outputs (`-o`, `--out`).
fn outputs(cmd: &str) -> Vec<&str> {
    let words: Vec<&str> = cmd.split_whitespace().collect();
    words
        .windows(2)
        .filter(|w| w[0] == "-o" || w[0] == "--out")
        .map(|w| w[1].trim_end_matches('/'))
        .collect()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// The walk's commands, each in a shell in a fresh folder holding a copy
/// of `scenes/` (the walk is typed in the checkout; the copy keeps its
/// outputs out of it), with the built binary first on PATH as `precast`
/// and the validation layer on. A command that exits non-zero, or does not
/// write what it names with `-o` / `--out`, fails the test. The "your own
/// data" step works on files the walk itself converts from a shipped
/// volume, so it runs as written.
#[test]
fn first_five_minutes_runs_as_written() {
    let text = readme();
    let blocks = fenced(&section(&text, "First five minutes"), "sh");
    assert_eq!(blocks.len(), 1, "the walk is one ```sh block");
    let walk = commands(&blocks[0]);

    let dir = temp::TempDir::new(&format!("precast-readme-{}", std::process::id()));
    copy_dir(&repo().join("scenes"), &dir.join("scenes"));
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_precast"));
    let mut path = vec![bin.parent().unwrap().to_path_buf()];
    path.extend(std::env::split_paths(
        &std::env::var_os("PATH").unwrap_or_default(),
    ));
    let path = std::env::join_paths(path).unwrap();

    let mut skipped = Vec::new();
    let mut ran = 0;
    for cmd in &walk {
        if cmd.starts_with(NEEDS_A_DISPLAY) {
            skipped.push(cmd.clone());
            continue;
        }
        let line = as_run(cmd);
        let out = Command::new("sh")
            .arg("-c")
            .arg(&line)
            .current_dir(&*dir)
            .env("PATH", &path)
            .env("PRECAST_VALIDATE", "1")
            .env_remove("RUST_BACKTRACE")
            .output()
            .expect("cannot run sh");
        assert!(
            out.status.success(),
            "README command failed ({}):\n{line}\nstdout:\n{}\nstderr:\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        for o in outputs(cmd) {
            let p = dir.join(o);
            let written = if p.is_dir() {
                std::fs::read_dir(&p).unwrap().next().is_some()
            } else {
                p.metadata().map(|m| m.len() > 0).unwrap_or(false)
            };
            assert!(written, "{line}\ndid not write {o}");
        }
        ran += 1;
    }
    assert_eq!(
        skipped,
        ["precast view scenes/jaw.toml"],
        "only the viewer is skipped"
    );
    // render, per-pixel render, reference, rms, 2 converts, inspect, the
    // scene file, its render, the list, 2 batches: a walk that lost a step
    // (a block split in two, say) shows here.
    assert!(ran >= 12, "only {ran} walk commands ran: {walk:#?}");
}

/// Whether a word is a commit hash as a README would quote one: 7 to 40
/// lowercase hex digits with at least one letter and one digit. A word of
/// the letters a-f alone is English; one of digits alone is a number, and
/// a hash of digits only (one in 27 at 7 digits) is the one this cannot
/// tell.
fn is_commit_hash(word: &str) -> bool {
    (7..=40).contains(&word.len())
        && word
            .chars()
            .all(|c| c.is_ascii_digit() || ('a'..='f').contains(&c))
        && word.chars().any(|c| c.is_ascii_digit())
        && word.chars().any(|c| c.is_ascii_alphabetic())
}

/// Whether a word is a date, YYYY-MM-DD.
fn is_date(word: &str) -> bool {
    let parts: Vec<&str> = word.split('-').collect();
    parts.len() == 3
        && [4, 2, 2] == [parts[0].len(), parts[1].len(), parts[2].len()]
        && parts.iter().all(|p| p.chars().all(|c| c.is_ascii_digit()))
}

#[test]
fn readme_is_a_page_for_users() {
    let text = readme();
    let lines = text.lines().count();
    assert!(
        lines <= MAX_LINES,
        "README.md has {lines} lines, at most {MAX_LINES}"
    );
    for (n, line) in text.lines().enumerate() {
        for word in line.split(|c: char| !c.is_ascii_alphanumeric()) {
            assert!(
                !is_commit_hash(word),
                "README.md:{}: {word:?} looks like a commit hash (provenance goes to docs/)",
                n + 1
            );
        }
        for word in line.split(|c: char| !c.is_ascii_alphanumeric() && c != '-') {
            assert!(
                !is_date(word),
                "README.md:{}: {word:?} is a date (provenance goes to docs/)",
                n + 1
            );
        }
    }
}

#[test]
fn the_word_scans_tell_hashes_and_dates() {
    // Made from hex constants, so that the test holds no hash-like word.
    let short = format!("{:x}", 0x0a1b_2c3d_u32);
    let long = format!("{:040x}", 0x9e3f_07c1_d2a4_b658_0123_4567_89ab_cdef_u128);
    for hash in [short.as_str(), &long] {
        assert!(is_commit_hash(hash), "{hash}");
    }
    let english = format!("{:x}ed", 0x000d_efac_u32);
    for word in [
        english.as_str(),
        "1048576",
        "abc12",
        "0x1f2e3d4",
        "R8G8B8A8",
        "A1B2C3D4",
    ] {
        assert!(!is_commit_hash(word), "{word}");
    }
    assert!(is_date("1999-12-31"));
    assert!(!is_date("0-255") && !is_date("1.35-1.90") && !is_date("64x64x93"));
}

/// The README's library example as the crate compiles it: README.md is no
/// doctest (src/lib.rs does not include it), so the example lives here too,
/// between the two marker comments, and `library_example_is_the_readmes`
/// holds the README's copy to it. Compiled, not run: it writes
/// marschner.png into the working directory, which for tests is the
/// checkout. Not formatted by rustfmt, which would lay it out otherwise
/// than the README shows it.
#[allow(dead_code)]
#[rustfmt::skip]
fn library_example() -> Result<(), precast::error::Error> {
    // README "As a library": from here
    use precast::{params::Method, render::{Backend, Renderer}, scene::Scene};

    let scene = Scene::load("scenes/marschner.toml".as_ref())?;
    let mut opts = scene.render.clone();
    opts.method = Method::Adaptive;
    opts.pixel_error = Some(1.0);
    let mut renderer = Renderer::new(&scene, Backend::Gpu, None)?;
    let out = renderer.render(&scene.camera, &opts)?; // camera moves reuse the attributes
    out.image.save_png("marschner.png".as_ref())?;
    println!("{} samples, bound at most {:?}", out.stats.samples, out.stats.error_bound_max);
    // README "As a library": to here
    Ok(())
}

#[test]
fn library_example_is_the_readmes() {
    let text = readme();
    let blocks = fenced(&section(&text, "As a library"), "rust,no_run");
    assert_eq!(
        blocks.len(),
        1,
        "the library example is one ```rust,no_run block"
    );
    // rustdoc's hidden lines ("# ...") are the doctest's scaffolding.
    let shown: Vec<&str> = blocks[0]
        .iter()
        .map(String::as_str)
        .filter(|l| !l.starts_with("# "))
        .collect();
    let this = include_str!("readme.rs");
    let compiled: Vec<&str> = this
        .lines()
        .skip_while(|l| l.trim() != "// README \"As a library\": from here")
        .skip(1)
        .take_while(|l| l.trim() != "// README \"As a library\": to here")
        .map(|l| l.strip_prefix("    ").unwrap_or(l))
        .collect();
    assert!(
        !compiled.is_empty(),
        "the markers of library_example are missing"
    );
    assert_eq!(
        shown, compiled,
        "README.md's library example differs from library_example"
    );
}
