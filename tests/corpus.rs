//! The malformed-input corpus (tests/corpus/cases, made by
//! tests/corpus/make_corpus.py): every case, through the CLI (`precast
//! inspect` for volume files and DICOM folders, `precast render` for
//! scenes), must exit with status 1 and print one error naming the case and
//! the problem (the text listed for it in EXPECTED.tsv), never panic. Every
//! case must be listed, so a new file without an expectation fails too.

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

#[test]
fn every_malformed_input_is_a_clear_error() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let manifest = std::fs::read_to_string(root.join("EXPECTED.tsv")).unwrap();
    let cases: Vec<(&str, &str)> = manifest
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
        .map(|l| {
            l.split_once('\t')
                .expect("EXPECTED.tsv lines are NAME<TAB>TEXT")
        })
        .collect();
    assert!(cases.len() >= 30, "the corpus must hold at least 30 cases");
    let on_disk: BTreeSet<String> = std::fs::read_dir(root.join("cases"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    let listed: BTreeSet<String> = cases.iter().map(|(n, _)| n.to_string()).collect();
    assert_eq!(
        on_disk, listed,
        "tests/corpus/cases and EXPECTED.tsv disagree"
    );

    let out = std::env::temp_dir().join(format!("precast-corpus-{}.png", std::process::id()));
    let mut failures = Vec::new();
    for (name, needle) in &cases {
        let path = root.join("cases").join(name);
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_precast"));
        if name.ends_with(".toml") {
            cmd.args(["render", "--backend", "cpu", "--size", "8x8", "-o"])
                .arg(&out)
                .arg(&path);
        } else {
            cmd.arg("inspect").arg(&path);
        }
        let res = cmd.output().unwrap();
        let err = String::from_utf8_lossy(&res.stderr);
        let ok = res.status.code() == Some(1)
            && err.starts_with("error: ")
            && err.contains(name)
            && err.contains(needle)
            && !err.contains("panicked");
        if !ok {
            failures.push(format!(
                "{name}: status {:?}, expected the error to name the case and contain {needle:?}:\n{err}",
                res.status.code()
            ));
        }
    }
    assert!(!out.exists(), "no case may produce an image");
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
