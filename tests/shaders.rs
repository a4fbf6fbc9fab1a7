//! Checks on the SPIR-V that build.rs compiles from `shaders/*.comp`.
//!
//! Every module is parsed and validated with naga, an implementation
//! independent of glslang and of the Vulkan driver, so a shader that only
//! happens to work on one driver is caught here. The uniform block
//! `ParamsBlock` (set 0, binding 0) of every module is then compared member
//! by member with `precast::params::members()`: the Rust struct is uploaded
//! byte for byte. Both sides are expanded from one member list
//! (`src/params/block.rs`), but the offsets are not: Rust takes them from
//! `#[repr(C)]`, glslang from std140, so a member that breaks the
//! 16-byte-slot rule (a vec3 after a scalar, an array after a lone uint)
//! would silently feed shaders the wrong numbers, and is caught here.

use std::mem::size_of;

use naga::front::spv;
use naga::valid::{Capabilities, ValidationFlags, Validator};
use naga::{AddressSpace, ArraySize, Module, TypeInner};
use precast::layout::{MAX_ISO, MAX_LIGHTS};
use precast::params::{members, Params};

/// Expected layout of one member of the uniform block, by its path
/// `group.member`.
#[derive(Clone, Debug, PartialEq)]
struct Member {
    name: String,
    offset: u32,
    /// The GLSL type of the member (of an element, for arrays).
    ty: &'static str,
    /// `(element count, stride)` for array members.
    array: Option<(u32, u32)>,
}

/// Expected layout of the whole block: its members, the type name of each
/// group, and its size.
#[derive(Clone, Debug, PartialEq)]
struct Block {
    members: Vec<Member>,
    groups: Vec<(String, String)>,
    span: u32,
}

/// The layout `Params` has in Rust: `params::members()` (offsets from
/// `offset_of!`) and `size_of`. Every array element is a 16-byte vec4 or
/// uvec4, so its std140 stride is 16.
fn rust_layout() -> Block {
    let all = members();
    let mut groups: Vec<(String, String)> = Vec::new();
    for m in &all {
        if groups.last().map(|g| g.0.as_str()) != Some(m.group) {
            groups.push((m.group.to_string(), m.group_type.to_string()));
        }
    }
    Block {
        members: all
            .iter()
            .map(|m| Member {
                name: format!("{}.{}", m.group, m.name),
                offset: m.offset,
                ty: m.glsl,
                array: (m.array > 0).then_some((m.array, 16)),
            })
            .collect(),
        groups,
        span: size_of::<Params>() as u32,
    }
}

/// The GLSL name of a scalar or vector type (`None` for anything else).
fn glsl_name(inner: &TypeInner) -> Option<&'static str> {
    use naga::{ScalarKind, VectorSize};
    let scalar = |s: &naga::Scalar| match (s.kind, s.width) {
        (ScalarKind::Float, 4) => Some(("float", "vec")),
        (ScalarKind::Uint, 4) => Some(("uint", "uvec")),
        (ScalarKind::Sint, 4) => Some(("int", "ivec")),
        _ => None,
    };
    match inner {
        TypeInner::Scalar(s) => scalar(s).map(|(n, _)| n),
        TypeInner::Vector { size, scalar: s } => {
            let (_, v) = scalar(s)?;
            Some(match (v, size) {
                ("vec", VectorSize::Bi) => "vec2",
                ("vec", VectorSize::Tri) => "vec3",
                ("vec", VectorSize::Quad) => "vec4",
                ("uvec", VectorSize::Bi) => "uvec2",
                ("uvec", VectorSize::Tri) => "uvec3",
                ("uvec", VectorSize::Quad) => "uvec4",
                ("ivec", VectorSize::Bi) => "ivec2",
                ("ivec", VectorSize::Tri) => "ivec3",
                _ => "ivec4",
            })
        }
        _ => None,
    }
}

