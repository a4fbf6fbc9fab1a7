//! The GPU backend, in three layers:
//!
//! - `vulkan`: the device layer, split as wgpu-hal splits its Vulkan
//!   backend (instance, adapter, device, commands) plus RAII resources,
//!   compute pipelines, barriers and uploads, timestamps and the
//!   swapchain. It knows nothing of volumes or shaders' meanings.
//! - `passes`: one module per compute pass (`attributes`, its RMF support
//!   check included; `scr_cells`; `raycast`), each recording its
//!   dispatches and barriers on the `vulkan` layer, and `pipelines`, the
//!   pipelines they use built on first use.
//! - `renderer`: `GpuRenderer`, which owns the uploaded volume, runs the
//!   passes for a render and caches their textures across camera moves.
//!
//! The names other modules use are re-exported here.

pub mod passes;
pub mod renderer;
pub mod vulkan;

pub use renderer::{GpuRenderer, MIN_LOOP_BRICK_EDGE};
pub use vulkan::adapter::DeviceInfo;
pub use vulkan::context::{Context, ContextOptions, WindowHandles};
pub use vulkan::error::GpuError;
pub use vulkan::instance::ValidationCounters;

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
