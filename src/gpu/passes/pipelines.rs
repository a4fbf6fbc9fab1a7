//! The renderer's pipelines, each built the first time a render needs it
//! and kept for the renderer's life.
//!
//! A pipeline is one shader variant (`build.rs` compiles every variant of
//! every `.comp`) for one pass, one volume bit depth and, for the passes
//! that classify and shade, one transfer-function shape (iso-surface and
//! light counts, specialization constants 0 and 1; see
//! shaders/include/transfer.glsl). Building is the expensive part of a
//! short process on llvmpipe (its front end runs at every build, before
//! its disk cache is consulted: the attribute pass's work-list pipeline
//! alone takes most of a second), so nothing is built ahead of need: a
//! render builds the two to four pipelines it dispatches, and a later
//! render with another method, format or shape builds only what it adds.
//! Every build is timed and logged for the render's statistics.

use std::sync::Arc;

use crate::gpu::passes::{attributes, raycast, scr_cells};
use crate::gpu::spirv;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::{GpuError, GpuResult};
use crate::gpu::vulkan::pipeline::{BindingKind, ComputePipeline};
use crate::layout::{ERROR_MODEL_PIXEL, METHOD_RSC, METHOD_SCR, METHOD_SCR_CELLS};
use crate::options::RenderOptions;
use crate::params::{Blend, TexFormat};
use crate::stats::PipelineBuild;
use crate::transfer::Transfer;

/// The passes, with what selects their shader variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// `attributes.comp`, `ATTR_LIST=0`: voxel tau/sigma and the work list
    /// (`true`: of a colour table, `ATTR_COLOUR=1`).
    AttributeVoxels(TexFormat, bool),
    /// `attributes.comp`, `ATTR_LIST=1`: the listed regions' sub-samples.
    AttributeList(TexFormat, bool),
    /// `rmf_support.comp`, the attribute pass's last dispatch.
    RmfSupport(TexFormat),
    /// `raycast.comp`, constant-step R(SC) (always in runs); `colour`: a
    /// colour table's three components in one walk (`CAST_COLOUR=1`, as
    /// for the other casters).
    Rsc { colour: bool },
    /// `raycast.comp`, constant-step (SC)R: from the cell-gathered R8
    /// tau/sigma or the plain textures, in runs or not.
    Scr {
        cells: bool,
        runs: bool,
        colour: bool,
    },
    /// `adaptive.comp`; `scr_path: false` is the variant without the (SC)R
    /// sampling path, for attributes whose (SC)R regions are all empty;
    /// `mode`: what the pipeline is specialised for.
    Adaptive {
        scr_path: bool,
        colour: bool,
        mode: CastMode,
    },
    /// `project.comp`: a value projection (`blend`: MIP, or the
    /// specialization constants 8 `PROJECT_MINIP` and 9 `PROJECT_AVERAGE`)
    /// of R(SC) values or, `scr`, (SC)R ones.
    /// `pixel`: the adaptive method's, under a pixel budget
    /// (`PROJECT_PIXEL=1`, R(SC) values).
    Project {
        scr: bool,
        blend: Blend,
        pixel: bool,
    },
    /// `scr_cells.comp`, the (SC)R cell gather.
    CellGather,
}

/// What an adaptive caster pipeline is specialised for: the constants
/// `CAST_PIXEL`, `CAST_ESTIMATE` and `CAST_BRICKS` (5-7) of adaptive.comp.
/// One SPIR-V serves them all; each specialisation drops the other modes'
/// code, which lock-step devices would otherwise run masked (a render
/// builds only the one it dispatches).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CastMode {
    /// The per-pixel mode (`RenderOptions::pixel_error`); else the paper's.
    pub pixel: bool,
    /// The a posteriori estimate (`RenderOptions::estimates`, whole
    /// renders only).
    pub estimate: bool,
    /// A brick or part of a bricked render (`Params::brick` in use).
    pub bricks: bool,
}

impl CastMode {
    /// The specialisation of a render with `opts`; `bricked`: one of a
    /// bricked render's sweeps (`opts.brick`, a part, counts as well).
    pub fn of(opts: &RenderOptions, bricked: bool) -> CastMode {
        let bricks = bricked || opts.brick.is_some();
        CastMode {
            pixel: opts.error_model() == ERROR_MODEL_PIXEL,
            estimate: opts.estimates() && !bricks,
            bricks,
        }
    }

