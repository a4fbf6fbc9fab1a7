//! The GLSL mirrors of the Rust model cannot drift out of sight.
//!
//! The rule: every `shaders/X.comp` has its CPU mirror in `src/cpu/X.rs`;
//! every `shaders/include/X.glsl` has its mirror in `src/X.rs` when that is
//! model both backends share (the host or the GPU layer calls it too), and
//! otherwise in `src/cpu/X.rs` (code only the CPU reference runs, such as
//! its per-sample functions); every file of `src/cpu/` but the module root
//! and the renderer that drives the casters is the mirror of one shader
//! file. A pair is real, not a coincidence of names: each shader file tags
//! at least one item of its mirror file. There are no exceptions.
//!
//! Further: every `// mirrors: PATH` tag in `shaders/` names a Rust item
//! that exists, a tag on a GLSL function or struct names an item of the
//! same name unless it says, in parentheses, which part it mirrors, there
//! is one tag syntax, every public model function of the modules the
//! shaders mirror has a tagged partner or says it is CPU only, and every
//! note in `src/` that names a shader file names one that exists, with the
//! GLSL functions it names beside the file (`` `f` in x.glsl ``,
//! `` x.glsl (`f`) ``, `` x.glsl mirrors [`f`] ``) defined in that file.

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
    file: PathBuf,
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
                file: path.clone(),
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

/// Resolves `a::b::c` to the file defining it: the longest module prefix
/// that is a file, then the remaining segments (a type and its method, or
/// an item) defined in it; a whole-module path is a module file itself.
fn resolve(path: &str) -> Option<PathBuf> {
    let segs: Vec<&str> = path.split("::").collect();
    if segs.iter().any(|s| s.is_empty()) {
        return None;
    }
    if let Some(file) = module_file(&segs) {
        return Some(file);
    }
    for k in (1..segs.len()).rev() {
        let Some(file) = module_file(&segs[..k]) else {
            continue;
        };
        let text = std::fs::read_to_string(&file).unwrap();
        return segs[k..].iter().all(|s| defines(&text, s)).then_some(file);
    }
    None
}

