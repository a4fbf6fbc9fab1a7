//! The Vulkan context: instance, chosen physical device, logical device, one
//! compute queue and the memory allocator, shared by every GPU object.
//!
//! Shape and reasons:
//! * `Context` is always handed out as `Arc<Context>`; every RAII wrapper holds a
//!   clone, so the device is destroyed only after the last object made from it.
//! * Ownership of the raw instance and device lives in two small private owner
//!   structs whose `Drop` destroys them. `Context::new` can therefore fail at any
//!   step without leaking, and field drop order (allocator, then device, then
//!   messenger/instance, then the validation counters) is encoded in the struct.
//! * Work is submitted synchronously through [`Context::run_commands`]: a
//!   transient command pool per call (so recording needs no lock and nested use
//!   is fine), one fence, a 60 s timeout. Only the queue itself is behind a mutex.
//! * Device selection is explicit and explains itself: every rejected device gets
//!   a reason string, which is what `precast info` and the error messages show.

use std::ffi::{c_char, c_void, CStr, CString};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use ash::vk;
use gpu_allocator::vulkan::{
    Allocation, AllocationCreateDesc, AllocationScheme, Allocator, AllocatorCreateDesc,
};
use gpu_allocator::{AllocationError, AllocationSizes, AllocatorDebugSettings, MemoryLocation};

use crate::gpu::error::{vk_error, GpuError, GpuResult, VkResultExt};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";
/// Message id the Vulkan loader uses for its own diagnostics (not validation findings).
const LOADER_MESSAGE_ID: &str = "Loader Message";
/// How many validation texts are kept for test failure output.
const MAX_KEPT_MESSAGES: usize = 100;
/// How long `run_commands` waits for its fence.
const FENCE_TIMEOUT_NS: u64 = 60_000_000_000;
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
    /// environment variable `PRECAST_VALIDATE` is `1` (or `true`/`yes`/`on`).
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
        }
    }
}

/// One enumerated physical device and whether precast can use it.
#[derive(Clone, Debug)]
pub struct DeviceInfo {
    /// Index in enumeration order (what `--device N` selects).
    pub index: usize,
    pub name: String,
    /// `discrete`, `integrated`, `virtual`, `cpu` or `other`.
    pub kind: String,
    /// Vulkan version the device reports, e.g. `1.3.230`.
    pub api_version: String,
    /// Driver name and info, e.g. `llvmpipe / Mesa 22.3.6 (LLVM 15.0.6)`.
    pub driver: String,
    pub usable: bool,
    /// Why the device is not usable (`None` when usable).
    pub reason: Option<String>,
}

impl DeviceInfo {
    /// `  [index] name (kind)` plus `: rejected because ...` when unusable.
    fn line(&self) -> String {
        match &self.reason {
            Some(reason) => format!(
                "  [{}] {} ({}): rejected because {}",
                self.index, self.name, self.kind, reason
            ),
            None => format!("  [{}] {} ({})", self.index, self.name, self.kind),
        }
    }
}

fn device_lines<'a>(infos: impl IntoIterator<Item = &'a DeviceInfo>) -> String {
    infos
        .into_iter()
        .map(DeviceInfo::line)
        .collect::<Vec<_>>()
        .join("\n")
}

/// Lock a mutex, recovering the data if another thread panicked while holding it
/// (the guarded data here are plain handles/counters that stay consistent).
pub(crate) fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

fn version_string(v: u32) -> String {
    format!(
        "{}.{}.{}",
        vk::api_version_major(v),
        vk::api_version_minor(v),
        vk::api_version_patch(v)
    )
}

/// Counters and kept texts written by the debug messenger callback.
///
/// Shared through an `Arc`; [`InstanceOwner`] holds one reference until after
/// the messenger and the instance are destroyed, so the callback never sees a
/// dangling pointer.
#[derive(Default)]
struct ValidationState {
    errors: AtomicU32,
    warnings: AtomicU32,
    messages: Mutex<Vec<String>>,
}

/// A handle on a context's validation counters that stays valid after the
/// context is dropped, so tests can also see messages emitted while the device
/// and instance are destroyed (e.g. leaked objects).
#[derive(Clone)]
pub struct ValidationCounters(Arc<ValidationState>);

impl ValidationCounters {
    /// ERROR-severity messages so far (loader messages excluded).
    pub fn errors(&self) -> u32 {
        self.0.errors.load(Ordering::Relaxed)
    }

