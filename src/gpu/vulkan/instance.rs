//! The Vulkan instance: the loader, the validation layer with its debug
//! messenger (whose counters the test suite reads), and the window surface.
//!
//! [`InstanceOwner`] owns the raw handles and destroys them in `Drop`, so
//! `create_instance` can fail at any step without leaking; the validation
//! state is `Arc`-shared and outlives the messenger, so the callback never
//! sees a dangling pointer.

use std::ffi::{c_char, c_void, CStr};
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::{Arc, Mutex};

use ash::vk;

use crate::gpu::vulkan::context::{lock, WindowHandles};
use crate::gpu::vulkan::error::{vk_error, GpuError, GpuResult, VkResultExt};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";
/// Message id the Vulkan loader uses for its own diagnostics (not validation findings).
const LOADER_MESSAGE_ID: &str = "Loader Message";
/// How many validation texts are kept for test failure output.
const MAX_KEPT_MESSAGES: usize = 100;

pub(crate) fn version_string(v: u32) -> String {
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
pub(crate) struct ValidationState {
    errors: AtomicU32,
    warnings: AtomicU32,
    messages: Mutex<Vec<String>>,
}

/// A handle on a context's validation counters that stays valid after the
/// context is dropped, so tests can also see messages emitted while the device
/// and instance are destroyed (e.g. leaked objects).
#[derive(Clone)]
pub struct ValidationCounters(pub(crate) Arc<ValidationState>);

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
pub(crate) struct InstanceOwner {
    pub(crate) instance: ash::Instance,
    /// The window surface and its loader (`VK_NULL_HANDLE` when headless).
    pub(crate) surface: vk::SurfaceKHR,
    pub(crate) surface_loader: Option<ash::khr::surface::Instance>,
    pub(crate) debug_utils: Option<ash::ext::debug_utils::Instance>,
    pub(crate) messenger: vk::DebugUtilsMessengerEXT,
    /// API version requested for the instance (caps the usable device version).
    pub(crate) api_version: u32,
    /// Fields drop after `Drop::drop` destroyed the messenger and instance.
    pub(crate) validation: Option<Arc<ValidationState>>,
    /// Keeps the Vulkan library loaded; dropped after the instance is destroyed.
    pub(crate) entry: ash::Entry,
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

pub(crate) fn has_extension(list: &[vk::ExtensionProperties], name: &CStr) -> bool {
    list.iter()
        .any(|e| e.extension_name_as_c_str().is_ok_and(|n| n == name))
}

pub(crate) fn create_instance(
    validation: bool,
    window: Option<&WindowHandles>,
) -> GpuResult<InstanceOwner> {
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
