//! Compiles every `shaders/*.comp` to SPIR-V at build time with glslang.
//!
//! `#include "x.glsl"` lines are expanded here (from `shaders/include/`), so the
//! shaders need no compiler-side include support and the expansion is the same
//! for every shader. Each SPIR-V module lands in `OUT_DIR/<name>.spv`; the
//! library embeds them with `include_bytes!`.

use std::path::{Path, PathBuf};

/// The include that is generated rather than read (`params_glsl`).
const GENERATED_INCLUDE: &str = "params_block.glsl";

fn expand(path: &Path, include_dir: &Path, depth: u32, out: &mut String) {
    assert!(depth < 16, "include nesting too deep at {}", path.display());
    let text = std::fs::read_to_string(path)
        .unwrap_or_else(|e| panic!("cannot read shader {}: {e}", path.display()));
    println!("cargo:rerun-if-changed={}", path.display());
    for line in text.lines() {
        let t = line.trim();
        if let Some(rest) = t.strip_prefix("#include") {
            let name = rest.trim().trim_matches('"');
            if name == GENERATED_INCLUDE {
                out.push_str(&params_glsl::declaration());
                continue;
            }
            expand(&include_dir.join(name), include_dir, depth + 1, out);
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
}

/// Turns `pub const NAME: TYPE = VALUE;` lines of src/params/layout.rs into `#define`s.
fn layout_defines(root: &Path) -> String {
    let path = root.join("src/params/layout.rs");
    println!("cargo:rerun-if-changed={}", path.display());
    let text = std::fs::read_to_string(&path).expect("src/params/layout.rs");
    let mut out = String::from("// generated from src/params/layout.rs by build.rs\n");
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

/// The GLSL declaration of the parameter block, from the member list in
/// src/params/block.rs (the same list `params/mod.rs` expands into the Rust
/// structs): one struct per group, then the block `P` holding them.
mod params_glsl {
    /// One group: its name, struct type, doc lines and members (name, GLSL
    /// type, array length text, doc lines).
    pub struct Group {
        pub name: &'static str,
        pub ty: &'static str,
        pub doc: Vec<&'static str>,
        pub members: Vec<(
            &'static str,
            &'static str,
            Option<&'static str>,
            Vec<&'static str>,
        )>,
    }

    macro_rules! params_block {
        ($(
            $(#[doc = $gdoc:literal])*
            $group:ident : $Group:ident {
                $(
                    $(#[doc = $doc:literal])*
                    $field:ident : $glsl:ident $([$len:tt])?
                ),* $(,)?
            }
        )*) => {
            pub fn groups() -> Vec<Group> {
                vec![$(Group {
                    name: stringify!($group),
                    ty: stringify!($Group),
                    doc: vec![$($gdoc),*],
                    members: vec![$((
                        stringify!($field),
                        stringify!($glsl),
                        None$(.or(Some(stringify!($len))))?,
                        vec![$($doc),*],
                    )),*],
                }),*]
            }
        };
    }

    include!("src/params/block.rs");

    /// The `options` group: the fields of src/options/fields.rs marked with
    /// a GLSL type (name, type), as `options/mod.rs` expands them.
    macro_rules! render_options {
        ($(
            $(#[$meta:meta])*
            pub $field:ident : $ty:ty = $default:expr $(=> $glsl:ident)?
        ),* $(,)?) => {
            pub fn option_members() -> Vec<(&'static str, &'static str)> {
                vec![$($((stringify!($field), stringify!($glsl)),)?)*]
            }
        };
    }

    include!("src/options/fields.rs");

    fn comment(out: &mut String, indent: &str, doc: &[&str]) {
        for line in doc {
            out.push_str(&format!("{indent}//{line}\n"));
        }
    }

    pub fn declaration() -> String {
        let mut out = String::from(
            "// generated from src/params/block.rs by build.rs: the parameter block\n",
        );
        // The options group, padded to whole 16-byte slots as
        // `options::OptionParams` is (its members are 4-byte scalars).
        out.push_str("// The render options the shaders read (src/options/fields.rs).\n");
        out.push_str("struct OptionParams {\n");
        let options = option_members();
        for (name, ty) in &options {
            out.push_str(&format!("    {ty} {name};\n"));
        }
        for i in 0..(4 - options.len() % 4) % 4 {
            out.push_str(&format!("    uint _pad{i};\n"));
        }
        out.push_str("};\n");
        let groups = groups();
        for g in &groups {
            comment(&mut out, "", &g.doc);
            out.push_str(&format!("struct {} {{\n", g.ty));
            for (name, ty, len, doc) in &g.members {
                comment(&mut out, "    ", doc);
                match len {
                    Some(n) => out.push_str(&format!("    {ty} {name}[{n}];\n")),
                    None => out.push_str(&format!("    {ty} {name};\n")),
                }
            }
            out.push_str("};\n");
        }
        out.push_str("layout(set = 0, binding = 0, std140) uniform ParamsBlock {\n");
        out.push_str("    OptionParams options;\n");
        for g in &groups {
            out.push_str(&format!("    {} {};\n", g.ty, g.name));
        }
        out.push_str("} P;\n");
        out
    }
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
    for list in ["src/params/block.rs", "src/options/fields.rs"] {
        println!("cargo:rerun-if-changed={}", root.join(list).display());
    }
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
    let mut table = String::from("// generated by build.rs: every compiled shader variant\npub const VARIANTS: &[(&str, &str, &[u8])] = &[\n");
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
        let stem = path.file_stem().unwrap().to_string_lossy().to_string();
        for variant in variants(&body) {
            let key: Vec<String> = variant.iter().map(|(k, v)| format!("{k}={v}")).collect();
            let key = key.join(",");
            let mut defs = String::new();
            for (k, v) in &variant {
                defs.push_str(&format!("#define {k} {v}\n"));
            }
            let src = format!("{version}\n{defines}{defs}{rest}");
            let words = compile(compiler, &options, &stem, &key, src);
            let file = if key.is_empty() {
                format!("{stem}.spv")
            } else {
                format!("{stem}_{}.spv", key.replace([',', '='], "_"))
            };
            let bytes: Vec<u8> = words.iter().flat_map(|w| w.to_le_bytes()).collect();
            std::fs::write(out_dir.join(&file), bytes).unwrap();
            table.push_str(&format!("    ({stem:?}, {key:?}, include_bytes!(concat!(env!(\"OUT_DIR\"), \"/{file}\"))),\n"));
        }
    }
    table.push_str("];\n");
    std::fs::write(out_dir.join("shader_variants.rs"), table).unwrap();
}

/// The cartesian product of a shader's `// variants: NAME=a,b OTHER=c,d` line
/// (one empty variant if it has none), in a fixed order, less those that
/// match every `NAME=value` of one of its `// variants-skip: ...` lines
/// (combinations no pipeline uses are not built).
fn variants(body: &str) -> Vec<Vec<(String, String)>> {
    let mut out: Vec<Vec<(String, String)>> = vec![vec![]];
    let Some(line) = body
        .lines()
        .find_map(|l| l.trim().strip_prefix("// variants:"))
    else {
        return out;
    };
    for item in line.split_whitespace() {
        let (name, values) = item
            .split_once('=')
            .expect("variants entries look like NAME=a,b");
        out = out
            .into_iter()
            .flat_map(|v| {
                values.split(',').map(move |x| {
                    let mut v = v.clone();
                    v.push((name.to_string(), x.to_string()));
                    v
                })
            })
            .collect();
    }
    for skip in body
        .lines()
        .filter_map(|l| l.trim().strip_prefix("// variants-skip:"))
    {
        let pairs: Vec<(&str, &str)> = skip
            .split_whitespace()
            .map(|p| {
                p.split_once('=')
                    .expect("variants-skip entries look like NAME=a")
            })
            .collect();
        out.retain(|v| {
            !pairs
                .iter()
                .all(|(n, x)| v.iter().any(|(vn, vx)| vn == n && vx == x))
        });
    }
    out
}

fn compile(
    compiler: &glslang::Compiler,
    options: &glslang::CompilerOptions,
    stem: &str,
    key: &str,
    src: String,
) -> Vec<u32> {
    use glslang::*;
    let source = ShaderSource::from(src);
    let input = ShaderInput::new(
        &source,
        ShaderStage::Compute,
        options,
        None::<&[(&str, Option<&str>)]>,
        None,
    )
    .unwrap_or_else(|e| panic!("{stem} [{key}]: {e:?}"));
    let shader = match Shader::new(compiler, input).parse() {
        Ok(s) => s,
        Err(e) => panic!("{stem}.comp [{key}] failed to compile: {e:?}"),
    };
    let mut program = compiler.create_program();
    program.add_shader(&shader);
    program
        .compile(ShaderStage::Compute)
        .unwrap_or_else(|e| panic!("{stem}.comp [{key}] failed to link: {e:?}"))
}