    /// WARNING-severity messages so far (loader messages excluded).
    pub fn warnings(&self) -> u32 {
        self.0.warnings.load(Ordering::Relaxed)
    }

    /// The first (at most 100) ERROR/WARNING texts.
    pub fn messages(&self) -> Vec<String> {
        lock(&self.0.messages).clone()
    }
}

/// Debug-utils messenger callback. `user_data` points at a live `ValidationState`.
unsafe extern "system" fn debug_messenger_callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _types: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut c_void,
) -> vk::Bool32 {
    // Never unwind into the Vulkan loader: swallow any panic from formatting.
    let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        if user_data.is_null() {
            return;
        }
        // SAFETY: user_data is the address of the Arc'd ValidationState that
        // InstanceOwner keeps alive until after the messenger and instance are
        // destroyed; only shared (atomic / mutex) access is performed.
        let state = unsafe { &*(user_data as *const ValidationState) };
        // SAFETY: the loader passes either null or a valid callback-data struct
        // whose strings are NUL-terminated and live for the duration of the call.
        let (id_name, message) = unsafe {
            match data.as_ref() {
                None => (String::new(), String::from("<no message>")),
                Some(d) => {
                    let id = if d.p_message_id_name.is_null() {
                        String::new()
                    } else {
                        CStr::from_ptr(d.p_message_id_name)
                            .to_string_lossy()
                            .into_owned()
                    };
                    let msg = d
                        .message_as_c_str()
                        .map(|m| m.to_string_lossy().into_owned())
                        .unwrap_or_else(|| String::from("<no message>"));
                    (id, msg)
                }
            }
        };
        let from_loader = id_name == LOADER_MESSAGE_ID;
        let level = if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
            if !from_loader {
                state.errors.fetch_add(1, Ordering::Relaxed);
            }
            eprintln!("[vulkan validation] ERROR [{id_name}] {message}");
            "ERROR"
        } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
            if !from_loader {
                state.warnings.fetch_add(1, Ordering::Relaxed);
            }
            "WARNING"
        } else {
            return;
        };
        if from_loader {
            return;
        }
        let mut kept = lock(&state.messages);
        if kept.len() < MAX_KEPT_MESSAGES {
            kept.push(format!("{level} [{id_name}] {message}"));
        }
    }));
    vk::FALSE
}

/// Owns the loader entry, the instance, the debug messenger and the surface.
struct InstanceOwner {
    instance: ash::Instance,
    /// The window surface and its loader (`VK_NULL_HANDLE` when headless).
    surface: vk::SurfaceKHR,
    surface_loader: Option<ash::khr::surface::Instance>,
    debug_utils: Option<ash::ext::debug_utils::Instance>,
    messenger: vk::DebugUtilsMessengerEXT,
    /// API version requested for the instance (caps the usable device version).
    api_version: u32,
    /// Fields drop after `Drop::drop` destroyed the messenger and instance.
    validation: Option<Arc<ValidationState>>,
    /// Keeps the Vulkan library loaded; dropped after the instance is destroyed.
    entry: ash::Entry,
}

impl Drop for InstanceOwner {
    fn drop(&mut self) {
        if let Some(sl) = &self.surface_loader {
            if self.surface != vk::SurfaceKHR::null() {
                // SAFETY: the surface was created from this instance; the device
                // and its swapchains are destroyed (DeviceOwner drops first).
                unsafe { sl.destroy_surface(self.surface, None) };
            }
        }
        if let Some(du) = &self.debug_utils {
            if self.messenger != vk::DebugUtilsMessengerEXT::null() {
                // SAFETY: the messenger was created from this instance and is
                // destroyed exactly once, before the instance.
                unsafe { du.destroy_debug_utils_messenger(self.messenger, None) };
            }
        }
        // SAFETY: every child object (device, messenger) has been destroyed by
        // now: the device owner is dropped before this owner in `Context`.
        unsafe { self.instance.destroy_instance(None) };
    }
}

fn messenger_info(state: &ValidationState) -> vk::DebugUtilsMessengerCreateInfoEXT<'static> {
    vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(debug_messenger_callback))
        .user_data(state as *const ValidationState as *mut c_void)
}

fn has_extension(list: &[vk::ExtensionProperties], name: &CStr) -> bool {
    list.iter()
        .any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name))
}