/// The layout of the uniform block at set 0, binding 0 of `module`, as naga
/// reads it from the SPIR-V decorations (Offset, ArrayStride, OpMemberName,
/// OpName), flattened to `group.member` paths.
fn spirv_layout(module: &Module) -> Result<Block, String> {
    let globals: Vec<_> = module
        .global_variables
        .iter()
        .filter(|(_, g)| {
            g.space == AddressSpace::Uniform
                && g.binding
                    .as_ref()
                    .is_some_and(|b| b.group == 0 && b.binding == 0)
        })
        .collect();
    let [(_, global)] = globals[..] else {
        return Err(format!(
            "expected one uniform variable at set 0 binding 0, found {}",
            globals.len()
        ));
    };
    let ty = &module.types[global.ty];
    let TypeInner::Struct { members, span } = &ty.inner else {
        return Err(format!(
            "uniform at set 0 binding 0 is not a struct: {:?}",
            ty.inner
        ));
    };
    if ty.name.as_deref() != Some("ParamsBlock") {
        return Err(format!(
            "uniform block is named {:?}, expected ParamsBlock",
            ty.name
        ));
    }
    // glslang emits OpName and OpMemberName, so members are matched by
    // name; a build that stripped them would leave nothing to compare.
    let mut out = Vec::new();
    let mut groups = Vec::new();
    for (i, g) in members.iter().enumerate() {
        let group = g
            .name
            .clone()
            .ok_or_else(|| format!("member {i} of ParamsBlock has no name"))?;
        let gty = &module.types[g.ty];
        let TypeInner::Struct { members: inner, .. } = &gty.inner else {
            return Err(format!(
                "ParamsBlock.{group} is not a struct: {:?}",
                gty.inner
            ));
        };
        groups.push((group.clone(), gty.name.clone().unwrap_or_default()));
        for (j, m) in inner.iter().enumerate() {
            let name = m
                .name
                .as_deref()
                .ok_or_else(|| format!("member {j} of ParamsBlock.{group} has no name"))?;
            // The options group is padded by its generator, not by named
            // members; the group offsets and the block size still cover it.
            if group == "options" && name.starts_with("_pad") {
                continue;
            }
            let name = format!("{group}.{name}");
            let (array, element) = match module.types[m.ty].inner {
                TypeInner::Array {
                    size: ArraySize::Constant(n),
                    stride,
                    base,
                } => (Some((n.get(), stride)), &module.types[base].inner),
                TypeInner::Array { size, .. } => {
                    return Err(format!(
                        "ParamsBlock.{name} has a non-constant size {size:?}"
                    ))
                }
                ref inner => (None, inner),
            };
            let ty = glsl_name(element)
                .ok_or_else(|| format!("ParamsBlock.{name} has an unexpected type {element:?}"))?;
            out.push(Member {
                name,
                offset: g.offset + m.offset,
                ty,
                array,
            });
        }
    }
    Ok(Block {
        members: out,
        groups,
        span: *span,
    })
}

/// Every difference between `expected` (Rust) and `actual` (SPIR-V); empty
/// when they agree.
fn compare(expected: &Block, actual: &Block) -> Vec<String> {
    let mut diffs = Vec::new();
    let en: Vec<_> = expected.members.iter().map(|m| &m.name).collect();
    let an: Vec<_> = actual.members.iter().map(|m| &m.name).collect();
    if en != an {
        diffs.push(format!("member names differ: Rust {en:?}, SPIR-V {an:?}"));
    }
    if expected.groups != actual.groups {
        diffs.push(format!(
            "groups differ: Rust {:?}, SPIR-V {:?}",
            expected.groups, actual.groups
        ));
    }
    for e in &expected.members {
        let Some(a) = actual.members.iter().find(|a| a.name == e.name) else {
            diffs.push(format!("{}: missing from the SPIR-V block", e.name));
            continue;
        };
        if a.offset != e.offset {
            diffs.push(format!(
                "{}: offset {} in SPIR-V, {} in Rust",
                e.name, a.offset, e.offset
            ));
        }
        if a.ty != e.ty {
            diffs.push(format!(
                "{}: type {} in SPIR-V, {} in Rust",
                e.name, a.ty, e.ty
            ));
        }
        if a.array != e.array {
            diffs.push(format!(
                "{}: (array length, stride) {:?} in SPIR-V, {:?} in Rust",
                e.name, a.array, e.array
            ));
        }
    }
    if actual.span != expected.span {
        diffs.push(format!(
            "block size {} in SPIR-V, size_of::<Params>() = {}",
            actual.span, expected.span
        ));
    }
    diffs
}

