//! The Vulkan layer, split as wgpu-hal splits it: the instance and its
//! validation messenger (`instance`), device selection (`adapter`), the
//! device, queue and allocator (`context`), submission (`submit`); RAII resources
//! (`buffer`, `image`), compute pipelines (`pipeline`), timestamp queries
//! (`timer`), and one module per pass: `attributes` (the pre-pass),
//! `scr_cells` (the cell gather of constant-step (SC)R) and `raycast` (the
//! constant-step and adaptive ray casters). `renderer` ties
//! them into `GpuRenderer`, which owns the uploaded volume and caches the
//! attribute textures across camera moves. `swapchain` presents frames to
//! a window for the viewer (the only module that needs a surface).

pub mod passes;
pub mod renderer;
pub mod vulkan;

pub use passes::{attributes, pipelines, raycast, scr_cells};
pub use vulkan::upload as transfer;
pub use vulkan::{
    adapter, buffer, context, error, image, instance, pipeline, pipeline_cache, submit, swapchain,
    timer,
};

pub use adapter::DeviceInfo;
pub use context::{Context, ContextOptions, WindowHandles};
pub use error::GpuError;
pub use instance::ValidationCounters;
pub use renderer::{GpuRenderer, MIN_LOOP_BRICK_EDGE};

/// SPIR-V of every shader variant, compiled by build.rs.
pub mod spirv {
    include!(concat!(env!("OUT_DIR"), "/shader_variants.rs"));

    /// The variant of shader `stem` whose defines are `key`
    /// (e.g. `"VOLUME_BITS=8,TS_FORMAT=r8"`).
    pub fn get(stem: &str, key: &str) -> Option<&'static [u8]> {
        VARIANTS
            .iter()
            .find(|(s, k, _)| *s == stem && *k == key)
            .map(|v| v.2)
    }
}
