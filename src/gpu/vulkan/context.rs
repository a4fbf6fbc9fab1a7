//! The Vulkan device: the shared [`Context`] (logical device, one compute
//! queue, the memory allocator and the device-memory budget), built from an
//! instance (`gpu::vulkan::instance`) and a selected physical device
//! (`gpu::vulkan::adapter`); submission lives in `gpu::vulkan::submit`.
//!
//! Shape and reasons:
//! * `Context` is always handed out as `Arc<Context>`; every RAII wrapper holds a
//!   clone, so the device is destroyed only after the last object made from it.
//! * Ownership of the raw instance and device lives in two small owner
//!   structs whose `Drop` destroys them. `Context::new` can therefore fail at any
//!   step without leaking, and field drop order (allocator, then device, then
//!   messenger/instance, then the validation counters) is encoded in the struct.

use std::ffi::{c_char, CString};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use ash::vk;
use gpu_allocator::vulkan::{
    Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
};
use gpu_allocator::{AllocationError, AllocationSizes, AllocatorDebugSettings, MemoryLocation};

use crate::gpu::vulkan::adapter::{device_lines, evaluate_all, select, DeviceInfo};
use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};
use crate::gpu::vulkan::instance::{
    create_instance, has_extension, version_string, InstanceOwner, ValidationCounters,
};
use crate::gpu::vulkan::pipeline_cache::{CacheKey, CacheSetting, CacheStatus, PipelineCache};
use crate::gpu::vulkan::submit::Orphan;

const MIB: u64 = 1024 * 1024;

/// How to create a [`Context`].
#[derive(Clone, Debug, Default)]
pub struct ContextOptions {
    /// `None`: automatic (discrete > integrated > virtual > CPU). `Some(s)`: an
    /// enumeration index if `s` parses as one, else a case-insensitive substring
    /// of the device name.
    pub device: Option<String>,
    /// Enable `VK_LAYER_KHRONOS_validation` plus a debug-utils messenger.
    pub validation: bool,
    /// Present to this window: the instance gets the platform's surface
    /// extensions, the context owns a `VkSurfaceKHR` for it, only devices
    /// whose compute queue family can present to it are usable, and the
    /// device gets `VK_KHR_swapchain`. `None` (the default) is headless.
    pub window: Option<WindowHandles>,
    /// Where the persistent pipeline cache lives (default: off;
    /// [`ContextOptions::from_env`] uses the user's cache folder).
    pub pipeline_cache: CacheSetting,
}

/// The raw handles of a window to present to (from `raw-window-handle`).
/// The window must outlive the [`Context`] made with it.
#[derive(Clone, Copy, Debug)]
pub struct WindowHandles {
    pub display: raw_window_handle::RawDisplayHandle,
    pub window: raw_window_handle::RawWindowHandle,
}

impl ContextOptions {
    /// Options with the given device selection; validation is on when the
    /// environment variable `PRECAST_VALIDATE` is `1` (or `true`/`yes`/`on`);
    /// the pipeline cache as [`CacheSetting::from_env`] says.
    pub fn from_env(device: Option<String>) -> Self {
        let validation = std::env::var("PRECAST_VALIDATE")
            .map(|v| {
                matches!(
                    v.trim().to_ascii_lowercase().as_str(),
                    "1" | "true" | "yes" | "on"
                )
            })
            .unwrap_or(false);
        ContextOptions {
            device,
            validation,
            window: None,
            pipeline_cache: CacheSetting::from_env(),
        }
    }
}

/// Lock a mutex, recovering the data if another thread panicked while holding it
/// (the guarded data here are plain handles/counters that stay consistent).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Owns the logical device; destroyed after everything else in `Context`.
struct DeviceOwner {
    pub(crate) device: ash::Device,
}

impl Drop for DeviceOwner {
    fn drop(&mut self) {
        // SAFETY: Context's Drop waited for idle and dropped the allocator and all
        // deferred objects; every other child holds an Arc<Context>, so none is alive.
        unsafe { self.device.destroy_device(None) };
    }
}

