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

use crate::gpu::context::Context;
use crate::gpu::error::{GpuError, GpuResult};
use crate::gpu::pipeline::{BindingKind, ComputePipeline};
use crate::gpu::{attributes, raycast, scr_cells, spirv};
use crate::layout::{METHOD_RSC, METHOD_SCR, METHOD_SCR_CELLS};
use crate::params::TexFormat;
use crate::stats::PipelineBuild;
use crate::transfer::Transfer;

/// The passes, with what selects their shader variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// `attributes.comp`, `ATTR_LIST=0`: voxel tau/sigma and the work list.
    AttributeVoxels(TexFormat),
    /// `attributes.comp`, `ATTR_LIST=1`: the listed regions' sub-samples.
    AttributeList(TexFormat),
    /// `rmf_support.comp`, the attribute pass's last dispatch.
    RmfSupport(TexFormat),
    /// `raycast.comp`, constant-step R(SC) (always in runs).
    Rsc,
    /// `raycast.comp`, constant-step (SC)R: from the cell-gathered R8
    /// tau/sigma or the plain textures, in runs or not.
    Scr { cells: bool, runs: bool },
    /// `adaptive.comp`; `scr_path: false` is the variant without the (SC)R
    /// sampling path, for attributes whose (SC)R regions are all empty.
    Adaptive { scr_path: bool },
    /// `scr_cells.comp`, the (SC)R cell gather.
    CellGather,
}

/// The `TS_FORMAT` variant key of a tau/sigma texture format.
fn ts_key(f: TexFormat) -> &'static str {
    match f {
        TexFormat::R8 => "r8",
        TexFormat::R16 => "r16",
        TexFormat::R32f => "r32f",
    }
}

impl Pass {
    /// Whether the pass classifies and shades (and so is specialised per
    /// transfer-function shape).
    pub fn shades(self) -> bool {
        matches!(
            self,
            Pass::AttributeVoxels(_) | Pass::AttributeList(_) | Pass::Rsc | Pass::Adaptive { .. }
        )
    }

    /// The shader and its variant's defines for `bits`-bit volumes.
    fn variant(self, bits: u8) -> (&'static str, String) {
        let b = format!("VOLUME_BITS={bits}");
        match self {
            Pass::AttributeVoxels(f) => (
                "attributes",
                format!("{b},TS_FORMAT={},ATTR_LIST=0", ts_key(f)),
            ),
            Pass::AttributeList(f) => (
                "attributes",
                format!("{b},TS_FORMAT={},ATTR_LIST=1", ts_key(f)),
            ),
            Pass::RmfSupport(f) => ("rmf_support", format!("TS_FORMAT={}", ts_key(f))),
            Pass::Rsc => (
                "raycast",
                format!("{b},RAYCAST_METHOD={METHOD_RSC},RAYCAST_RUNS=1"),
            ),
            Pass::Scr { cells, runs } => {
                let method = if cells { METHOD_SCR_CELLS } else { METHOD_SCR };
                (
                    "raycast",
                    format!("{b},RAYCAST_METHOD={method},RAYCAST_RUNS={}", runs as u32),
                )
            }
            Pass::Adaptive { scr_path } => {
                ("adaptive", format!("{b},NONEMPTY_SCR={}", scr_path as u32))
            }
            Pass::CellGather => ("scr_cells", String::new()),
        }
    }

    /// A name for the pipeline (debug names, statistics).
    pub fn name(self) -> String {
        match self {
            Pass::AttributeVoxels(f) => format!("attributes ({f:?})"),
            Pass::AttributeList(f) => format!("attributes, work list ({f:?})"),
            Pass::RmfSupport(f) => format!("rmf support ({f:?})"),
            Pass::Rsc => String::from("raycast R(SC)"),
            Pass::Scr { cells, runs } => format!(
                "raycast (SC)R{}{}",
                if cells { " cells" } else { "" },
                if runs { ", runs" } else { "" }
            ),
            Pass::Adaptive { scr_path: true } => String::from("adaptive"),
            Pass::Adaptive { scr_path: false } => String::from("adaptive (empty (SC)R regions)"),
            Pass::CellGather => String::from("(SC)R cell gather"),
        }
    }

    fn bindings(self) -> &'static [BindingKind] {
        match self {
            Pass::AttributeVoxels(_) | Pass::AttributeList(_) => attributes::BINDINGS,
            Pass::RmfSupport(_) => attributes::SUPPORT_BINDINGS,
            // The constant-step casters leave bindings 5 and 6 (attributes,
            // error bounds) unused: one layout for both casters.
            Pass::Rsc | Pass::Scr { .. } | Pass::Adaptive { .. } => raycast::BINDINGS,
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
        let shape: Vec<(u32, u32)> = (0..5).map(|i| (i, key.shape[i as usize])).collect();
        let spec: &[(u32, u32)] = if key.pass.shades() { &shape } else { &[] };
        let pipeline =
            ComputePipeline::new(ctx, &key.pass.name(), code, key.pass.bindings(), spec)?;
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

    /// Every pass's variant exists for both bit depths and every format:
    /// a renamed define cannot leave a pipeline that fails only when a
    /// render first needs it.
    #[test]
    fn every_variant_was_built() {
        let formats = [TexFormat::R8, TexFormat::R16, TexFormat::R32f];
        let mut passes = vec![Pass::Rsc, Pass::CellGather];
        for f in formats {
            passes.extend([
                Pass::AttributeVoxels(f),
                Pass::AttributeList(f),
                Pass::RmfSupport(f),
            ]);
        }
        for cells in [false, true] {
            for runs in [false, true] {
                passes.push(Pass::Scr { cells, runs });
            }
            passes.push(Pass::Adaptive { scr_path: cells });
        }
        for bits in [8, 16] {
            for p in &passes {
                let (stem, key) = p.variant(bits);
                assert!(spirv::get(stem, &key).is_some(), "{stem} [{key}] missing");
            }
        }
    }
}
