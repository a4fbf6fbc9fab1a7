//! RAII 2D/3D images (with one full view each) and samplers; their
//! barriers are in `gpu::vulkan::barrier`, the transfers that move texels
//! between host and image in `gpu::vulkan::upload`.
//!
//! Volumes and render targets in precast are single-mip, single-layer,
//! optimal-tiling color images, so an `Image` always carries one view
//! covering it, and on request (`add_alpha_view`) a sampled view that reads
//! its alpha as red (a colour table's RGBA tau/sigma, whose alpha is sigma,
//! read where a gray sigma texture would be). `TRANSFER_SRC | TRANSFER_DST` are always added to the usage so
//! any image can be uploaded and downloaded (tests read every target back).
//! Layouts are not tracked by the wrapper: helpers take the current layout as an
//! argument, which keeps the passes explicit about their synchronisation.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::Allocation;
use gpu_allocator::MemoryLocation;

use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};

/// A color image (2D or 3D), its memory and a view of the whole image.
pub struct Image {
    raw: vk::Image,
    view: vk::ImageView,
    /// A view reading alpha as red (null unless added).
    alpha_view: vk::ImageView,
    format: vk::Format,
    extent: vk::Extent3D,
    image_type: vk::ImageType,
    usage: vk::ImageUsageFlags,
    allocation: Option<Allocation>,
    name: String,
    ctx: Arc<Context>,
}

pub(crate) const COLOR_RANGE: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

pub(crate) const COLOR_LAYERS: vk::ImageSubresourceLayers = vk::ImageSubresourceLayers {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    mip_level: 0,
    base_array_layer: 0,
    layer_count: 1,
};

impl Image {
    /// The extent as Vulkan takes it.
    pub(crate) fn extent_3d(&self) -> vk::Extent3D {
        self.extent
    }

    /// Create a 3D image (e.g. a volume). Checks `maxImageDimension3D`.
    pub fn new_3d(
        ctx: &Arc<Context>,
        name: &str,
        extent: [u32; 3],
        format: vk::Format,
        usage: vk::ImageUsageFlags,
    ) -> GpuResult<Image> {
        Self::create(ctx, name, extent, vk::ImageType::TYPE_3D, format, usage)
    }