fn create_instance(validation: bool, window: Option<&WindowHandles>) -> GpuResult<InstanceOwner> {
    // SAFETY: loading the Vulkan loader library runs its initialisers; the
    // returned Entry keeps it loaded for as long as any function pointer is used.
    let entry = unsafe { ash::Entry::load() }.map_err(|e| GpuError::Loader(e.to_string()))?;
    // SAFETY: plain global query on a loaded entry.
    let loader_version = unsafe { entry.try_enumerate_instance_version() }
        .vk("vkEnumerateInstanceVersion")?
        .unwrap_or(vk::API_VERSION_1_0);
    if loader_version < vk::API_VERSION_1_1 {
        return Err(GpuError::Loader(format!(
            "the installed loader supports only Vulkan {}, precast needs 1.1",
            version_string(loader_version)
        )));
    }
    let api_version = if loader_version >= vk::API_VERSION_1_3 {
        vk::API_VERSION_1_3
    } else if loader_version >= vk::API_VERSION_1_2 {
        vk::API_VERSION_1_2
    } else {
        vk::API_VERSION_1_1
    };

    // SAFETY: global query; None = extensions of the loader and implicit layers.
    let global_exts = unsafe { entry.enumerate_instance_extension_properties(None) }
        .vk("vkEnumerateInstanceExtensionProperties")?;
    let mut extensions: Vec<*const c_char> = Vec::new();
    let mut layers: Vec<*const c_char> = Vec::new();
    let mut flags = vk::InstanceCreateFlags::empty();
    if has_extension(&global_exts, ash::khr::portability_enumeration::NAME) {
        extensions.push(ash::khr::portability_enumeration::NAME.as_ptr());
        flags |= vk::InstanceCreateFlags::ENUMERATE_PORTABILITY_KHR;
    }

    if let Some(w) = window {
        let needed = ash_window::enumerate_required_extensions(w.display)
            .vk("ash_window::enumerate_required_extensions")?;
        for &name in needed {
            // SAFETY: ash-window returns pointers to static NUL-terminated names.
            let cname = unsafe { CStr::from_ptr(name) };
            if !has_extension(&global_exts, cname) {
                return Err(GpuError::Usage(format!(
                    "cannot present to the window: instance extension {} is not available",
                    cname.to_string_lossy()
                )));
            }
            extensions.push(name);
        }
    }
    let mut use_debug_utils = has_extension(&global_exts, ash::ext::debug_utils::NAME);
    let mut sync_validation = false;
    if validation {
        // SAFETY: global query on a loaded entry.
        let available_layers = unsafe { entry.enumerate_instance_layer_properties() }
            .vk("vkEnumerateInstanceLayerProperties")?;
        let found = available_layers
            .iter()
            .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == VALIDATION_LAYER));
        if !found {
            return Err(GpuError::ValidationUnavailable(format!(
                "layer {} is not installed (install the Vulkan validation layers, e.g. \
                 Debian package vulkan-validationlayers, or unset PRECAST_VALIDATE)",
                VALIDATION_LAYER.to_string_lossy()
            )));
        }
        layers.push(VALIDATION_LAYER.as_ptr());
        // SAFETY: global query naming a layer that is present.
        let layer_exts =
            unsafe { entry.enumerate_instance_extension_properties(Some(VALIDATION_LAYER)) }
                .vk("vkEnumerateInstanceExtensionProperties")?;
        use_debug_utils |= has_extension(&layer_exts, ash::ext::debug_utils::NAME);
        if !use_debug_utils {
            return Err(GpuError::ValidationUnavailable(String::from(
                "VK_EXT_debug_utils is not available, so validation messages cannot be collected",
            )));
        }
        if has_extension(&layer_exts, ash::ext::validation_features::NAME) {
            extensions.push(ash::ext::validation_features::NAME.as_ptr());
            sync_validation = true;
        }
    }
    if use_debug_utils {
        extensions.push(ash::ext::debug_utils::NAME.as_ptr());
    }

    let validation_state = validation.then(|| Arc::new(ValidationState::default()));
    let app_info = vk::ApplicationInfo::default()
        .application_name(c"precast")
        .application_version(1)
        .engine_name(c"precast")
        .engine_version(1)
        .api_version(api_version);
    let mut create_info = vk::InstanceCreateInfo::default()
        .flags(flags)
        .application_info(&app_info)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&extensions);
    // Chained messenger: also reports problems inside vkCreateInstance/vkDestroyInstance.
    let mut chained_messenger = validation_state.as_deref().map(messenger_info);
    if let Some(m) = chained_messenger.as_mut() {
        create_info = create_info.push_next(m);
    }
    let enabled_features = [vk::ValidationFeatureEnableEXT::SYNCHRONIZATION_VALIDATION];
    let mut features =
        vk::ValidationFeaturesEXT::default().enabled_validation_features(&enabled_features);
    if sync_validation {
        create_info = create_info.push_next(&mut features);
    }
    // SAFETY: every pointer in create_info (names, app info, chained structs)
    // refers to locals or statics that outlive this call; the messenger user data
    // is the Arc'd state, which moves into the owner without changing address.
    let instance = unsafe { entry.create_instance(&create_info, None) }.map_err(|r| {
        if r == vk::Result::ERROR_INCOMPATIBLE_DRIVER {
            GpuError::NoDevice(String::from(
                "  (no Vulkan driver found: vkCreateInstance returned ERROR_INCOMPATIBLE_DRIVER)",
            ))
        } else {
            vk_error("vkCreateInstance", r)
        }
    })?;

    let mut owner = InstanceOwner {
        instance,
        surface: vk::SurfaceKHR::null(),
        surface_loader: None,
        debug_utils: None,
        messenger: vk::DebugUtilsMessengerEXT::null(),
        api_version,
        validation: validation_state,
        entry,
    };
    if use_debug_utils {
        let du = ash::ext::debug_utils::Instance::new(&owner.entry, &owner.instance);
        if let Some(state) = owner.validation.as_deref() {
            let info = messenger_info(state);
            // SAFETY: the instance was created with VK_EXT_debug_utils enabled, and
            // the user data (Arc'd state) outlives the messenger (see InstanceOwner).
            owner.messenger = unsafe { du.create_debug_utils_messenger(&info, None) }
                .vk("vkCreateDebugUtilsMessengerEXT")?;
        }
        owner.debug_utils = Some(du);
    }
    if let Some(w) = window {
        // SAFETY: the handles come from a live window that outlives the
        // context (a documented requirement of `ContextOptions::window`), and
        // the instance has the extensions ash-window asked for.
        owner.surface = unsafe {
            ash_window::create_surface(&owner.entry, &owner.instance, w.display, w.window, None)
        }
        .vk("vkCreate*SurfaceKHR")?;
        owner.surface_loader = Some(ash::khr::surface::Instance::new(
            &owner.entry,
            &owner.instance,
        ));
    }
    Ok(owner)
}

