//! Error type for the Vulkan layer.
//!
//! Every fallible GPU operation returns [`GpuResult`]. Raw `vk::Result` codes are
//! wrapped together with the name of the Vulkan call that produced them, so a
//! failure message says *what* failed, not just an error code. Device loss is
//! lifted into its own variant because callers treat it differently (nothing on
//! the device can be trusted afterwards). Call sites use the [`VkResultExt::vk`]
//! adapter: `unsafe { device.create_buffer(&info, None) }.vk("vkCreateBuffer")?`.

use ash::vk;

/// Everything that can go wrong in the GPU layer.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    #[error("Vulkan loader not found: {0}")]
    Loader(String),
    #[error("{call} failed: {result}")]
    Vk {
        call: &'static str,
        result: vk::Result,
    },
    /// One line per device: `  [index] name (type): rejected because ...`.
    #[error("no suitable Vulkan device:\n{0}")]
    NoDevice(String),
    #[error("device selection '{0}' matched no device; available:\n{1}")]
    DeviceNotFound(String, String),
    #[error("GPU memory allocation failed for {name}: {source}")]
    Alloc {
        name: String,
        #[source]
        source: gpu_allocator::AllocationError,
    },
    #[error("{what} exceeds device limit: {detail}")]
    Limit { what: String, detail: String },
    /// The driver's loop limit cut `cut` of `rays` rays short where more
    /// than 1/256 gray level could still reach their pixels, in a render
    /// whose voxel boxes were at most `edge` voxels long (`None`: whole).
    #[error(
        "the driver's loop iterations per invocation exceeds device limit: it ended {cut} of \
         {rays} rays before their last sample while more than 1/256 gray level could still \
         reach their pixels (llvmpipe stops every loop of a shader invocation after 65535 \
         iterations in all){}; a coarser step, a larger budget, or a device without such a \
         limit renders them whole",
        .edge.map_or(String::new(), |e| format!(", in bricks of at most {e} voxels a side"))
    )]
    LoopLimit {
        cut: usize,
        rays: usize,
        edge: Option<u32>,
    },
    /// The memory budget cannot hold even the smallest brick of a render.
    #[error("memory budget of {budget_mib:.2} MiB is too small: {detail}")]
    Budget { budget_mib: f64, detail: String },
    /// The host memory budget of a streamed volume (`source`) cannot hold
    /// even the smallest brick's read and upload.
    #[error("host memory budget of {budget} is too small: {detail}")]
    HostBudget { budget: String, detail: String },
    /// A Vulkan call of a pass (submission, wait) failed, e.g. out of memory.
    #[error("{pass}: {call} failed: {result}")]
    Pass {
        pass: String,
        call: &'static str,
        result: vk::Result,
    },
    #[error("GPU work '{0}' timed out")]
    Timeout(String),
    #[error("device lost during {0}")]
    DeviceLost(String),
    /// The window surface went away (e.g. the display server closed it).
    #[error("window surface lost during {0}")]
    SurfaceLost(String),
    #[error("invalid SPIR-V for {0}")]
    Spirv(String),
    /// Validation was requested but the layer (or `VK_EXT_debug_utils`) is not installed.
    #[error("Vulkan validation requested but unavailable: {0}")]
    ValidationUnavailable(String),
    /// A resource was used in a way this layer does not support (wrong data size,
    /// unmapped buffer, unsupported format, zero-sized resource, ...).
    #[error("invalid GPU resource use: {0}")]
    Usage(String),
}

/// Result alias used throughout the GPU layer.
pub type GpuResult<T> = Result<T, GpuError>;

/// Turn a raw Vulkan result code from `call` into a [`GpuError`].
///
/// `ERROR_DEVICE_LOST` becomes [`GpuError::DeviceLost`] so callers can match on it.
pub fn vk_error(call: &'static str, result: vk::Result) -> GpuError {
    if result == vk::Result::ERROR_DEVICE_LOST {
        GpuError::DeviceLost(call.to_string())
    } else {
        GpuError::Vk { call, result }
    }
}

/// Adapter so Vulkan call sites read `unsafe { ... }.vk("vkCreateBuffer")?`.
pub trait VkResultExt<T> {
    /// Map the error side to a [`GpuError`] naming `call`.
    fn vk(self, call: &'static str) -> GpuResult<T>;
}

impl<T> VkResultExt<T> for Result<T, vk::Result> {
    fn vk(self, call: &'static str) -> GpuResult<T> {
        self.map_err(|result| vk_error(call, result))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn device_lost_is_lifted() {
        let r: Result<(), vk::Result> = Err(vk::Result::ERROR_DEVICE_LOST);
        match r.vk("vkQueueSubmit") {
            Err(GpuError::DeviceLost(call)) => assert_eq!(call, "vkQueueSubmit"),
            other => panic!("unexpected {other:?}"),
        }
        let r: Result<(), vk::Result> = Err(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY);
        let msg = r.vk("vkCreateBuffer").unwrap_err().to_string();
        assert!(msg.starts_with("vkCreateBuffer failed: "), "{msg}");
    }
}
