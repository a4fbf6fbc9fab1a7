//! Compiles every `shaders/*.comp` to SPIR-V at build time with glslang.
//!
//! `#include "x.glsl"` lines are expanded here (from `shaders/include/`), so the
//! shaders need no compiler-side include support and the expansion is the same
//! for every shader. Each SPIR-V module lands in `OUT_DIR/<name>.spv`; the
//! library embeds them with `include_bytes!`.

use std::path::{Path, PathBuf};

fn expand(path: &Path, include_dir: &Path, depth: u32, out: &mut String) {
    assert!(depth < 16, "include nesting too deep at {}", path.display());
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read shader {}: {e}", path.display()));
    println!("cargo:rerun-if-changed={}", path.display());
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("#include") {
            let name = rest.trim().trim_matches('"');
            expand(&include_dir.join(name), include_dir, depth + 1, out);
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
}

/// Turns `pub const NAME: TYPE = VALUE;` lines of src/layout.rs into `#define`s.
fn layout_defines(root: &Path) -> String {
    let path = root.join("src/layout.rs");
    println!("cargo:rerun-if-changed={}", path.display());
    let text = std::fs::read_to_string(&path).expect("src/layout.rs");
    let mut out = String::from("// generated from src/layout.rs by build.rs\n");
    for line in text.lines() {
        let Some(rest) = line.trim().strip_prefix("pub const ") else {
            continue;
        };
        let (name, rest) = rest.split_once(':').expect("layout const needs a type");
        let (ty, value) = rest.split_once('=').expect("layout const needs a value");
        let value = value.trim().trim_end_matches(';').replace('_', "");
        let value = match ty.trim() {
            "u32" => format!("{value}u"),
            "f32" if !value.contains('.') => format!("{value}.0"),
            _ => value,
        };
        out.push_str(&format!("#define {} {}\n", name.trim(), value));
    }
    out
}

fn main() {
    use glslang::*;
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap());
    let shader_dir = root.join("shaders");
    let include_dir = shader_dir.join("include");
    let out_dir = PathBuf::from(std::env::var("OUT_DIR").unwrap());
    println!("cargo:rerun-if-changed={}", shader_dir.display());
    println!("cargo:rerun-if-changed={}", include_dir.display());

    let defines = layout_defines(&root);
    let compiler = Compiler::acquire().expect("glslang compiler");
    let options = CompilerOptions {
        source_language: SourceLanguage::GLSL,
        target: Target::Vulkan {
            version: VulkanVersion::Vulkan1_1,
            spirv_version: SpirvVersion::SPIRV1_3,
        },
        version_profile: None,
        messages: ShaderMessage::DEFAULT,
    };
    let mut entries: Vec<_> = std::fs::read_dir(&shader_dir)
        .expect("shaders/ directory")
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "comp"))
        .collect();
    entries.sort();
    for path in entries {
        let mut body = String::new();
        expand(&path, &include_dir, 0, &mut body);
        // `#version` must stay first: put the generated defines right after it.
        let (version, rest) = body.split_once('\n').expect("shader has a #version line");
        assert!(
            version.starts_with("#version"),
            "{} must start with #version",
            path.display()
        );
        let src = format!("{version}\n{defines}{rest}");
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        let source = ShaderSource::from(src);
        let input = ShaderInput::new(
            &source,
            ShaderStage::Compute,
            &options,
            None::<&[(&str, Option<&str>)]>,
            None,
        )
        .unwrap_or_else(|e| panic!("{stem}: {e:?}"));
        let shader = match Shader::new(compiler, input).parse() {
            Ok(s) => s,
            Err(e) => panic!("{stem}.comp failed to compile: {e:?}"),
        };
        let mut program = compiler.create_program();
        program.add_shader(&shader);
        let words = program
            .compile(ShaderStage::Compute)
            .unwrap_or_else(|e| panic!("{stem}.comp failed to link: {e:?}"));
        let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
        std::fs::write(out_dir.join(format!("{stem}.spv")), bytes).unwrap();
    }
}