/// Result of checking one physical device against precast's requirements.
struct Candidate {
    physical_device: vk::PhysicalDevice,
    info: DeviceInfo,
    queue_family: u32,
    timestamp_valid_bits: u32,
    rank: u32,
    properties: vk::PhysicalDeviceProperties,
    max_allocation_size: u64,
    extensions: Vec<vk::ExtensionProperties>,
}

fn kind_of(t: vk::PhysicalDeviceType) -> (&'static str, u32) {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => ("discrete", 0),
        vk::PhysicalDeviceType::INTEGRATED_GPU => ("integrated", 1),
        vk::PhysicalDeviceType::VIRTUAL_GPU => ("virtual", 2),
        vk::PhysicalDeviceType::CPU => ("cpu", 3),
        _ => ("other", 4),
    }
}

/// Image formats precast needs: (format, image type, required optimal-tiling features, label).
fn format_requirements() -> Vec<(
    vk::Format,
    vk::ImageType,
    vk::FormatFeatureFlags,
    &'static str,
)> {
    // The shaders read textures with texelFetch only (no filtering), so
    // linear filtering is not required.
    let volume = vk::FormatFeatureFlags::SAMPLED_IMAGE | vk::FormatFeatureFlags::STORAGE_IMAGE;
    let mask = vk::FormatFeatureFlags::STORAGE_IMAGE | vk::FormatFeatureFlags::SAMPLED_IMAGE;
    vec![
        (
            vk::Format::R8_UNORM,
            vk::ImageType::TYPE_3D,
            volume,
            "R8_UNORM 3D sampled+storage",
        ),
        (
            vk::Format::R16_UNORM,
            vk::ImageType::TYPE_3D,
            volume,
            "R16_UNORM 3D sampled+storage",
        ),
        (
            vk::Format::R32_SFLOAT,
            vk::ImageType::TYPE_3D,
            volume,
            "R32_SFLOAT 3D sampled+storage",
        ),
        (
            vk::Format::R8_UINT,
            vk::ImageType::TYPE_3D,
            mask,
            "R8_UINT 3D sampled+storage",
        ),
        (
            vk::Format::R32G32B32A32_SFLOAT,
            vk::ImageType::TYPE_2D,
            vk::FormatFeatureFlags::STORAGE_IMAGE,
            "R32G32B32A32_SFLOAT 2D storage",
        ),
    ]
}