    /// Device bytes a 3D image of `extent` and `format` (optimal tiling,
    /// sampled and storage use) takes, from the driver's memory
    /// requirements of a transient image: what planning a budget needs
    /// (small images are padded well beyond their texels).
    pub fn memory_bytes_3d(ctx: &Context, extent: [u32; 3], format: vk::Format) -> GpuResult<u64> {
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_3D)
            .format(format)
            .extent(vk::Extent3D {
                width: extent[0].max(1),
                height: extent[1].max(1),
                depth: extent[2].max(1),
            })
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(
                vk::ImageUsageFlags::SAMPLED
                    | vk::ImageUsageFlags::STORAGE
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::TRANSFER_DST,
            )
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        let device = ctx.device();
        // SAFETY: a valid create info for a format every precast pass uses;
        // the image is destroyed below and never bound or used.
        let raw = unsafe { device.create_image(&info, None) }.vk("vkCreateImage")?;
        // SAFETY: raw is a live image of this device.
        let req = unsafe { device.get_image_memory_requirements(raw) };
        // SAFETY: raw is unused and not bound.
        unsafe { device.destroy_image(raw, None) };
        Ok(req.size.next_multiple_of(req.alignment.max(1)))
    }

    /// Create a 2D image (e.g. a render target). Checks `maxImageDimension2D`.
    pub fn new_2d(
        ctx: &Arc<Context>,
        name: &str,
        extent: [u32; 2],
        format: vk::Format,
        usage: vk::ImageUsageFlags,
    ) -> GpuResult<Image> {
        Self::create(
            ctx,
            name,
            [extent[0], extent[1], 1],
            vk::ImageType::TYPE_2D,
            format,
            usage,
        )
    }

    fn create(
        ctx: &Arc<Context>,
        name: &str,
        extent: [u32; 3],
        image_type: vk::ImageType,
        format: vk::Format,
        usage: vk::ImageUsageFlags,
    ) -> GpuResult<Image> {
        let is_3d = image_type == vk::ImageType::TYPE_3D;
        let [w, h, d] = extent;
        if w == 0 || h == 0 || d == 0 {
            return Err(GpuError::Usage(format!(
                "image '{name}' has a zero extent {w}x{h}x{d}"
            )));
        }
        if Self::texel_size(format) == 0 {
            return Err(GpuError::Usage(format!(
                "image '{name}': format {format:?} is not supported by precast images"
            )));
        }
        let limits = ctx.limits();
        let (max_dim, limit_name) = if is_3d {
            (limits.max_image_dimension3_d, "maxImageDimension3D")
        } else {
            (limits.max_image_dimension2_d, "maxImageDimension2D")
        };
        if extent.iter().any(|&e| e > max_dim) {
            return Err(GpuError::Limit {
                what: format!("image '{name}' extent {w}x{h}x{d}"),
                detail: format!("{limit_name} is {max_dim}"),
            });
        }
        let usage = usage | vk::ImageUsageFlags::TRANSFER_SRC | vk::ImageUsageFlags::TRANSFER_DST;
        // SAFETY: the physical device belongs to the context's live instance.
        let fmt_props = unsafe {
            ctx.instance().get_physical_device_image_format_properties(
                ctx.physical_device(),
                format,
                image_type,
                vk::ImageTiling::OPTIMAL,
                usage,
                vk::ImageCreateFlags::empty(),
            )
        };
        let fmt_props = match fmt_props {
            Ok(p) => p,
            Err(vk::Result::ERROR_FORMAT_NOT_SUPPORTED) => {
                return Err(GpuError::Usage(format!(
                    "image '{name}': {format:?} {} images with usage {usage:?} are not supported by this device",
                    if is_3d { "3D" } else { "2D" }
                )))
            }
            Err(e) => {
                return Err(crate::gpu::vulkan::error::vk_error(
                    "vkGetPhysicalDeviceImageFormatProperties",
                    e,
                ))
            }
        };
        let me = fmt_props.max_extent;
        if w > me.width || h > me.height || d > me.depth {
            return Err(GpuError::Limit {
                what: format!("image '{name}' extent {w}x{h}x{d}"),
                detail: format!(
                    "maximum for {format:?} is {}x{}x{}",
                    me.width, me.height, me.depth
                ),
            });
        }

        let device = ctx.device();
        let vk_extent = vk::Extent3D {
            width: w,
            height: h,
            depth: d,
        };
        let info = vk::ImageCreateInfo::default()
            .image_type(image_type)
            .format(format)
            .extent(vk_extent)
            .mip_levels(1)
            .array_layers(1)
            .samples(vk::SampleCountFlags::TYPE_1)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: parameters were validated against the device limits and the
        // format properties just above.
        let raw = unsafe { device.create_image(&info, None) }.vk("vkCreateImage")?;
        // From here on Drop destroys whatever has been created.
        let mut image = Image {
            raw,
            view: vk::ImageView::null(),
            alpha_view: vk::ImageView::null(),
            format,
            extent: vk_extent,
            image_type,
            usage,
            allocation: None,
            name: name.to_string(),
            ctx: Arc::clone(ctx),
        };
        ctx.set_name(raw, name);
        // SAFETY: raw is a live image of this device.
        let requirements = unsafe { device.get_image_memory_requirements(raw) };
        let allocation = ctx.allocate(name, requirements, MemoryLocation::GpuOnly, false)?;
        // SAFETY: the allocation meets the image's memory requirements; the
        // image is not bound yet.
        let bound =
            unsafe { device.bind_image_memory(raw, allocation.memory(), allocation.offset()) };
        image.allocation = Some(allocation);
        bound.vk("vkBindImageMemory")?;

        let view_info = vk::ImageViewCreateInfo::default()
            .image(raw)
            .view_type(if is_3d {
                vk::ImageViewType::TYPE_3D
            } else {
                vk::ImageViewType::TYPE_2D
            })
            .format(format)
            .components(vk::ComponentMapping::default())
            .subresource_range(COLOR_RANGE);
        // SAFETY: the image is bound to memory and the view matches its type/format.
        image.view =
            unsafe { device.create_image_view(&view_info, None) }.vk("vkCreateImageView")?;
        ctx.set_name(image.view, &format!("{name} view"));
        Ok(image)
    }

    /// Adds the sampled view reading alpha as red (`alpha_view`), for
    /// images of four components.
    pub fn add_alpha_view(&mut self) -> GpuResult<()> {
        use vk::ComponentSwizzle as S;
        // Sampled only: a storage descriptor needs the identity swizzle.
        let mut usage = vk::ImageViewUsageCreateInfo::default().usage(vk::ImageUsageFlags::SAMPLED);
        let info = vk::ImageViewCreateInfo::default()
            .image(self.raw)
            .view_type(if self.image_type == vk::ImageType::TYPE_3D {
                vk::ImageViewType::TYPE_3D
            } else {
                vk::ImageViewType::TYPE_2D
            })
            .format(self.format)
            .components(vk::ComponentMapping {
                r: S::A,
                g: S::ZERO,
                b: S::ZERO,
                a: S::ONE,
            })
            .subresource_range(COLOR_RANGE)
            .push_next(&mut usage);
        // SAFETY: the image is live and bound to memory, was created with
        // SAMPLED usage by every caller, and the view matches its type and
        // format.
        let view =
            unsafe { self.ctx.device().create_image_view(&info, None) }.vk("vkCreateImageView")?;
        self.alpha_view = view;
        self.ctx
            .set_name(view, &format!("{} alpha view", self.name));
        Ok(())
    }

    /// The view reading alpha as red (`add_alpha_view`).
    pub fn alpha_view(&self) -> Option<vk::ImageView> {
        (self.alpha_view != vk::ImageView::null()).then_some(self.alpha_view)
    }

    pub fn raw(&self) -> vk::Image {
        self.raw
    }

    pub fn view(&self) -> vk::ImageView {
        self.view
    }

    pub fn format(&self) -> vk::Format {
        self.format
    }

    /// `[width, height, depth]` (depth is 1 for 2D images).
    pub fn extent(&self) -> [u32; 3] {
        [self.extent.width, self.extent.height, self.extent.depth]
    }

    pub fn image_type(&self) -> vk::ImageType {
        self.image_type
    }

    /// Usage the image was created with (always includes TRANSFER_SRC/DST).
    pub fn usage(&self) -> vk::ImageUsageFlags {
        self.usage
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Bytes actually allocated (for memory tables).
    pub fn allocation_size(&self) -> u64 {
        self.allocation.as_ref().map_or(0, Allocation::size)
    }

    /// Size of the tightly packed texel data (x fastest), in bytes.
    pub fn byte_size(&self) -> u64 {
        u64::from(self.extent.width)
            * u64::from(self.extent.height)
            * u64::from(self.extent.depth)
            * u64::from(Self::texel_size(self.format))
    }

    /// Bytes per texel of the single-plane color formats precast uses; 0 for
    /// anything else (such formats are rejected by the constructors).
    pub fn texel_size(format: vk::Format) -> u32 {
        use vk::Format as F;
        match format {
            F::R8_UNORM | F::R8_SNORM | F::R8_UINT | F::R8_SINT => 1,
            F::R16_UNORM | F::R16_SNORM | F::R16_UINT | F::R16_SINT | F::R16_SFLOAT => 2,
            F::R8G8_UNORM | F::R8G8_UINT => 2,
            F::R32_UINT | F::R32_SINT | F::R32_SFLOAT => 4,
            F::R16G16_SFLOAT | F::R16G16_UNORM => 4,
            F::R8G8B8A8_UNORM | F::R8G8B8A8_SRGB | F::R8G8B8A8_UINT | F::B8G8R8A8_UNORM => 4,
            F::R32G32_SFLOAT | F::R32G32_UINT | F::R16G16B16A16_SFLOAT => 8,
            F::R16G16B16A16_UNORM => 8,
            F::R32G32B32A32_SFLOAT | F::R32G32B32A32_UINT => 16,
            _ => 0,
        }
    }
}

