//! The Vulkan layer: a headless context (`context`), RAII resources
//! (`buffer`, `image`), compute pipelines (`pipeline`), timestamp queries
//! (`timer`), and one module per pass: `attributes` (the pre-pass) and
//! `raycast` (the constant-step and adaptive ray casters). `renderer` ties
//! them into `GpuRenderer`, which owns the uploaded volume and caches the
//! attribute textures across camera moves.

pub mod attributes;
pub mod buffer;
pub mod context;
pub mod error;
pub mod image;
pub mod pipeline;
pub mod raycast;
pub mod renderer;
pub mod timer;

pub use context::{Context, ContextOptions};
pub use error::GpuError;
pub use renderer::GpuRenderer;

/// SPIR-V of every shader, compiled by build.rs.
pub mod spirv {
    pub const ATTRIBUTES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/attributes.spv"));
    pub const RAYCAST: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/raycast.spv"));
    pub const ADAPTIVE: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/adaptive.spv"));
    /// (name, bytes) of every shader, for validation tests.
    pub const ALL: &[(&str, &[u8])] = &[
        ("attributes", ATTRIBUTES),
        ("raycast", RAYCAST),
        ("adaptive", ADAPTIVE),
    ];
}