fn usage_for(features: vk::FormatFeatureFlags) -> vk::ImageUsageFlags {
    let mut usage = vk::ImageUsageFlags::TRANSFER_SRC | vk::ImageUsageFlags::TRANSFER_DST;
    if features.contains(vk::FormatFeatureFlags::SAMPLED_IMAGE) {
        usage |= vk::ImageUsageFlags::SAMPLED;
    }
    if features.contains(vk::FormatFeatureFlags::STORAGE_IMAGE) {
        usage |= vk::ImageUsageFlags::STORAGE;
    }
    usage
}

fn evaluate_device(inst: &InstanceOwner, index: usize, pd: vk::PhysicalDevice) -> Candidate {
    let instance = &inst.instance;
    // SAFETY: pd was just enumerated from this live instance.
    let properties = unsafe { instance.get_physical_device_properties(pd) };
    let name = properties
        .device_name_as_c_str()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|_| String::from("<unnamed device>"));
    let (kind, rank) = kind_of(properties.device_type);
    let mut reasons: Vec<String> = Vec::new();

    // SAFETY: pd is a valid physical device of this instance.
    let extensions = match unsafe { instance.enumerate_device_extension_properties(pd) } {
        Ok(e) => e,
        Err(e) => {
            reasons.push(format!("cannot enumerate device extensions ({e})"));
            Vec::new()
        }
    };

    let effective_version = properties.api_version.min(inst.api_version);
    let mut driver = format!(
        "driver version {:#x}, vendor {:#06x}",
        properties.driver_version, properties.vendor_id
    );
    let mut max_allocation_size = u64::MAX;
    if effective_version >= vk::API_VERSION_1_1 {
        let driver_props_ok = effective_version >= vk::API_VERSION_1_2
            || has_extension(&extensions, ash::khr::driver_properties::NAME);
        let mut driver_props = vk::PhysicalDeviceDriverProperties::default();
        let mut maint3 = vk::PhysicalDeviceMaintenance3Properties::default();
        let mut props2 = vk::PhysicalDeviceProperties2::default().push_next(&mut maint3);
        if driver_props_ok {
            props2 = props2.push_next(&mut driver_props);
        }
        // SAFETY: instance is >= 1.1 and the device >= 1.1, so the core
        // vkGetPhysicalDeviceProperties2 exists; only structs the device supports
        // (maintenance3 is core 1.1, driver properties checked above) are chained.
        unsafe { instance.get_physical_device_properties2(pd, &mut props2) };
        max_allocation_size = maint3.max_memory_allocation_size;
        if driver_props_ok {
            let dn = driver_props
                .driver_name_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            let di = driver_props
                .driver_info_as_c_str()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_default();
            driver = match (dn.is_empty(), di.is_empty()) {
                (false, false) => format!("{dn} / {di}"),
                (false, true) => dn,
                (true, false) => di,
                (true, true) => driver,
            };
        }
    } else {
        reasons.push(format!(
            "Vulkan 1.1 required, device reports {}",
            version_string(properties.api_version)
        ));
    }

    // SAFETY: pd is a valid physical device of this instance.
    let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
    let compute: Vec<(u32, u32)> = families
        .iter()
        .enumerate()
        .filter(|(_, f)| f.queue_flags.contains(vk::QueueFlags::COMPUTE) && f.queue_count > 0)
        .map(|(i, f)| (i as u32, f.timestamp_valid_bits))
        .collect();
    // Prefer a compute family that can also write timestamps.
    let chosen = compute
        .iter()
        .find(|(_, bits)| *bits > 0)
        .or_else(|| compute.first())
        .copied();
    if chosen.is_none() {
        reasons.push(String::from("no queue family supports COMPUTE"));
    }
    let (queue_family, timestamp_valid_bits) = chosen.unwrap_or((0, 0));

    // The attribute pass writes r8/r16/r8ui storage images: SPIR-V's
    // StorageImageExtendedFormats capability.
    // SAFETY: pd belongs to this live instance.
    let feats = unsafe { inst.instance.get_physical_device_features(pd) };
    if feats.shader_storage_image_extended_formats == vk::FALSE {
        reasons.push(String::from(
            "shaderStorageImageExtendedFormats unsupported (needed for r8/r16/r8ui storage images)",
        ));
    }
    for (format, ty, needed, label) in format_requirements() {
        // SAFETY: pd is valid; format is a core format.
        let fp = unsafe { instance.get_physical_device_format_properties(pd, format) };
        let missing = needed & !fp.optimal_tiling_features;
        if !missing.is_empty() {
            reasons.push(format!("{label} unsupported (missing {missing:?})"));
            continue;
        }
        // SAFETY: pd is valid; all parameters are core enums/flags.
        let ifp = unsafe {
            instance.get_physical_device_image_format_properties(
                pd,
                format,
                ty,
                vk::ImageTiling::OPTIMAL,
                usage_for(needed),
                vk::ImageCreateFlags::empty(),
            )
        };
        if let Err(e) = ifp {
            reasons.push(format!("{label} images unsupported ({e})"));
        }
    }

    let usable = reasons.is_empty();
    Candidate {
        physical_device: pd,
        info: DeviceInfo {
            index,
            name,
            kind: kind.to_string(),
            api_version: version_string(properties.api_version),
            driver,
            usable,
            reason: (!usable).then(|| reasons.join("; ")),
        },
        queue_family,
        timestamp_valid_bits,
        rank,
        properties,
        max_allocation_size,
        extensions,
    }
}

