//! The Vulkan layer: what any compute renderer on ash would need, and
//! nothing of precast's passes. Split as wgpu-hal splits its Vulkan
//! backend, so each concern has one home:
//!
//! - `instance`: the instance, its extensions and the validation
//!   messenger; `adapter`: choosing a physical device and what it offers;
//!   `context`: the logical device, queue and allocator every resource
//!   holds (`Arc<Context>`), and the memory budget; `submit`: one-shot
//!   command buffers, submitted and waited for.
//! - RAII resources: `buffer`, `image`; compute pipelines and their
//!   descriptors (`pipeline`), the on-disk pipeline cache
//!   (`pipeline_cache`); timestamp queries (`timer`).
//! - `barrier`: every pipeline barrier, each call saying which hazard it
//!   prevents; `upload`: moving bytes between host and device through
//!   staging buffers (uploads, readbacks, clears).
//! - `swapchain`: presenting frames to a window (the viewer's only need
//!   of a surface).
//! - `error`: `GpuError`, the layer's one error type.

pub mod adapter;
pub mod barrier;
pub mod buffer;
pub mod context;
pub mod error;
pub mod image;
pub mod instance;
pub mod pipeline;
pub mod pipeline_cache;
pub mod submit;
pub mod swapchain;
pub mod timer;
pub mod upload;