/// The shared Vulkan context. Create with [`Context::new`]; share as `Arc<Context>`.
pub struct Context {
    /// Destroyed in `Drop::drop`, after it is saved.
    pipeline_cache: PipelineCache,
    // Field order is drop order after `Drop::drop` ran: device, then instance.
    allocator: Mutex<Option<Allocator>>,
    pub(crate) orphans: Mutex<Vec<Orphan>>,
    pub(crate) queue_lock: Mutex<()>,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    physical_device: vk::PhysicalDevice,
    pub(crate) properties: vk::PhysicalDeviceProperties,
    max_allocation_size: u64,
    /// Size of the largest DEVICE_LOCAL memory heap.
    device_local_bytes: u64,
    /// A smaller device-memory budget set with [`Context::limit_device_memory`].
    budget_override: Mutex<Option<u64>>,
    /// Bytes allocated now and the most since [`Context::reset_peak`]
    /// (allocation sizes, as the allocator reports them).
    live_bytes: Mutex<(u64, u64)>,
    /// The pass during which the device was lost, if it was.
    pub(crate) lost: Mutex<Option<String>>,
    /// A fault to report from the next submission of a matching pass
    /// ([`Context::inject_fault`]).
    pub(crate) injected: Mutex<Option<(String, vk::Result)>>,
    timestamp_valid_bits: u32,
    device_name: String,
    driver: String,
    debug_utils_device: Option<ash::ext::debug_utils::Device>,
    dev: DeviceOwner,
    inst: InstanceOwner,
}

