//! Physical-device selection: every device is checked against precast's
//! requirements (Vulkan 1.1, a compute queue, the storage formats the passes
//! write) and rejected with a reason, which is what `precast info` and the
//! "no suitable device" errors show. Selection is explicit: automatic
//! (discrete > integrated > virtual > CPU) or by index / name substring.

use ash::vk;

use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};
use crate::gpu::vulkan::instance::{has_extension, version_string, InstanceOwner};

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

pub(crate) fn device_lines<'a>(infos: impl IntoIterator<Item = &'a DeviceInfo>) -> String {
    infos
        .into_iter()
        .map(DeviceInfo::line)
        .collect::<Vec<_>>()
        .join("\n")
}

/// Result of checking one physical device against precast's requirements.
pub(crate) struct Candidate {
    pub(crate) physical_device: vk::PhysicalDevice,
    pub(crate) info: DeviceInfo,
    pub(crate) queue_family: u32,
    pub(crate) timestamp_valid_bits: u32,
    pub(crate) rank: u32,
    pub(crate) properties: vk::PhysicalDeviceProperties,
    pub(crate) max_allocation_size: u64,
    pub(crate) extensions: Vec<vk::ExtensionProperties>,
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

pub(crate) fn evaluate_all(inst: &InstanceOwner) -> GpuResult<Vec<Candidate>> {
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
pub(crate) fn select(candidates: &[Candidate], selection: Option<&str>) -> GpuResult<usize> {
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

#[cfg(test)]
mod tests {
    use super::*;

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