/// Parses one shader with naga's SPIR-V front end (default, strict options).
fn parse(name: &str, bytes: &[u8]) -> Result<Module, String> {
    spv::parse_u8_slice(bytes, &spv::Options::default())
        .map_err(|e| format!("{name}.spv: naga SPIR-V parse error: {e}"))
}

/// The SPIR-V of shader `name` (its first variant).
fn spirv(name: &str) -> &'static [u8] {
    precast::gpu::spirv::VARIANTS
        .iter()
        .find(|(n, _, _)| *n == name)
        .unwrap_or_else(|| panic!("no shader {name:?} in spirv::VARIANTS"))
        .2
}

/// Every compiled variant as (label, bytes).
fn variants() -> Vec<(String, &'static [u8])> {
    precast::gpu::spirv::VARIANTS
        .iter()
        .map(|(n, k, b)| (format!("{n}[{k}]"), *b))
        .collect()
}

/// Parses and fully validates one shader; the error names the shader and
/// carries naga's message (with its source chain).
fn parse_and_validate(name: &str, bytes: &[u8]) -> Result<(), String> {
    let module = parse(name, bytes)?;
    let mut v = Validator::new(ValidationFlags::all(), Capabilities::all());
    v.validate(&module).map(|_| ()).map_err(|e| {
        let mut msg = format!("{name}.spv: naga validation error: {e}");
        let mut src = std::error::Error::source(&e);
        while let Some(s) = src {
            msg.push_str(&format!(": {s}"));
            src = s.source();
        }
        msg
    })
}

/// Compares the `ParamsBlock` of one shader with `Params`; the error lists
/// every difference.
fn check_layout(name: &str, bytes: &[u8]) -> Result<(), String> {
    let module = parse(name, bytes)?;
    let actual = spirv_layout(&module).map_err(|e| format!("{name}.spv: {e}"))?;
    let diffs = compare(&rust_layout(), &actual);
    if diffs.is_empty() {
        Ok(())
    } else {
        Err(diffs
            .iter()
            .map(|d| format!("{name}.spv: {d}"))
            .collect::<Vec<_>>()
            .join("\n"))
    }
}

/// The shaders the renderer loads; the compiled variants must cover exactly these.
const TESTED: [&str; 6] = [
    "adaptive",
    "attributes",
    "project",
    "raycast",
    "rmf_support",
    "scr_cells",
];

/// Guards against a shader added (or renamed) without being covered here.
#[test]
fn every_shader_is_covered() {
    let mut stems: Vec<&str> = precast::gpu::spirv::VARIANTS
        .iter()
        .map(|(n, _, _)| *n)
        .collect();
    stems.sort();
    stems.dedup();
    assert_eq!(
        stems, TESTED,
        "shader set changed: check the renderer loads each one"
    );
    // 2 volume bit depths x (2 x 2 adaptive (NONEMPTY_SCR, CAST_COLOUR) +
    // 2 R(SC) in runs (gray, colour) + 3 (SC)R layouts (cells gray only) x
    // 2 sample schedules (RAYCAST_RUNS) + 3 attribute tau/sigma formats x
    // 2 (gray, colour: ATTR_COLOUR) x 2 dispatches (ATTR_LIST)) + 3
    // RMF-support formats + 1 cell gather + 2 x 3 projections (R(SC),
    // (SC)R values, R(SC) under a pixel budget): each one a pipeline of
    // gpu::passes::pipelines (tested there), none unused.
    assert_eq!(precast::gpu::spirv::VARIANTS.len(), 58);
}