impl Context {
    /// Load Vulkan, pick a device per `opts`, create the device, queue and allocator.
    pub fn new(opts: &ContextOptions) -> GpuResult<Arc<Context>> {
        let inst = create_instance(opts.validation, opts.window.as_ref())?;
        let mut candidates = evaluate_all(&inst)?;
        if let Some(sl) = &inst.surface_loader {
            for c in candidates.iter_mut().filter(|c| c.info.usable) {
                // SAFETY: live physical device, family index from its list, live surface.
                let present = unsafe {
                    sl.get_physical_device_surface_support(
                        c.physical_device,
                        c.queue_family,
                        inst.surface,
                    )
                }
                .unwrap_or(false);
                let reason = if !present {
                    Some("its compute queue family cannot present to the window")
                } else if !has_extension(&c.extensions, ash::khr::swapchain::NAME) {
                    Some("it lacks VK_KHR_swapchain")
                } else {
                    None
                };
                if let Some(r) = reason {
                    c.info.usable = false;
                    c.info.reason = Some(r.to_string());
                }
            }
        }
        let chosen = select(&candidates, opts.device.as_deref())?;
        let Some(cand) = candidates.iter().find(|c| c.info.index == chosen) else {
            return Err(GpuError::NoDevice(device_lines(
                candidates.iter().map(|c| &c.info),
            )));
        };
        let pd = cand.physical_device;

        // SAFETY: pd belongs to this live instance.
        let supported = unsafe { inst.instance.get_physical_device_features(pd) };
        // Extended storage formats are required (checked in evaluate_device);
        // the without-format features are optional conveniences.
        let features = vk::PhysicalDeviceFeatures {
            shader_storage_image_write_without_format: supported
                .shader_storage_image_write_without_format,
            shader_storage_image_read_without_format: supported
                .shader_storage_image_read_without_format,
            shader_storage_image_extended_formats: supported.shader_storage_image_extended_formats,
            ..Default::default()
        };

        let mut device_exts: Vec<*const c_char> = Vec::new();
        // Required by the spec whenever a (portability) device advertises it.
        if has_extension(&cand.extensions, ash::khr::portability_subset::NAME) {
            device_exts.push(ash::khr::portability_subset::NAME.as_ptr());
        }
        if inst.surface_loader.is_some() {
            device_exts.push(ash::khr::swapchain::NAME.as_ptr());
        }
        let priorities = [1.0f32];
        let queue_infos = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(cand.queue_family)
            .queue_priorities(&priorities)];
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_infos)
            .enabled_extension_names(&device_exts)
            .enabled_features(&features);
        // SAFETY: the create info only references locals that outlive the call;
        // the queue family index was taken from this device's family list.
        let device =
            unsafe { inst.instance.create_device(pd, &device_info, None) }.vk("vkCreateDevice")?;
        let dev = DeviceOwner { device };
        // SAFETY: one queue of this family was requested at device creation.
        let queue = unsafe { dev.device.get_device_queue(cand.queue_family, 0) };
        let debug_utils_device = inst
            .debug_utils
            .as_ref()
            .map(|_| ash::ext::debug_utils::Device::new(&inst.instance, &dev.device));

        let mut debug_settings = AllocatorDebugSettings::default();
        // gpu-allocator reports leaks through `log`, which precast does not wire up;
        // RAII wrappers holding Arc<Context> make leaks structurally impossible.
        debug_settings.log_leaks_on_shutdown = false;
        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: inst.instance.clone(),
            device: dev.device.clone(),
            physical_device: pd,
            debug_settings,
            buffer_device_address: false,
            // Start small (test volumes are tiny) and grow for big volumes.
            allocation_sizes: AllocationSizes::new(16 * MIB, 16 * MIB)
                .with_max_device_memblock_size(256 * MIB)
                .with_max_host_memblock_size(64 * MIB),
        })
        .map_err(|source| GpuError::Alloc {
            name: String::from("allocator"),
            source,
        })?;

        // SAFETY: pd belongs to this live instance.
        let memory = unsafe { inst.instance.get_physical_device_memory_properties(pd) };
        let device_local_bytes = memory.memory_heaps[..memory.memory_heap_count as usize]
            .iter()
            .filter(|h| h.flags.contains(vk::MemoryHeapFlags::DEVICE_LOCAL))
            .map(|h| h.size)
            .max()
            .unwrap_or(0);
        // Last: nothing below can fail, so the cache cannot leak.
        let pipeline_cache = PipelineCache::new(
            &dev.device,
            &opts.pipeline_cache,
            CacheKey::of(&cand.properties),
        )?;
        let ctx = Context {
            pipeline_cache,
            allocator: Mutex::new(Some(allocator)),
            orphans: Mutex::new(Vec::new()),
            queue_lock: Mutex::new(()),
            queue,
            queue_family: cand.queue_family,
            physical_device: pd,
            properties: cand.properties,
            max_allocation_size: cand.max_allocation_size,
            device_local_bytes,
            budget_override: Mutex::new(None),
            live_bytes: Mutex::new((0, 0)),
            lost: Mutex::new(None),
            injected: Mutex::new(None),
            timestamp_valid_bits: cand.timestamp_valid_bits,
            device_name: cand.info.name.clone(),
            driver: cand.info.driver.clone(),
            debug_utils_device,
            dev,
            inst,
        };
        // Test hook for the fault paths of whole programs (the viewer, the
        // CLI): PRECAST_INJECT_FAULT=PASS=FAULT, FAULT one of device-lost,
        // out-of-memory, surface-lost; see `inject_fault`.
        if let Ok(spec) = std::env::var("PRECAST_INJECT_FAULT") {
            if let Some((pass, fault)) = spec.split_once('=') {
                let r = match fault.trim() {
                    "device-lost" => Some(vk::Result::ERROR_DEVICE_LOST),
                    "out-of-memory" => Some(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY),
                    "surface-lost" => Some(vk::Result::ERROR_SURFACE_LOST_KHR),
                    _ => None,
                };
                if let Some(r) = r {
                    ctx.inject_fault(pass.trim(), r);
                }
            }
        }
        ctx.set_name(ctx.dev.device.handle(), "precast device");
        ctx.set_name(queue, "precast compute queue");
        Ok(Arc::new(ctx))
    }

    /// The window surface and its instance-level loader (windowed contexts).
    pub fn surface(&self) -> Option<(vk::SurfaceKHR, &ash::khr::surface::Instance)> {
        self.inst
            .surface_loader
            .as_ref()
            .map(|l| (self.inst.surface, l))
    }

    /// The queue every pass (and presentation) is submitted to, with the
    /// lock that serialises access to it.
    pub fn queue(&self) -> (vk::Queue, &Mutex<()>) {
        (self.queue, &self.queue_lock)
    }

    /// Every physical device with its usability verdict (for `precast info`).
    pub fn list_devices() -> GpuResult<Vec<DeviceInfo>> {
        let inst = create_instance(false, None)?;
        Ok(evaluate_all(&inst)?.into_iter().map(|c| c.info).collect())
    }

    pub fn device(&self) -> &ash::Device {
        &self.dev.device
    }

    pub fn instance(&self) -> &ash::Instance {
        &self.inst.instance
    }

    pub fn physical_device(&self) -> vk::PhysicalDevice {
        self.physical_device
    }

    pub fn queue_family_index(&self) -> u32 {
        self.queue_family
    }

    /// The pipeline cache every pipeline is created through.
    pub fn pipeline_cache(&self) -> vk::PipelineCache {
        self.pipeline_cache.raw
    }

    /// What became of the persistent pipeline-cache file.
    pub fn pipeline_cache_status(&self) -> &CacheStatus {
        self.pipeline_cache.status()
    }

    /// The persistent pipeline-cache file (`None`: off).
    pub fn pipeline_cache_file(&self) -> Option<&std::path::Path> {
        self.pipeline_cache.file()
    }

    /// Notes that a pipeline was created (the cache is saved at drop).
    pub(crate) fn pipeline_created(&self) {
        self.pipeline_cache.touch();
    }

    pub fn device_name(&self) -> &str {
        &self.device_name
    }

    /// Driver name and info, e.g. `llvmpipe / Mesa 22.3.6 (LLVM 15.0.6)`.
    pub fn driver_info(&self) -> &str {
        &self.driver
    }

    /// Vulkan version reported by the device, e.g. `1.3.230`.
    pub fn api_version(&self) -> String {
        version_string(self.properties.api_version)
    }

    /// Whether the device is a CPU implementation (llvmpipe): it has no
    /// display watchdog, and it pays for each dispatch (`gpu::passes::raycast`'s
    /// tiles and `gpu::vulkan::submit`'s fence timeout take both into account).
    pub fn is_cpu(&self) -> bool {
        self.properties.device_type == vk::PhysicalDeviceType::CPU
    }

    pub fn limits(&self) -> &vk::PhysicalDeviceLimits {
        &self.properties.limits
    }

    /// `maxMemoryAllocationSize` (Vulkan 1.1); `u64::MAX` if the device did not say.
    pub fn max_allocation_size(&self) -> u64 {
        self.max_allocation_size
    }

    /// Nanoseconds per timestamp tick.
    pub fn timestamp_period_ns(&self) -> f64 {
        f64::from(self.properties.limits.timestamp_period)
    }

    /// `timestampValidBits` of the compute queue family (0 = no timestamps).
    pub fn timestamp_valid_bits(&self) -> u32 {
        self.timestamp_valid_bits
    }

    pub fn supports_timestamps(&self) -> bool {
        self.timestamp_valid_bits > 0 && self.properties.limits.timestamp_period > 0.0
    }

    pub fn validation_enabled(&self) -> bool {
        self.inst.validation.is_some()
    }

    /// ERROR-severity validation messages since creation (loader messages excluded).
    pub fn validation_errors(&self) -> u32 {
        self.validation_counters().map_or(0, |v| v.errors())
    }

    /// WARNING-severity validation messages since creation (loader messages excluded).
    pub fn validation_warnings(&self) -> u32 {
        self.validation_counters().map_or(0, |v| v.warnings())
    }

    /// The first (at most 100) ERROR/WARNING texts, for test failure output.
    pub fn validation_messages(&self) -> Vec<String> {
        self.validation_counters()
            .map(|v| v.messages())
            .unwrap_or_default()
    }

    /// Counters that outlive the context (`None` without validation).
    pub fn validation_counters(&self) -> Option<ValidationCounters> {
        self.inst.validation.clone().map(ValidationCounters)
    }

    /// Give a Vulkan object a debug name (shown by validation and tools); no-op
    /// without `VK_EXT_debug_utils`. Interior NULs in `name` are replaced.
    pub fn set_name<H: vk::Handle>(&self, handle: H, name: &str) {
        let Some(du) = &self.debug_utils_device else {
            return;
        };
        let Ok(cname) = CString::new(name.replace('\0', "?")) else {
            return;
        };
        let info = vk::DebugUtilsObjectNameInfoEXT::default()
            .object_handle(handle)
            .object_name(&cname);
        // SAFETY: debug utils is enabled on the instance, the handle belongs to
        // this device (callers pass objects they just created), and the name
        // string outlives the call. Naming failures are harmless and ignored.
        let _ = unsafe { du.set_debug_utils_object_name(&info) };
    }

    /// Sub-allocate device memory through gpu-allocator.
    pub fn allocate(
        &self,
        name: &str,
        requirements: vk::MemoryRequirements,
        location: MemoryLocation,
        linear: bool,
    ) -> GpuResult<Allocation> {
        if requirements.size > self.max_allocation_size {
            return Err(GpuError::Limit {
                what: format!("memory for {name}"),
                detail: format!(
                    "{} bytes requested, maxMemoryAllocationSize is {} bytes",
                    requirements.size, self.max_allocation_size
                ),
            });
        }
        let mut guard = lock(&self.allocator);
        let Some(allocator) = guard.as_mut() else {
            return Err(GpuError::Alloc {
                name: name.to_string(),
                source: AllocationError::Internal(String::from("allocator already shut down")),
            });
        };
        let a = allocator
            .allocate(&AllocationCreateDesc {
                name,
                requirements,
                location,
                linear,
                allocation_scheme: AllocationScheme::GpuAllocatorManaged,
            })
            .map_err(|source| GpuError::Alloc {
                name: name.to_string(),
                source,
            })?;
        let mut live = lock(&self.live_bytes);
        live.0 += a.size();
        live.1 = live.1.max(live.0);
        Ok(a)
    }

    /// The most bytes allocated at once since the last call (and starts
    /// the next count from what is allocated now).
    pub fn reset_peak(&self) -> u64 {
        let mut live = lock(&self.live_bytes);
        let peak = live.1;
        live.1 = live.0;
        peak
    }

    /// Return an allocation to the allocator (the resource using it must be destroyed).
    pub fn free(&self, allocation: Allocation) {
        let size = allocation.size();
        let mut guard = lock(&self.allocator);
        if let Some(allocator) = guard.as_mut() {
            let mut live = lock(&self.live_bytes);
            live.0 = live.0.saturating_sub(size);
            drop(live);
            if let Err(e) = allocator.free(allocation) {
                eprintln!("[precast gpu] freeing GPU memory failed: {e}");
            }
        }
    }

    /// Bytes currently handed out by the allocator (for memory tables).
    pub fn allocated_bytes(&self) -> u64 {
        lock(&self.allocator)
            .as_ref()
            .map_or(0, |a| a.generate_report().total_allocated_bytes)
    }

    /// Size of the largest device-local memory heap, or the smaller budget
    /// set by [`Context::limit_device_memory`].
    pub fn device_memory_budget(&self) -> u64 {
        lock(&self.budget_override).unwrap_or(self.device_local_bytes)
    }

    /// Caps the device memory precast will plan to use (e.g. to leave room
    /// for other applications; tests use it to exercise the refusal).
    pub fn limit_device_memory(&self, bytes: u64) {
        *lock(&self.budget_override) = Some(bytes.min(self.device_local_bytes));
    }

    /// Refuses, before anything is allocated, a request for `bytes` of device
    /// memory (for `what`) that cannot fit next to what is already in use:
    /// the error gives the numbers, so a too-large volume fails fast with a
    /// message instead of an allocation failure half way through a pass.
    pub fn check_memory(&self, what: &str, bytes: u64) -> GpuResult<()> {
        check_budget(
            what,
            bytes,
            self.allocated_bytes(),
            self.device_memory_budget(),
        )
    }
}

