//! Settings tests use to exercise code paths a normal render takes only on
//! large inputs, or to compare variants. They are not part of a render's
//! options: a renderer starts with the defaults, which are what renders
//! use, and only tests change them (`GpuRenderer::knobs_mut`, hidden
//! from the documentation).

use super::*;

/// The test settings of a `GpuRenderer` (see the module notes).
#[derive(Clone, Debug)]
pub struct TestKnobs {
    /// Always use the adaptive variant with the (SC)R sampling path.
    pub general_adaptive: bool,
    /// Voxels per submission of the attribute pass and the cell gather
    /// (default `attributes::SLAB_VOXELS`).
    pub attribute_slab_voxels: u64,
    /// Workgroups per row of the work-list dispatch (default
    /// `layout::ATTR_LIST_ROW`; clamped by `attributes::list_row`).
    pub attribute_list_row: u32,
    /// Ray-casting tile edge instead of `raycast::tile_edge`'s (clamped to
    /// `MIN_TILE ..= MAX_TILE`).
    pub tile: Option<u32>,
    /// Whether constant-step (SC)R takes runs, instead of
    /// `raycast::takes_runs`'s choice.
    pub runs: Option<bool>,
    /// The smallest brick edge a render retried for the driver's loop
    /// limit is cut to (default [`MIN_LOOP_BRICK_EDGE`]; at least the
    /// volume's longest axis plus its ghost layers: no retry).
    pub min_loop_brick_edge: u32,
}

impl Default for TestKnobs {
    fn default() -> Self {
        TestKnobs {
            general_adaptive: false,
            attribute_slab_voxels: attributes::SLAB_VOXELS,
            attribute_list_row: crate::layout::ATTR_LIST_ROW,
            tile: None,
            runs: None,
            min_loop_brick_edge: MIN_LOOP_BRICK_EDGE,
        }
    }
}

impl GpuRenderer {
    /// The test settings, to change between renders (tests only).
    #[doc(hidden)]
    pub fn knobs_mut(&mut self) -> &mut TestKnobs {
        &mut self.knobs
    }
}
