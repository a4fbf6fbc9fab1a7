//! `precast batch` through the binary, on the GPU with validation: the
//! shards of a list and of an orbit partition the batch exactly and
//! reproduce the single-machine outputs byte for byte; bad shards, lists
//! and inputs are clear errors.

#[path = "common/cli.rs"]
mod cli_common;
use cli_common::*;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// Every file in `dir` with its bytes.
fn outputs(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .map(|rd| {
            rd.map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect()
        })
        .unwrap_or_default()
}

fn batch(input: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args: Vec<String> = vec![
        "batch".into(),
        s(input),
        "--out".into(),
        s(out),
        "--size".into(),
        "24".into(),
    ];
    args.extend(extra.iter().map(|a| a.to_string()));
    let o = precast(&args, true);
    assert!(
        o.status.success(),
        "{args:?}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Shards 0..N of `input` into one folder each; their union must equal the
/// unsharded batch and no file may come from two shards.
fn check_shards(input: &Path, n: u32, extra: &[&str], want_files: usize) {
    let dir = temp_dir(&format!("batch_{n}_{}", extra.len()));
    let whole_dir = dir.join("whole");
    batch(input, &whole_dir, extra);
    let whole = outputs(&whole_dir);
    assert_eq!(whole.len(), want_files, "{:?}", whole.keys());
    // The jobs render different images (a batch of copies would pass the
    // comparison below whichever shard rendered what).
    let distinct: std::collections::BTreeSet<&Vec<u8>> = whole.values().collect();
    assert!(
        distinct.len() >= 2,
        "all {} outputs are the same image",
        whole.len()
    );
    let mut union = BTreeMap::new();
    for i in 0..n {
        let d = dir.join(format!("shard{i}"));
        let mut args = extra.to_vec();
        let shard = format!("--shard={i}/{n}");
        args.push(&shard);
        let o = batch(input, &d, &args);
        let said = String::from_utf8_lossy(&o.stdout);
        for (name, bytes) in outputs(&d) {
            assert!(union.insert(name.clone(), bytes).is_none(), "{name} twice");
        }
        assert!(said.contains(&format!("shard {i}/{n}:")), "{said}");
    }
    assert_eq!(
        union.keys().collect::<Vec<_>>(),
        whole.keys().collect::<Vec<_>>()
    );
    for (name, bytes) in &whole {
        assert!(
            union[name] == *bytes,
            "{name} differs between the shard and the whole batch"
        );
    }
}

#[test]
fn list_shards_partition_and_reproduce_the_batch() {
    let dir = temp_dir("batch_list");
    let root = scenes();
    // The same scene twice gives two files; comments and blank lines are
    // skipped.
    let list = write(
        &dir,
        "list.txt",
        format!(
            "# shipped scenes\n{}\n\n{}  # the jaw\n{}\n{}\n",
            s(&root.join("marschner.toml")),
            s(&root.join("jaw.toml")),
            s(&root.join("marschner.toml")),
            s(&root.join("jaw.toml")),
        ),
    );
    check_shards(&list, 3, &["--method=rsc", "--step=0.5"], 4);
    let names: Vec<String> = outputs(&{
        let d = dir.join("names");
        batch(&list, &d, &["--method=rsc", "--step=1"]);
        d
    })
    .into_keys()
    .collect();
    assert_eq!(
        names,
        [
            "0000-marschner.png",
            "0001-jaw.png",
            "0002-marschner.png",
            "0003-jaw.png"
        ]
    );
}

#[test]
fn orbit_shards_partition_and_reproduce_the_batch() {
    // Adaptive: the frames of a shard share one attribute pass.
    check_shards(
        &scenes().join("marschner.toml"),
        2,
        &["--frames=5", "--orbit=90"],
        5,
    );
}

#[test]
fn bad_batches_are_clear_errors() {
    let dir = temp_dir("batch_bad");
    let root = scenes();
    let list = write(&dir, "list.txt", s(&root.join("jaw.toml")));
    let out = s(&dir.join("out"));
    let run = |args: &[&str]| {
        let mut v = vec!["batch"];
        v.extend_from_slice(args);
        precast(&v, false)
    };
    let l = s(&list);
    for (shard, needle) in [
        ("2/2", "0 <= i < N"),
        ("1/0", "0 <= i < N"),
        ("a/b", "'a/b'"),
    ] {
        let flag = format!("--shard={shard}");
        assert_fails(&run(&[&l, "--out", &out, &flag]), &["--shard", needle]);
    }
    let missing = write(&dir, "missing.txt", "# one\nno_such_scene.toml\n");
    assert_fails(
        &run(&[&s(&missing), "--out", &out]),
        &[
            "missing.txt",
            "line 2",
            "no_such_scene.toml",
            "does not exist",
        ],
    );
    let empty = write(&dir, "empty.txt", "# nothing\n\n");
    assert_fails(
        &run(&[&s(&empty), "--out", &out]),
        &["empty.txt", "names no scene"],
    );
    assert_fails(
        &run(&[&s(&dir.join("absent.txt")), "--out", &out]),
        &["absent.txt"],
    );
    let jaw = s(&root.join("jaw.toml"));
    assert_fails(&run(&[&jaw, "--out", &out]), &["jaw.toml", "--frames"]);
    assert_fails(
        &run(&[&l, "--out", &out, "--frames=3"]),
        &["--frames takes a scene"],
    );
    assert_fails(
        &run(&[&jaw, "--out", &out, "--frames=0"]),
        &["at least 1 frame"],
    );
}