impl Drop for Context {
    fn drop(&mut self) {
        let d = &self.dev.device;
        // SAFETY: no other thread can use the context any more (we are in its
        // Drop); waiting for idle makes destroying everything below legal.
        // Errors (device lost) are ignored: destruction is still allowed.
        let _ = unsafe { d.device_wait_idle() };
        for o in lock(&self.orphans).drain(..) {
            // SAFETY: the device is idle, so the deferred objects are unused.
            unsafe {
                d.destroy_fence(o.fence, None);
                d.destroy_command_pool(o.pool, None);
            }
        }
        if let Err(e) = self.pipeline_cache.save(d) {
            eprintln!("[precast gpu] pipeline cache not saved: {e}");
        }
        self.pipeline_cache.destroy(d);
        // Free all memory blocks while the device still exists.
        drop(lock(&self.allocator).take());
        // `dev` then `inst` are dropped by field order: device, messenger, instance.
    }
}

/// The budget rule of [`Context::check_memory`], separate so that it can be
/// tested with any numbers.
pub fn check_budget(what: &str, bytes: u64, in_use: u64, budget: u64) -> GpuResult<()> {
    if in_use
        .checked_add(bytes)
        .is_some_and(|total| total <= budget)
    {
        return Ok(());
    }
    let mib = |b: u64| b as f64 / MIB as f64;
    Err(GpuError::Limit {
        what: what.to_string(),
        detail: format!(
            "it needs {:.1} MiB of device memory, {:.1} MiB are in use and the \
             device-local budget is {:.1} MiB",
            mib(bytes),
            mib(in_use),
            mib(budget)
        ),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn budget_rule() {
        assert!(check_budget("x", 10, 20, 30).is_ok());
        let e = check_budget("volume 512x512x512", 3 * MIB, MIB, 3 * MIB)
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "volume 512x512x512 exceeds device limit: it needs 3.0 MiB of device memory, \
             1.0 MiB are in use and the device-local budget is 3.0 MiB"
        );
        assert!(check_budget("x", u64::MAX, 1, u64::MAX).is_err());
    }
}