fn evaluate_all(inst: &InstanceOwner) -> GpuResult<Vec<Candidate>> {
    // SAFETY: the instance is live.
    let pds =
        unsafe { inst.instance.enumerate_physical_devices() }.vk("vkEnumeratePhysicalDevices")?;
    Ok(pds
        .into_iter()
        .enumerate()
        .map(|(i, pd)| evaluate_device(inst, i, pd))
        .collect())
}

/// Apply the selection rules of [`ContextOptions::device`].
fn select(candidates: &[Candidate], selection: Option<&str>) -> GpuResult<usize> {
    if candidates.is_empty() {
        return Err(GpuError::NoDevice(String::from(
            "  (the Vulkan loader enumerated no devices)",
        )));
    }
    let best_of = |pool: &[&Candidate]| -> Option<usize> {
        pool.iter()
            .filter(|c| c.info.usable)
            .min_by_key(|c| (c.rank, c.info.index))
            .map(|c| c.info.index)
    };
    let all: Vec<&Candidate> = candidates.iter().collect();
    let Some(sel) = selection.map(str::trim) else {
        return best_of(&all)
            .ok_or_else(|| GpuError::NoDevice(device_lines(all.iter().map(|c| &c.info))));
    };
    let matched: Vec<&Candidate> = match sel.parse::<usize>() {
        Ok(i) => all.iter().copied().filter(|c| c.info.index == i).collect(),
        Err(_) => {
            let needle = sel.to_lowercase();
            all.iter()
                .copied()
                .filter(|c| c.info.name.to_lowercase().contains(&needle))
                .collect()
        }
    };
    if matched.is_empty() {
        return Err(GpuError::DeviceNotFound(
            sel.to_string(),
            device_lines(all.iter().map(|c| &c.info)),
        ));
    }
    best_of(&matched)
        .ok_or_else(|| GpuError::NoDevice(device_lines(matched.iter().map(|c| &c.info))))
}

/// Owns the logical device; destroyed after everything else in `Context`.
struct DeviceOwner {
    device: ash::Device,
}

impl Drop for DeviceOwner {
    fn drop(&mut self) {
        // SAFETY: Context's Drop waited for idle and dropped the allocator and all
        // deferred objects; every other child holds an Arc<Context>, so none is alive.
        unsafe { self.device.destroy_device(None) };
    }
}

/// Command pool + fence that could not be destroyed because the GPU may still
/// use them (timeout / device loss); destroyed after `vkDeviceWaitIdle` in Drop.
struct Orphan {
    pool: vk::CommandPool,
    fence: vk::Fence,
}