    /// The constants' (id, value) pairs.
    fn constants(self) -> [(u32, u32); 3] {
        [
            (5, self.pixel as u32),
            (6, self.estimate as u32),
            (7, self.bricks as u32),
        ]
    }
}

/// The `TS_FORMAT` variant key of a tau/sigma texture format (`colour`:
/// the RGBA one of a colour table).
fn ts_key(f: TexFormat, colour: bool) -> &'static str {
    match (f, colour) {
        (TexFormat::R8, false) => "r8",
        (TexFormat::R16, false) => "r16",
        (TexFormat::R32f, false) => "r32f",
        (TexFormat::R8, true) => "rgba8",
        (TexFormat::R16, true) => "rgba16",
        (TexFormat::R32f, true) => "rgba32f",
    }
}

/// The suffix of a colour caster's pipeline name.
fn colour_name(colour: bool) -> &'static str {
    if colour {
        ", colour"
    } else {
        ""
    }
}

impl Pass {
    /// Whether the pass classifies and shades (and so is specialised per
    /// transfer-function shape).
    pub fn shades(self) -> bool {
        matches!(
            self,
            Pass::AttributeVoxels(..)
                | Pass::AttributeList(..)
                | Pass::Rsc { .. }
                | Pass::Adaptive { .. }
        )
    }

    /// The shader and its variant's defines for `bits`-bit volumes.
    fn variant(self, bits: u8) -> (&'static str, String) {
        let b = format!("VOLUME_BITS={bits}");
        match self {
            Pass::AttributeVoxels(f, c) => (
                "attributes",
                format!(
                    "{b},TS_FORMAT={},ATTR_LIST=0,ATTR_COLOUR={}",
                    ts_key(f, c),
                    c as u32
                ),
            ),
            Pass::AttributeList(f, c) => (
                "attributes",
                format!(
                    "{b},TS_FORMAT={},ATTR_LIST=1,ATTR_COLOUR={}",
                    ts_key(f, c),
                    c as u32
                ),
            ),
            Pass::RmfSupport(f) => ("rmf_support", format!("TS_FORMAT={}", ts_key(f, false))),
            Pass::Rsc { colour } => (
                "raycast",
                format!(
                    "{b},RAYCAST_METHOD={METHOD_RSC},RAYCAST_RUNS=1,CAST_COLOUR={}",
                    colour as u32
                ),
            ),
            Pass::Scr {
                cells,
                runs,
                colour,
            } => {
                let method = if cells { METHOD_SCR_CELLS } else { METHOD_SCR };
                (
                    "raycast",
                    format!(
                        "{b},RAYCAST_METHOD={method},RAYCAST_RUNS={},CAST_COLOUR={}",
                        runs as u32, colour as u32
                    ),
                )
            }
            Pass::Adaptive {
                scr_path, colour, ..
            } => (
                "adaptive",
                format!(
                    "{b},NONEMPTY_SCR={},CAST_COLOUR={}",
                    scr_path as u32, colour as u32
                ),
            ),
            Pass::Project { scr, pixel, .. } => (
                "project",
                format!(
                    "{b},PROJECT_METHOD={},PROJECT_PIXEL={}",
                    if scr { METHOD_SCR } else { METHOD_RSC },
                    pixel as u32
                ),
            ),
            Pass::CellGather => ("scr_cells", String::new()),
        }
    }

    /// A name for the pipeline (debug names, statistics).
    pub fn name(self) -> String {
        match self {
            Pass::AttributeVoxels(f, c) => {
                format!("attributes ({f:?}{})", if c { ", colour" } else { "" })
            }
            Pass::AttributeList(f, c) => {
                format!(
                    "attributes, work list ({f:?}{})",
                    if c { ", colour" } else { "" }
                )
            }
            Pass::RmfSupport(f) => format!("rmf support ({f:?})"),
            Pass::Rsc { colour } => format!("raycast R(SC){}", colour_name(colour)),
            Pass::Scr {
                cells,
                runs,
                colour,
            } => format!(
                "raycast (SC)R{}{}{}",
                if cells { " cells" } else { "" },
                if runs { ", runs" } else { "" },
                colour_name(colour)
            ),
            Pass::Adaptive {
                scr_path,
                colour,
                mode,
            } => format!(
                "adaptive{}{}{}{}{}",
                if mode.pixel { ", per pixel" } else { "" },
                if mode.estimate { ", estimate" } else { "" },
                if mode.bricks { ", bricks" } else { "" },
                if scr_path {
                    ""
                } else {
                    " (empty (SC)R regions)"
                },
                colour_name(colour)
            ),
            Pass::Project { scr, blend, pixel } => format!(
                "project {}, {}{}",
                if scr { "(SC)R" } else { "R(SC)" },
                blend.name(),
                if pixel { ", per pixel" } else { "" }
            ),
            Pass::CellGather => String::from("(SC)R cell gather"),
        }
    }

