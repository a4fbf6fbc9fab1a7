pub mod attributes;
pub mod pipelines;
pub mod raycast;
pub mod scr_cells;