/// The shared Vulkan context. Create with [`Context::new`]; share as `Arc<Context>`.
pub struct Context {
    // Field order is drop order after `Drop::drop` ran: device, then instance.
    allocator: Mutex<Option<Allocator>>,
    orphans: Mutex<Vec<Orphan>>,
    queue_lock: Mutex<()>,
    queue: vk::Queue,
    queue_family: u32,
    physical_device: vk::PhysicalDevice,
    properties: vk::PhysicalDeviceProperties,
    max_allocation_size: u64,
    /// Size of the largest DEVICE_LOCAL memory heap.
    device_local_bytes: u64,
    /// A smaller device-memory budget set with [`Context::limit_device_memory`].
    budget_override: Mutex<Option<u64>>,
    /// The pass during which the device was lost, if it was.
    lost: Mutex<Option<String>>,
    /// A fault to report from the next submission of a matching pass
    /// ([`Context::inject_fault`]).
    injected: Mutex<Option<(String, vk::Result)>>,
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
        let ctx = Context {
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
        allocator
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
            })
    }

    /// Return an allocation to the allocator (the resource using it must be destroyed).
    pub fn free(&self, allocation: Allocation) {
        let mut guard = lock(&self.allocator);
        if let Some(allocator) = guard.as_mut() {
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

    /// Makes the next submission whose label starts with `pass` fail with
    /// `result` as if `vkQueueSubmit` had returned it (nothing is submitted).
    /// For testing the fault paths (device loss, out of memory), which real
    /// drivers cannot be made to produce on demand.
    #[doc(hidden)]
    pub fn inject_fault(&self, pass: &str, result: vk::Result) {
        *lock(&self.injected) = Some((pass.to_string(), result));
    }

    /// The fault injected for the pass `label`, once.
    pub(crate) fn take_injected(&self, label: &str) -> Option<vk::Result> {
        let mut slot = lock(&self.injected);
        match slot.as_ref() {
            Some((pass, r)) if label.starts_with(pass.as_str()) => {
                let r = *r;
                *slot = None;
                Some(r)
            }
            _ => None,
        }
    }

    /// The pass during which the device was lost, if it was: after that no
    /// work is submitted, and every pass fails with [`GpuError::DeviceLost`].
    pub fn lost_during(&self) -> Option<String> {
        lock(&self.lost).clone()
    }

    /// Records a loss (first pass wins) and returns the error for `label`.
    pub(crate) fn device_lost(&self, label: &str) -> GpuError {
        let mut lost = lock(&self.lost);
        let first = lost.get_or_insert_with(|| label.to_string()).clone();
        if first == label {
            GpuError::DeviceLost(label.to_string())
        } else {
            GpuError::DeviceLost(format!(
                "{label} (the device was lost earlier, during {first})"
            ))
        }
    }

    /// Check a dispatch size against `maxComputeWorkGroupCount`.
    pub fn check_workgroups(&self, groups: [u32; 3]) -> GpuResult<()> {
        let max = self.properties.limits.max_compute_work_group_count;
        if groups.iter().zip(max.iter()).any(|(g, m)| g > m) {
            return Err(GpuError::Limit {
                what: String::from("compute dispatch"),
                detail: format!("{groups:?} workgroups, maxComputeWorkGroupCount is {max:?}"),
            });
        }
        Ok(())
    }

    /// Record into a fresh primary command buffer, submit to the queue, wait on a
    /// fence (timeout 60 s -> [`GpuError::Timeout`]), free the command buffer.
    pub fn run_commands(
        &self,
        label: &str,
        record: impl FnOnce(vk::CommandBuffer) -> GpuResult<()>,
    ) -> GpuResult<()> {
        if self.lost_during().is_some() {
            return Err(self.device_lost(label));
        }
        let injected = self.take_injected(label);
        let d = self.device();
        let pool_info = vk::CommandPoolCreateInfo::default()
            .flags(vk::CommandPoolCreateFlags::TRANSIENT)
            .queue_family_index(self.queue_family);
        // SAFETY: valid device; family index is the one the queue was created from.
        let pool = unsafe { d.create_command_pool(&pool_info, None) }.vk("vkCreateCommandPool")?;
        let mut sub = Submission {
            ctx: self,
            pool,
            fence: vk::Fence::null(),
            pending: false,
        };
        self.set_name(pool, label);
        let alloc_info = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool was just created and is used by this thread only.
        let cmd = unsafe { d.allocate_command_buffers(&alloc_info) }
            .vk("vkAllocateCommandBuffers")?
            .into_iter()
            .next()
            .ok_or_else(|| vk_error("vkAllocateCommandBuffers", vk::Result::ERROR_UNKNOWN))?;
        self.set_name(cmd, label);
        let begin = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: cmd is a fresh command buffer in the initial state.
        unsafe { d.begin_command_buffer(cmd, &begin) }.vk("vkBeginCommandBuffer")?;
        record(cmd)?;
        // SAFETY: cmd is in the recording state (begun above).
        unsafe { d.end_command_buffer(cmd) }.vk("vkEndCommandBuffer")?;

        // SAFETY: valid device; default fence create info.
        sub.fence =
            unsafe { d.create_fence(&vk::FenceCreateInfo::default(), None) }.vk("vkCreateFence")?;
        self.set_name(sub.fence, label);
        let cmds = [cmd];
        let submit = vk::SubmitInfo::default().command_buffers(&cmds);
        {
            let _queue = lock(&self.queue_lock);
            // SAFETY: the queue is externally synchronised by queue_lock; cmd is
            // executable; the fence is unsignaled and not in use.
            let submitted = match injected {
                Some(r) => Err(r),
                // SAFETY: as above.
                None => unsafe { d.queue_submit(self.queue, &[submit], sub.fence) },
            };
            submitted.map_err(|r| {
                if r == vk::Result::ERROR_DEVICE_LOST {
                    self.device_lost(label)
                } else {
                    GpuError::Pass {
                        pass: label.to_string(),
                        call: "vkQueueSubmit",
                        result: r,
                    }
                }
            })?;
        }
        sub.pending = true;
        // SAFETY: the fence is valid and was passed to the submit above.
        match unsafe { d.wait_for_fences(&[sub.fence], true, FENCE_TIMEOUT_NS) } {
            Ok(()) => {
                sub.pending = false;
                Ok(())
            }
            Err(vk::Result::TIMEOUT) => {
                // The caller will free the resources this work uses as soon
                // as the error propagates: wait for the device first (a hung
                // device ends in DEVICE_LOST), so nothing is freed in use.
                // SAFETY: the device is valid; waiting idle has no other precondition.
                let _ = unsafe { d.device_wait_idle() };
                sub.pending = false;
                Err(GpuError::Timeout(label.to_string()))
            }
            // The work may count as pending: the pool and fence are orphaned
            // and destroyed after vkDeviceWaitIdle when the context drops.
            Err(vk::Result::ERROR_DEVICE_LOST) => Err(self.device_lost(label)),
            Err(e) => Err(GpuError::Pass {
                pass: label.to_string(),
                call: "vkWaitForFences",
                result: e,
            }),
        }
    }
}

/// Per-call command pool and fence of `run_commands`, destroyed on every exit
/// path; if the work may still be executing they are deferred to `Context::drop`.
struct Submission<'a> {
    ctx: &'a Context,
    pool: vk::CommandPool,
    fence: vk::Fence,
    pending: bool,
}