    fn bindings(self) -> &'static [BindingKind] {
        match self {
            Pass::AttributeVoxels(..) | Pass::AttributeList(..) => attributes::BINDINGS,
            Pass::RmfSupport(_) => attributes::SUPPORT_BINDINGS,
            // The constant-step casters leave bindings 5 and 6 (attributes,
            // error bounds) unused: one layout for both casters.
            Pass::Rsc { .. } | Pass::Scr { .. } | Pass::Adaptive { .. } | Pass::Project { .. } => {
                raycast::BINDINGS
            }
            Pass::CellGather => scr_cells::BINDINGS,
        }
    }
}

/// A pass and, for passes that shade, the shape of the transfer function
/// it is specialised for (zeros otherwise): iso surfaces, lights, and a
/// table's scalar opacity, gradient opacity and colour points (the
/// specialisation constants 0 ..= 4 of `transfer.glsl`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PipelineKey {
    pub pass: Pass,
    pub shape: [u32; 5],
}

impl PipelineKey {
    /// The pipeline of `pass` for rendering with `tf`.
    pub fn new(pass: Pass, tf: &Transfer) -> PipelineKey {
        let shape = if pass.shades() { tf.shape() } else { [0; 5] };
        PipelineKey { pass, shape }
    }
}

/// The pipelines built so far for one volume bit depth.
pub struct Pipelines {
    bits: u8,
    built: Vec<(PipelineKey, ComputePipeline)>,
    /// Builds not yet reported (`take_log`).
    log: Vec<PipelineBuild>,
}

impl Pipelines {
    pub fn new(bits: u8) -> Pipelines {
        Pipelines {
            bits,
            built: Vec::new(),
            log: Vec::new(),
        }
    }

    /// Builds the pipeline for `key` unless it is built.
    pub fn ensure(&mut self, ctx: &Arc<Context>, key: PipelineKey) -> GpuResult<()> {
        if self.built.iter().any(|(k, _)| *k == key) {
            return Ok(());
        }
        let (stem, defines) = key.pass.variant(self.bits);
        let code = spirv::get(stem, &defines)
            .ok_or_else(|| GpuError::Spirv(format!("{stem} [{defines}] was not built")))?;
        let mut spec: Vec<(u32, u32)> = Vec::new();
        if key.pass.shades() {
            spec.extend((0..5).map(|i| (i, key.shape[i as usize])));
        }
        if let Pass::Adaptive { mode, .. } = key.pass {
            spec.extend(mode.constants());
        }
        if let Pass::Project { blend, .. } = key.pass {
            spec.push((8, u32::from(blend == Blend::Minip)));
            spec.push((9, u32::from(blend == Blend::Average)));
        }
        let pipeline =
            ComputePipeline::new(ctx, &key.pass.name(), code, key.pass.bindings(), &spec)?;
        self.log.push(PipelineBuild {
            name: pipeline.name().to_string(),
            ms: pipeline.build_ms(),
        });
        self.built.push((key, pipeline));
        Ok(())
    }

    /// The pipeline for `key`, which [`ensure`](Self::ensure) built.
    pub fn get(&self, key: PipelineKey) -> GpuResult<&ComputePipeline> {
        self.built
            .iter()
            .find(|(k, _)| *k == key)
            .map(|(_, p)| p)
            .ok_or_else(|| {
                GpuError::Usage(format!(
                    "pipeline {} used before it was built",
                    key.pass.name()
                ))
            })
    }