impl Drop for Image {
    fn drop(&mut self) {
        let device = self.ctx.device();
        // SAFETY: both handles belong to this device (null ones are ignored) and
        // the GPU is done with them: run_commands waits for every submission.
        unsafe {
            device.destroy_image_view(self.alpha_view, None);
            device.destroy_image_view(self.view, None);
            device.destroy_image(self.raw, None);
        }
        if let Some(allocation) = self.allocation.take() {
            self.ctx.free(allocation);
        }
    }
}

/// RAII sampler: clamp-to-edge on all axes, normalized coordinates, one mip
/// level, no anisotropy; `linear` picks LINEAR vs NEAREST filtering.
pub struct Sampler {
    raw: vk::Sampler,
    ctx: Arc<Context>,
}

impl Sampler {
    pub fn new(ctx: &Arc<Context>, name: &str, linear: bool) -> GpuResult<Sampler> {
        let filter = if linear {
            vk::Filter::LINEAR
        } else {
            vk::Filter::NEAREST
        };
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(filter)
            .min_filter(filter)
            .mipmap_mode(vk::SamplerMipmapMode::NEAREST)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_EDGE)
            .mip_lod_bias(0.0)
            .anisotropy_enable(false)
            .max_anisotropy(1.0)
            .compare_enable(false)
            .min_lod(0.0)
            .max_lod(0.0)
            .border_color(vk::BorderColor::FLOAT_TRANSPARENT_BLACK)
            .unnormalized_coordinates(false);
        // SAFETY: valid device; all sampler parameters are core values within limits.
        let raw = unsafe { ctx.device().create_sampler(&info, None) }.vk("vkCreateSampler")?;
        ctx.set_name(raw, name);
        Ok(Sampler {
            raw,
            ctx: Arc::clone(ctx),
        })
    }

    pub fn raw(&self) -> vk::Sampler {
        self.raw
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        // SAFETY: the sampler belongs to this device and no submission using it
        // is pending (run_commands waits for completion).
        unsafe { self.ctx.device().destroy_sampler(self.raw, None) };
    }
}