fn resolves(path: &str) -> bool {
    resolve(path).is_some()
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
    assert!(resolves("cpu::sample_scr::VoxelTauSigma::sample_scr"));
    assert!(resolves("cpu::raycast"));
    assert!(resolves("params::Params"));
    assert!(!resolves("filter::catmull"));
    assert!(!resolves("filter::catmull_rom_x"));
    assert!(!resolves("nowhere::thing"));
    assert!(!resolves("cpu::sample_scr::VoxelTauSigma::nothing"));
    // A re-export is not a definition: a tag names where the item lives.
    assert!(!resolves("cpu::adaptive::ert_transmittance"));
    assert_eq!(
        resolve("composite::ert_transmittance"),
        Some(root().join("src/composite.rs"))
    );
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
        "composite",
        "camera",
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

/// The Rust file the rule pairs shader file `shader` with (see the module
/// note), or why there is none.
fn mirror_file(shader: &Path) -> Result<PathBuf, String> {
    let stem = shader.file_stem().unwrap().to_str().unwrap();
    let src = root().join("src");
    let cpu = src.join("cpu").join(format!("{stem}.rs"));
    // The model's module X is src/X.rs or src/X/mod.rs, one module either way.
    let model = [
        src.join(format!("{stem}.rs")),
        src.join(stem).join("mod.rs"),
    ]
    .into_iter()
    .find(|p| p.is_file())
    .unwrap_or_else(|| src.join(format!("{stem}.rs")));
    let is_comp = shader.extension().is_some_and(|e| e == "comp");
    if is_comp {
        return if cpu.is_file() {
            Ok(cpu)
        } else {
            Err(format!("no src/cpu/{stem}.rs"))
        };
    }
    // src/cpu/X.rs is an include's mirror only where no X.comp claims it.
    let comp = root().join("shaders").join(format!("{stem}.comp"));
    let excepted = CPU_NOT_MIRRORS
        .iter()
        .any(|(n, _)| *n == format!("{stem}.rs"));
    let cpu_free = cpu.is_file() && !comp.is_file() && !excepted;
    match (model.is_file(), cpu_free) {
        (true, false) => Ok(model),
        (false, true) => Ok(cpu),
        (true, true) => Err(format!(
            "both src/{stem}.rs and src/cpu/{stem}.rs: say which one mirrors it by keeping one"
        )),
        (false, false) => Err(format!("neither src/{stem}.rs nor src/cpu/{stem}.rs")),
    }
}

/// Files of `src/cpu/` that mirror no shader, and why.
const CPU_NOT_MIRRORS: [(&str, &str); 2] = [
    (
        "mod.rs",
        "the module root: what the casters share (a ray's chord, its counters, the pixel loop)",
    ),
    (
        "renderer.rs",
        "drives the casters, as gpu::renderer drives the passes; no shader does",
    ),
];

/// The rule's pairs, checked both ways, and each pair backed by a tag.
fn pairing_errors(
    shaders: &[(PathBuf, String)],
    tags: &[Tag],
    cpu_files: &[String],
) -> Vec<String> {
    let mut bad = Vec::new();
    let mut mirrors = Vec::new();
    for (shader, _) in shaders {
        let name = shader
            .strip_prefix(root())
            .unwrap_or(shader)
            .display()
            .to_string();
        match mirror_file(shader) {
            Err(why) => bad.push(format!("{name}: {why}")),
            Ok(file) => {
                let backed = tags
                    .iter()
                    .filter(|t| &t.file == shader)
                    .any(|t| resolve(&t.path).as_ref() == Some(&file));
                if !backed {
                    bad.push(format!(
                        "{name}: no `// mirrors:` tag names an item of {}",
                        file.strip_prefix(root()).unwrap_or(&file).display()
                    ));
                }
                mirrors.push(file);
            }
        }
    }
    for f in cpu_files {
        let path = root().join("src/cpu").join(f);
        let excepted = CPU_NOT_MIRRORS.iter().any(|(n, _)| n == f);
        if !excepted && !mirrors.contains(&path) {
            bad.push(format!(
                "src/cpu/{f} mirrors no shader: name it after the shader it mirrors, or list it \
                 in CPU_NOT_MIRRORS with the reason"
            ));
        }
    }
    bad
}

fn cpu_files() -> Vec<String> {
    let mut out: Vec<String> = std::fs::read_dir(root().join("src/cpu"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".rs"))
        .collect();
    out.sort();
    out
}

#[test]
fn every_shader_file_has_its_mirror_file_by_the_rule() {
    let shaders = shader_files();
    assert!(shaders.len() >= 16, "only {} shader files", shaders.len());
    let bad = pairing_errors(&shaders, &tags(), &cpu_files());
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The pairing check fails on a shader without a mirror, on a mirror no
/// tag backs, and on a CPU file that mirrors nothing.
#[test]
fn the_pairing_check_sees_a_mismatch() {
    let shaders = shader_files();
    let tags = tags();
    let mut files = cpu_files();
    // A shader without a mirror file.
    let mut more = shaders.clone();
    more.push((root().join("shaders/include/nowhere.glsl"), String::new()));
    let bad = pairing_errors(&more, &tags, &files);
    assert!(bad.len() == 1 && bad[0].contains("nowhere.glsl"), "{bad:?}");
    // A pair whose tags name items elsewhere (rmf_support.comp's tag
    // pointing back at cpu::attributes).
    let moved: Vec<Tag> = tags
        .iter()
        .map(|t| Tag {
            file: t.file.clone(),
            at: t.at.clone(),
            path: t.path.replace("cpu::rmf_support::", "cpu::attributes::"),
            qualified: t.qualified,
            on: t.on.clone(),
        })
        .collect();
    let bad = pairing_errors(&shaders, &moved, &files);
    assert!(
        bad.len() == 1 && bad[0].contains("rmf_support.comp"),
        "{bad:?}"
    );
    // A CPU file that mirrors nothing.
    files.push("helpers.rs".into());
    let bad = pairing_errors(&shaders, &tags, &files);
    assert!(bad.len() == 1 && bad[0].contains("helpers.rs"), "{bad:?}");
    // An include cannot take a file that a .comp, or no shader, owns.
    let include = |stem: &str| mirror_file(&root().join(format!("shaders/include/{stem}.glsl")));
    assert_eq!(include("sample"), Ok(root().join("src/cpu/sample.rs")));
    assert_eq!(include("attributes"), Ok(root().join("src/attributes.rs")));
    assert!(include("scr_cells").is_err());
    assert!(include("renderer").is_err());
}

/// The names a GLSL file defines: functions, structs, constants, macros.
fn glsl_names(text: &str) -> Vec<String> {
    text.lines()
        .filter_map(|l| {
            let t = l.trim_start();
            match t.strip_prefix("#define ") {
                Some(rest) => Some(rest.chars().take_while(|&c| is_ident(c)).collect()),
                None => glsl_definition(l),
            }
        })
        .collect()
}

/// The shader file a note calls `name` (a bare file name, or a path from
/// the crate root), if it exists.
fn shader_file_named(name: &str) -> Option<PathBuf> {
    let candidates = if name.contains('/') {
        vec![root().join(name)]
    } else {
        vec![
            root().join("shaders").join(name),
            root().join("shaders/include").join(name),
        ]
    };
    candidates.into_iter().find(|p| p.is_file())
}

/// Every comment block in `text`: consecutive comment lines joined by
/// spaces (the `//`, `///`, `//!` markers dropped), with where each of its
/// lines starts in the joined text and its line number.
struct Block {
    text: String,
    lines: Vec<(usize, usize)>,
}

impl Block {
    /// The line number of byte `at` of the joined text.
    fn line_of(&self, at: usize) -> usize {
        self.lines
            .iter()
            .rev()
            .find(|(o, _)| *o <= at)
            .map_or(0, |l| l.1)
    }
}

fn comment_blocks(text: &str) -> Vec<Block> {
    let mut out: Vec<Block> = Vec::new();
    let mut open = false;
    for (n, line) in text.lines().enumerate() {
        let comment = line
            .find("//")
            .map(|i| line[i..].trim_start_matches(['/', '!']).trim());
        let whole = line.trim_start().starts_with("//");
        match comment {
            Some(c) if whole && open => {
                let b = out.last_mut().unwrap();
                b.text.push(' ');
                b.lines.push((b.text.len(), n + 1));
                b.text.push_str(c);
            }
            Some(c) => out.push(Block {
                text: c.to_string(),
                lines: vec![(0, n + 1)],
            }),
            None => {}
        }
        // A trailing comment after code stands alone.
        open = comment.is_some() && whole;
    }
    out
}

/// `(where, file name, GLSL names said to be in it)` for every shader file
/// a note names: `` `a` in x.glsl ``, `` `a` and `b` of `x.comp` ``,
/// `` x.glsl (`a`) ``, `` x.glsl mirrors [`a`] ``; and `("", names)` for
/// `` the shaders' `a` `` (defined in some shader).
fn named_in(note: &str) -> Vec<(usize, String, Vec<String>)> {
    let mut out = Vec::new();
    let bytes = note.as_bytes();
    let word = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'/' || c == b'.';
    let mut i = 0;
    while i < bytes.len() {
        let ext = [".glsl", ".comp"].into_iter().find(|e| {
            bytes[i..].starts_with(e.as_bytes())
                && !bytes.get(i + e.len()).is_some_and(|&c| is_ident(c as char))
        });
        let Some(ext) = ext else {
            i += 1;
            continue;
        };
        let mut start = i;
        while start > 0 && word(bytes[start - 1]) {
            start -= 1;
        }
        let end = i + ext.len();
        i = end;
        // `.comp` alone names a kind of file, not one.
        if start == i - ext.len() {
            continue;
        }
        let file = note[start..end].to_string();
        let mut names = Vec::new();
        // Before: "`a` in FILE", "`a`, `b` and `c` of `FILE`".
        let before = note[..start].strip_suffix('`').unwrap_or(&note[..start]);
        if let Some(list) = before
            .strip_suffix(" in ")
            .or_else(|| before.strip_suffix(" of "))
        {
            let mut rest = list;
            while let Some(r) = rest.strip_suffix('`') {
                let Some(open) = r.rfind('`') else { break };
                let name = &r[open + 1..];
                if name.is_empty() || !name.chars().all(is_ident) {
                    break;
                }
                names.push(name.to_string());
                rest = &r[..open];
                let Some(r) = [", and ", ", or ", " and ", " or ", ", "]
                    .into_iter()
                    .find_map(|sep| rest.strip_suffix(sep))
                else {
                    break;
                };
                rest = r;
            }
        }
        // After: "FILE (`a`)", "FILE mirrors [`a`]".
        let after = note[end..].strip_prefix('`').unwrap_or(&note[end..]);
        for lead in [" (`", " mirrors [`", " mirrors `"] {
            if let Some(r) = after.strip_prefix(lead) {
                let name: String = r.chars().take_while(|&c| is_ident(c)).collect();
                if !name.is_empty() && r[name.len()..].starts_with('`') {
                    names.push(name);
                }
            }
        }
        out.push((start, file, names));
    }
    let mut rest = note;
    while let Some(k) = rest.find("shaders' `") {
        let r = &rest[k + "shaders' `".len()..];
        let name: String = r.chars().take_while(|&c| is_ident(c)).collect();
        if !name.is_empty() && r[name.len()..].starts_with('`') {
            out.push((note.len() - r.len(), String::new(), vec![name]));
        }
        rest = r;
    }
    out
}

/// What is wrong with the shader files and GLSL names a note names; `at`
/// says where a byte of the note is.
fn note_errors(at: impl Fn(usize) -> String, note: &str) -> Vec<String> {
    let mut bad = Vec::new();
    for (k, file, names) in named_in(note) {
        if file.is_empty() {
            let anywhere = shader_files()
                .iter()
                .any(|(_, text)| glsl_names(text).contains(&names[0]));
            if !anywhere {
                bad.push(format!("{}: no shader defines `{}`", at(k), names[0]));
            }
            continue;
        }
        let Some(path) = shader_file_named(&file) else {
            bad.push(format!("{}: names {file}, which does not exist", at(k)));
            continue;
        };
        let defined = glsl_names(&std::fs::read_to_string(path).unwrap());
        for n in names {
            if !defined.contains(&n) {
                bad.push(format!("{}: `{n}` is not defined in {file}", at(k)));
            }
        }
    }
    bad
}

/// `note_errors` of a note on its own.
fn errors_of(note: &str) -> Vec<String> {
    note_errors(|k| format!("byte {k}"), note)
}

fn rust_sources(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_sources(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn every_note_naming_a_shader_file_is_right() {
    let mut files = Vec::new();
    rust_sources(&root().join("src"), &mut files);
    files.sort();
    let (mut notes, mut named) = (0, 0);
    let mut bad = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let rel = f.strip_prefix(root()).unwrap_or(&f).display().to_string();
        for block in comment_blocks(&text) {
            let found = named_in(&block.text);
            notes += usize::from(!found.is_empty());
            named += found.iter().map(|(_, _, n)| n.len()).sum::<usize>();
            let at = |k: usize| format!("{rel}:{}", block.line_of(k));
            bad.extend(note_errors(at, &block.text));
        }
    }
    // The shapes above are the ones src/ uses; far fewer found means the
    // scan broke, not that the notes went away.
    assert!(
        notes >= 30 && named >= 8,
        "only {notes} notes, {named} names found"
    );
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The note check sees a wrong file, a function in the wrong file, and
/// each shape of naming.
#[test]
fn the_note_check_sees_wrong_notes() {
    assert!(errors_of("`clip_chord` in clip.glsl").is_empty());
    assert!(errors_of("`clip_chord` in `shaders/include/clip.glsl`.").is_empty());
    assert!(errors_of("`main` of `attributes.comp`").is_empty());
    assert!(errors_of("`sample_scr` and `sample_scr_cell` in `sample_scr.glsl`").is_empty());
    assert!(errors_of("the shaders' `rrl_of` reads it").is_empty());
    assert!(errors_of("the shaders' INF (grid.glsl)").is_empty());
    assert_eq!(errors_of("`clip_chord` in grid.glsl").len(), 1);
    assert_eq!(
        errors_of("`shaders/include/grid.glsl` mirrors [`clip_chord`].").len(),
        1
    );
    assert_eq!(errors_of("filter.glsl (`load_slices`)").len(), 1);
    assert_eq!(errors_of("`a_x` and `catmull_rom` in filter.glsl").len(), 1);
    assert_eq!(
        errors_of("`a_x`, `b_x`, and `catmull_rom` in filter.glsl").len(),
        2
    );
    assert_eq!(errors_of("see nowhere.comp").len(), 1);
    assert_eq!(errors_of("see shaders/grid.glsl").len(), 1);
    assert_eq!(errors_of("the shaders' `rrl_table_of`").len(), 1);
    assert!(errors_of("every `.comp` of shaders/").is_empty());
    let blocks = comment_blocks("a\n/// one\n/// two\nb // three\n// four\n");
    let texts: Vec<&str> = blocks.iter().map(|b| b.text.as_str()).collect();
    assert_eq!(texts, ["one two", "three", "four"]);
    assert_eq!((blocks[0].line_of(0), blocks[0].line_of(4)), (2, 3));
    assert_eq!(blocks[2].line_of(0), 5);
}
