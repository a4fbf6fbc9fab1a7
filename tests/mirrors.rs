//! The GLSL mirrors of the Rust model cannot drift out of sight: every
//! `// mirrors: PATH` tag in `shaders/` names a Rust item that exists, a
//! tag on a GLSL function or struct names an item of the same name unless
//! it says, in parentheses, which part it mirrors, there is one tag syntax,
//! and every public model function of the modules the shaders mirror has a
//! tagged partner or says it is CPU only.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every `.comp` and `.glsl` file under `shaders/`, with its text.
fn shader_files() -> Vec<(PathBuf, String)> {
    let mut out = Vec::new();
    for dir in ["shaders", "shaders/include"] {
        let mut entries: Vec<_> = std::fs::read_dir(root().join(dir))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "comp" || e == "glsl"))
            .collect();
        entries.sort();
        for p in entries {
            let text = std::fs::read_to_string(&p).unwrap();
            out.push((p, text));
        }
    }
    out
}

/// One tag: where, the Rust path, whether a parenthesised qualifier
/// follows, and the GLSL function or struct it is on (if any).
#[derive(Debug)]
struct Tag {
    at: String,
    path: String,
    qualified: bool,
    on: Option<String>,
}

fn is_ident(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The name defined by a GLSL line (`TYPE NAME(`, `struct NAME`, `const
/// TYPE NAME`), if it defines one.
fn glsl_definition(line: &str) -> Option<String> {
    let line = line.trim();
    if let Some(rest) = line.strip_prefix("struct ") {
        return Some(rest.chars().take_while(|&c| is_ident(c)).collect());
    }
    let head = line.split('(').next()?;
    if !line.contains('(') && !line.starts_with("const ") {
        return None;
    }
    let head = if line.starts_with("const ") {
        line.split(['=', '[']).next()?
    } else {
        head
    };
    let words: Vec<&str> = head.split_whitespace().collect();
    if words.len() < 2 || words.iter().any(|w| !w.chars().all(is_ident)) {
        return None;
    }
    let keywords = ["if", "for", "while", "return", "else", "switch"];
    if keywords.contains(&words[0]) {
        return None;
    }
    words.last().map(|w| w.to_string())
}

/// Every tag in the shaders.
fn tags() -> Vec<Tag> {
    let mut out = Vec::new();
    for (path, text) in shader_files() {
        let lines: Vec<&str> = text.lines().collect();
        for (n, line) in lines.iter().enumerate() {
            let Some(i) = line.find("mirrors:") else {
                continue;
            };
            let rest = line[i + "mirrors:".len()..].trim_start();
            let item: String = rest
                .chars()
                .take_while(|&c| is_ident(c) || c == ':')
                .collect();
            let after = rest[item.len()..].trim_start();
            // The definition the tag is on: the first line after the tag's
            // comment block.
            let on = lines[n + 1..]
                .iter()
                .find(|l| !l.trim_start().starts_with("//"))
                .and_then(|l| glsl_definition(l));
            out.push(Tag {
                at: format!(
                    "{}:{}",
                    path.strip_prefix(root()).unwrap_or(&path).display(),
                    n + 1
                ),
                path: item,
                qualified: after.starts_with('('),
                on,
            });
        }
    }
    out
}

/// The Rust source file of module path `segments` under `src/`, if it is one.
fn module_file(segments: &[&str]) -> Option<PathBuf> {
    let base = root().join("src").join(segments.join("/"));
    [base.with_extension("rs"), base.join("mod.rs")]
        .into_iter()
        .find(|p| p.is_file())
}

/// Whether `text` defines an item called `name` (a function, type, const,
/// static or module), at any indentation.
fn defines(text: &str, name: &str) -> bool {
    text.lines().any(|l| {
        let l = l.trim_start();
        let l = l
            .strip_prefix("pub(crate) ")
            .or_else(|| l.strip_prefix("pub "))
            .unwrap_or(l);
        [
            "fn ", "struct ", "enum ", "const ", "static ", "mod ", "type ", "trait ",
        ]
        .iter()
        .any(|k| {
            l.strip_prefix(k).is_some_and(|r| {
                r.starts_with(name) && !r[name.len()..].starts_with(|c: char| is_ident(c))
            })
        })
    })
}

/// Resolves `a::b::c` to an existing item: the longest module prefix that is
/// a file, then the remaining segments (a type and its method, or an item)
/// defined in it; a whole-module path is a module file itself.
fn resolves(path: &str) -> bool {
    let segs: Vec<&str> = path.split("::").collect();
    if segs.iter().any(|s| s.is_empty()) {
        return false;
    }
    if module_file(&segs).is_some() {
        return true;
    }
    for k in (1..segs.len()).rev() {
        let Some(file) = module_file(&segs[..k]) else {
            continue;
        };
        let text = std::fs::read_to_string(file).unwrap();
        return segs[k..].iter().all(|s| defines(&text, s));
    }
    false
}

#[test]
fn every_tag_names_an_existing_item_with_the_same_name() {
    let tags = tags();
    assert!(tags.len() >= 30, "only {} tags found", tags.len());
    let mut bad = Vec::new();
    for t in &tags {
        if !t.path.contains("::") {
            bad.push(format!(
                "{}: `mirrors:` must be followed by a Rust path (module::item), got {:?}",
                t.at, t.path
            ));
            continue;
        }
        if !resolves(&t.path) {
            bad.push(format!("{}: {} is not an item of the crate", t.at, t.path));
        }
        let last = t.path.rsplit("::").next().unwrap_or_default();
        if let Some(on) = &t.on {
            if on != last && !t.qualified {
                bad.push(format!(
                    "{}: GLSL {on} mirrors {} under another name; rename one, or say in \
                     parentheses which part of it {on} mirrors",
                    t.at, t.path
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn one_tag_syntax() {
    for (path, text) in shader_files() {
        for (n, line) in text.lines().enumerate() {
            let l = line.to_ascii_lowercase();
            assert!(
                !(l.contains("mirror") && !l.contains("mirrors:") && l.contains("cpu")),
                "{}:{}: use `// mirrors: PATH`: {line}",
                path.display(),
                n + 1
            );
        }
    }
}

/// The resolver and the name check are not vacuous.
#[test]
fn the_checks_see_wrong_tags() {
    assert!(resolves("filter::catmull_rom"));
    assert!(resolves("cpu::VoxelTauSigma::sample_scr"));
    assert!(resolves("cpu::raycast"));
    assert!(resolves("params::Params"));
    assert!(!resolves("filter::catmull"));
    assert!(!resolves("filter::catmull_rom_x"));
    assert!(!resolves("nowhere::thing"));
    assert!(!resolves("cpu::VoxelTauSigma::nothing"));
    assert_eq!(
        glsl_definition("vec4 catmull_rom(float t) {"),
        Some("catmull_rom".into())
    );
    assert_eq!(
        glsl_definition("struct Derivatives {"),
        Some("Derivatives".into())
    );
    assert_eq!(
        glsl_definition("const float REGION_T[4] = x;"),
        Some("REGION_T".into())
    );
    assert_eq!(glsl_definition("    if (a) {"), None);
    assert_eq!(glsl_definition("layout(set = 0) uniform X {"), None);
}

/// Public free functions of a model module: (name, doc comment above it).
fn public_functions(file: &Path) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(file).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (n, line) in lines.iter().enumerate() {
        if line.starts_with("#[cfg(test)]") {
            break;
        }
        let Some(rest) = line.strip_prefix("pub fn ") else {
            continue;
        };
        let name: String = rest.chars().take_while(|&c| is_ident(c)).collect();
        let doc: Vec<&str> = lines[..n]
            .iter()
            .rev()
            .take_while(|l| l.starts_with("///") || l.starts_with("#["))
            .copied()
            .collect();
        out.push((name, doc.into_iter().rev().collect::<Vec<_>>().join(" ")));
    }
    out
}

#[test]
fn every_model_function_has_a_mirror_or_says_cpu_only() {
    let tags = tags();
    let mut missing = Vec::new();
    for module in [
        "attributes",
        "subdivision",
        "filter",
        "transfer",
        "grid",
        "clip",
        "brick",
        "integral",
    ] {
        let file = root().join("src").join(format!("{module}.rs"));
        let fns = public_functions(&file);
        assert!(
            !fns.is_empty(),
            "no public functions found in {}",
            file.display()
        );
        for (name, doc) in fns {
            let path = format!("{module}::{name}");
            let tagged = tags.iter().any(|t| t.path == path);
            let cpu_only = doc.contains("CPU only");
            if !tagged && !cpu_only {
                missing.push(format!(
                    "{path}: no `// mirrors: {path}` in shaders/ and its doc does not say \"CPU only\""
                ));
            }
        }
    }
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}