/// Guards against SPIR-V that glslang emits but that is invalid or uses
/// something outside naga's model: every variant must parse and pass naga's
/// full validation.
#[test]
fn every_variant_parses_and_validates() {
    let failures: Vec<String> = variants()
        .iter()
        .filter_map(|(n, b)| parse_and_validate(n, b).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Guards against drift between `Params` (uploaded as raw bytes) and the
/// std140 `ParamsBlock` of every variant.
#[test]
fn every_variant_params_layout() {
    let failures: Vec<String> = variants()
        .iter()
        .filter_map(|(n, b)| check_layout(n, b).err())
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Guards against the layout tests being vacuous: the comparison must report
/// a shifted offset, a wrong type, a wrong array stride, a swapped member
/// order, a wrong group type and a wrong block size when handed a deliberately wrong expectation.
#[test]
fn layout_comparison_detects_mismatches() {
    let module = parse("raycast", spirv("raycast")).unwrap_or_else(|e| panic!("{e}"));
    let actual = spirv_layout(&module).unwrap_or_else(|e| panic!("{e}"));
    let good = rust_layout();
    let d = compare(&good, &actual);
    assert!(d.is_empty(), "baseline must agree: {d:?}");

    let mut shifted = good.clone();
    let dims = shifted
        .members
        .iter_mut()
        .find(|m| m.name == "volume.dims")
        .unwrap();
    let at = dims.offset;
    dims.offset += 4;
    let d = compare(&shifted, &actual);
    let want = format!("volume.dims: offset {at} in SPIR-V, {} in Rust", at + 4);
    assert!(
        d.len() == 1 && d[0].contains(&want),
        "shifted offset not reported exactly: {d:?}"
    );

    // A float where the shader reads a uint (same offset and size: only
    // the type check sees it).
    let mut typed = good.clone();
    let bits = typed
        .members
        .iter_mut()
        .find(|m| m.name == "options.bits")
        .unwrap();
    bits.ty = "float";
    let d = compare(&typed, &actual);
    assert!(
        d.len() == 1 && d[0].contains("options.bits: type uint in SPIR-V, float in Rust"),
        "wrong type not reported exactly: {d:?}"
    );

    let mut stride = good.clone();
    let iso = stride
        .members
        .iter_mut()
        .find(|m| m.name == "transfer.iso")
        .unwrap();
    iso.array = Some((MAX_ISO, 32));
    let d = compare(&stride, &actual);
    assert!(
        d.len() == 1 && d[0].contains("transfer.iso: (array length, stride)"),
        "wrong stride not reported exactly: {d:?}"
    );

    let mut length = good.clone();
    let lights = length
        .members
        .iter_mut()
        .find(|m| m.name == "shading.lights")
        .unwrap();
    lights.array = Some((MAX_LIGHTS + 1, 16));
    let d = compare(&length, &actual);
    assert!(
        d.len() == 1 && d[0].contains("shading.lights: (array length, stride)"),
        "wrong array length not reported exactly: {d:?}"
    );

    let mut swapped = good.clone();
    swapped.members.swap(0, 1);
    let d = compare(&swapped, &actual);
    assert!(
        d.len() == 1 && d[0].contains("member names differ"),
        "swapped order not reported exactly: {d:?}"
    );

    let mut missing = good.clone();
    missing.members.pop();
    let d = compare(&missing, &actual);
    assert!(
        d.iter().any(|s| s.contains("member names differ")),
        "extra SPIR-V member not reported: {d:?}"
    );

    let mut renamed = good.clone();
    renamed.groups[1].1 = "GridParams".into();
    let d = compare(&renamed, &actual);
    assert!(
        d.len() == 1 && d[0].contains("groups differ"),
        "wrong group type not reported exactly: {d:?}"
    );

    let mut span = good.clone();
    span.span += 16;
    let d = compare(&span, &actual);
    assert!(
        d.len() == 1 && d[0].contains("block size"),
        "wrong size not reported exactly: {d:?}"
    );
}
