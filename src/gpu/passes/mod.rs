//! The compute passes, one module per shader family, each a function
//! that binds its inputs, records its dispatches (in slabs or tiles, so
//! that no submission runs long) with the barriers between them, and
//! returns its images: `attributes` (the pre-pass and its RMF support
//! check, `shaders/attributes.comp` and `shaders/rmf_support.comp`),
//! `scr_cells` (the cell gather of constant-step (SC)R) and `raycast`
//! (the constant-step and adaptive ray casters). `pipelines` builds the
//! pipeline each pass needs on first use. The passes hold no state: the
//! renderer owns the images they make and decides when to run them.

pub mod attributes;
pub mod pipelines;
pub mod raycast;
pub mod scr_cells;