impl Drop for Submission<'_> {
    fn drop(&mut self) {
        if self.pending {
            lock(&self.ctx.orphans).push(Orphan {
                pool: self.pool,
                fence: self.fence,
            });
            return;
        }
        let d = self.ctx.device();
        // SAFETY: the submission (if any) completed, so neither the fence nor the
        // pool's command buffer is in use; null fences are ignored by Vulkan.
        unsafe {
            d.destroy_fence(self.fence, None);
            d.destroy_command_pool(self.pool, None);
        }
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

    fn cand(index: usize, name: &str, rank: u32, usable: bool) -> Candidate {
        Candidate {
            physical_device: vk::PhysicalDevice::null(),
            info: DeviceInfo {
                index,
                name: name.to_string(),
                kind: String::from("x"),
                api_version: String::from("1.3.0"),
                driver: String::new(),
                usable,
                reason: (!usable).then(|| String::from("no compute")),
            },
            queue_family: 0,
            timestamp_valid_bits: 0,
            rank,
            properties: vk::PhysicalDeviceProperties::default(),
            max_allocation_size: u64::MAX,
            extensions: Vec::new(),
        }
    }

    #[test]
    fn selection_rules() {
        let c = vec![
            cand(0, "llvmpipe", 3, true),
            cand(1, "Big GPU", 0, true),
            cand(2, "Broken GPU", 0, false),
        ];
        assert_eq!(select(&c, None).ok(), Some(1));
        assert_eq!(select(&c, Some("0")).ok(), Some(0));
        assert_eq!(select(&c, Some("LLVM")).ok(), Some(0));
        assert_eq!(select(&c, Some("gpu")).ok(), Some(1));
        assert!(matches!(
            select(&c, Some("broken")),
            Err(GpuError::NoDevice(_))
        ));
        match select(&c, Some("nope")) {
            Err(GpuError::DeviceNotFound(s, list)) => {
                assert_eq!(s, "nope");
                assert_eq!(list.lines().count(), 3);
                assert!(list.contains("[2] Broken GPU (x): rejected because no compute"));
            }
            _ => panic!("expected DeviceNotFound"),
        }
        assert!(matches!(
            select(&c, Some("7")),
            Err(GpuError::DeviceNotFound(..))
        ));
        assert!(matches!(select(&[], None), Err(GpuError::NoDevice(_))));
    }
}