    /// The builds since the last call, oldest first.
    pub fn take_log(&mut self) -> Vec<PipelineBuild> {
        std::mem::take(&mut self.log)
    }

    /// How many pipelines are built.
    pub fn len(&self) -> usize {
        self.built.len()
    }

    pub fn is_empty(&self) -> bool {
        self.built.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The specialisation follows the options the way the shader's old
    /// uniform tests did: the per-pixel mode from `pixel_error`, the
    /// estimate only in whole per-pixel renders that ask for it or refine,
    /// bricks for a part (`opts.brick`) or a bricked sweep. A pipeline
    /// specialised wrongly would drop code the render needs, so each case
    /// is pinned.
    #[test]
    fn cast_mode_follows_the_options() {
        let paper = RenderOptions {
            method: crate::params::Method::Adaptive,
            ..RenderOptions::default()
        };
        let m = CastMode::of(&paper, false);
        assert_eq!(m, CastMode::default());
        // E_b and an estimate asked for do not make the paper's mode per pixel.
        let asked = RenderOptions {
            estimate: true,
            ..paper.clone()
        };
        assert_eq!(CastMode::of(&asked, false), CastMode::default());
        let pixel = RenderOptions {
            pixel_error: Some(1.0),
            ..paper.clone()
        };
        let of = |o: &RenderOptions, b| CastMode::of(o, b);
        let mode = |pixel, estimate, bricks| CastMode {
            pixel,
            estimate,
            bricks,
        };
        assert_eq!(of(&pixel, false), mode(true, false, false));
        assert_eq!(of(&pixel, true), mode(true, false, true));
        let estimating = RenderOptions {
            estimate: true,
            ..pixel.clone()
        };
        assert_eq!(of(&estimating, false), mode(true, true, false));
        // A bricked sweep makes no estimate (bricks keep the bound only).
        assert_eq!(of(&estimating, true), mode(true, false, true));
        let refined = RenderOptions {
            refine: 3.0,
            ..pixel.clone()
        };
        assert_eq!(of(&refined, false), mode(true, true, false));
        let part = RenderOptions {
            brick: Some(crate::brick::Brick::whole([8, 8, 8])),
            ..estimating.clone()
        };
        assert_eq!(of(&part, false), mode(true, false, true));
        // The constants' ids are those of adaptive.comp.
        let src = include_str!("../../../shaders/adaptive.comp");
        for (id, name) in [(5, "CAST_PIXEL"), (6, "CAST_ESTIMATE"), (7, "CAST_BRICKS")] {
            let decl = format!("layout(constant_id = {id}) const bool {name}");
            assert!(src.contains(&decl), "adaptive.comp lacks `{decl}`");
        }
        let ids: Vec<u32> = mode(true, true, true)
            .constants()
            .iter()
            .map(|c| c.0)
            .collect();
        assert_eq!(ids, [5, 6, 7]);
    }

    /// Every pass's variant exists for both bit depths and every format:
    /// a renamed define cannot leave a pipeline that fails only when a
    /// render first needs it.
    #[test]
    fn every_variant_was_built() {
        let formats = [TexFormat::R8, TexFormat::R16, TexFormat::R32f];
        let mut passes = vec![Pass::CellGather];
        for f in formats {
            passes.push(Pass::RmfSupport(f));
            for c in [false, true] {
                passes.extend([Pass::AttributeVoxels(f, c), Pass::AttributeList(f, c)]);
            }
        }
        for colour in [false, true] {
            passes.push(Pass::Rsc { colour });
            for cells in [false, true] {
                // (A colour table's (SC)R reads the RGBA texture, not cells.)
                if !(cells && colour) {
                    for runs in [false, true] {
                        passes.push(Pass::Scr {
                            cells,
                            runs,
                            colour,
                        });
                    }
                }
                passes.push(Pass::Adaptive {
                    scr_path: cells,
                    colour,
                    mode: CastMode::default(),
                });
            }
        }
        for (scr, pixel) in [(false, false), (true, false), (false, true)] {
            passes.push(Pass::Project {
                scr,
                blend: Blend::Mip,
                pixel,
            });
        }
        for bits in [8, 16] {
            for p in &passes {
                let (stem, key) = p.variant(bits);
                assert!(spirv::get(stem, &key).is_some(), "{stem} [{key}] missing");
            }
        }
    }
}
