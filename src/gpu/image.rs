//! RAII 2D/3D images (with one full view each), samplers, and the transfer
//! helpers that move texels between host and image.
//!
//! Volumes and render targets in precast are single-mip, single-layer,
//! optimal-tiling color images, so an `Image` always carries exactly one view
//! covering it. `TRANSFER_SRC | TRANSFER_DST` are always added to the usage so
//! any image can be uploaded and downloaded (tests read every target back).
//! Layouts are not tracked by the wrapper: helpers take the current layout as an
//! argument, which keeps the passes explicit about their synchronisation.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::vulkan::Allocation;
use gpu_allocator::MemoryLocation;

use crate::gpu::buffer::Buffer;
use crate::gpu::context::Context;
use crate::gpu::error::{GpuError, GpuResult, VkResultExt};

/// A color image (2D or 3D), its memory and a view of the whole image.
pub struct Image {
    raw: vk::Image,
    view: vk::ImageView,
    format: vk::Format,
    extent: vk::Extent3D,
    image_type: vk::ImageType,
    usage: vk::ImageUsageFlags,
    allocation: Option<Allocation>,
    name: String,
    ctx: Arc<Context>,
}

const COLOR_RANGE: vk::ImageSubresourceRange = vk::ImageSubresourceRange {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    base_mip_level: 0,
    level_count: 1,
    base_array_layer: 0,
    layer_count: 1,
};

const COLOR_LAYERS: vk::ImageSubresourceLayers = vk::ImageSubresourceLayers {
    aspect_mask: vk::ImageAspectFlags::COLOR,
    mip_level: 0,
    base_array_layer: 0,
    layer_count: 1,
};

impl Image {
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
                return Err(crate::gpu::error::vk_error(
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
            device.destroy_image_view(self.view, None);
            device.destroy_image(self.raw, None);
        }
        if let Some(allocation) = self.allocation.take() {
            self.ctx.free(allocation);
        }
    }
}

/// Record the transition of a freshly created image to GENERAL for compute
/// shader storage writes.
pub fn record_fresh_for_storage(ctx: &Context, cmd: vk::CommandBuffer, image: &Image) {
    // fresh image -> shader storage writes (layout change only, nothing to wait for)
    record_image_barrier(
        ctx,
        cmd,
        image,
        vk::ImageLayout::UNDEFINED,
        vk::ImageLayout::GENERAL,
        (
            vk::PipelineStageFlags::TOP_OF_PIPE,
            vk::AccessFlags::empty(),
        ),
        (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_WRITE,
        ),
    );
}

/// Record one image memory barrier over the whole image.
#[allow(clippy::too_many_arguments)]
pub fn record_image_barrier(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    image: &Image,
    old_layout: vk::ImageLayout,
    new_layout: vk::ImageLayout,
    src: (vk::PipelineStageFlags, vk::AccessFlags),
    dst: (vk::PipelineStageFlags, vk::AccessFlags),
) {
    let barrier = vk::ImageMemoryBarrier::default()
        .src_access_mask(src.1)
        .dst_access_mask(dst.1)
        .old_layout(old_layout)
        .new_layout(new_layout)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image.raw)
        .subresource_range(COLOR_RANGE);
    // SAFETY: cmd is in the recording state (caller contract) and the image is
    // a live image of this device; the barrier covers its only subresource.
    unsafe {
        ctx.device().cmd_pipeline_barrier(
            cmd,
            src.0,
            dst.0,
            vk::DependencyFlags::empty(),
            &[],
            &[],
            &[barrier],
        )
    };
}

/// Stage/access of the shader work that will use an image left in `layout`.
fn consumer_of(layout: vk::ImageLayout) -> (vk::PipelineStageFlags, vk::AccessFlags) {
    match layout {
        vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL => (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ,
        ),
        vk::ImageLayout::TRANSFER_SRC_OPTIMAL => (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_READ,
        ),
        vk::ImageLayout::TRANSFER_DST_OPTIMAL => (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_WRITE,
        ),
        _ => (
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::SHADER_READ
                | vk::AccessFlags::SHADER_WRITE
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::TRANSFER_WRITE,
        ),
    }
}

/// Largest staging buffer `upload_image` uses (whole z-slices per chunk).
const UPLOAD_CHUNK_BYTES: u64 = 64 * 1024 * 1024;

/// Earlier compute/transfer work that may have touched an image.
const PRIOR_WORK: (vk::PipelineStageFlags, vk::AccessFlags) = (
    vk::PipelineStageFlags::from_raw(
        vk::PipelineStageFlags::COMPUTE_SHADER.as_raw() | vk::PipelineStageFlags::TRANSFER.as_raw(),
    ),
    vk::AccessFlags::from_raw(
        vk::AccessFlags::SHADER_WRITE.as_raw() | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
    ),
);

/// Upload tightly packed texels (x fastest) through a staging buffer; leaves the
/// image in `final_layout` (e.g. SHADER_READ_ONLY_OPTIMAL or GENERAL).
pub fn upload_image(
    ctx: &Arc<Context>,
    image: &Image,
    bytes: &[u8],
    final_layout: vk::ImageLayout,
) -> GpuResult<()> {
    if bytes.len() as u64 != image.byte_size() {
        let [w, h, d] = image.extent();
        return Err(GpuError::Usage(format!(
            "upload to '{}' ({w}x{h}x{d} {:?}) needs {} bytes, got {}",
            image.name,
            image.format,
            image.byte_size(),
            bytes.len()
        )));
    }
    check_final_layout(image, final_layout)?;
    // Stage whole z-slices, at most UPLOAD_CHUNK_BYTES at a time (one slice at
    // least), so big volumes need neither a huge staging buffer nor one
    // allocation beyond maxMemoryAllocationSize.
    let [w, h, d] = image.extent();
    let slice_bytes = u64::from(w) * u64::from(h) * u64::from(Image::texel_size(image.format));
    let slices_per_chunk = (UPLOAD_CHUNK_BYTES / slice_bytes).clamp(1, u64::from(d)) as u32;
    let staging = Buffer::new(
        ctx,
        &format!("{} staging", image.name),
        u64::from(slices_per_chunk) * slice_bytes,
        vk::BufferUsageFlags::TRANSFER_SRC,
        MemoryLocation::CpuToGpu,
    )?;
    let label = format!("upload {}", image.name);
    let mut z0 = 0u32;
    while z0 < d {
        let n = slices_per_chunk.min(d - z0);
        let (first, last) = (z0 == 0, z0 + n == d);
        let begin = (u64::from(z0) * slice_bytes) as usize;
        let end = (u64::from(z0 + n) * slice_bytes) as usize;
        // The previous chunk's copy has completed (run_commands waits), so the
        // staging buffer may be overwritten.
        staging.write_bytes(0, &bytes[begin..end])?;
        ctx.run_commands(&label, |cmd| {
            if first {
                // earlier compute/transfer use of the image -> transfer writes of the upload (WAR/WAW); contents discarded
                record_image_barrier(
                    ctx,
                    cmd,
                    image,
                    vk::ImageLayout::UNDEFINED,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    PRIOR_WORK,
                    (
                        vk::PipelineStageFlags::TRANSFER,
                        vk::AccessFlags::TRANSFER_WRITE,
                    ),
                );
            }
            let region = vk::BufferImageCopy::default()
                .buffer_offset(0)
                .buffer_row_length(0)
                .buffer_image_height(0)
                .image_subresource(COLOR_LAYERS)
                .image_offset(vk::Offset3D {
                    x: 0,
                    y: 0,
                    z: z0 as i32,
                })
                .image_extent(vk::Extent3D {
                    width: w,
                    height: h,
                    depth: n,
                });
            // SAFETY: cmd is recording; the staging buffer holds exactly the n
            // slices copied, the region lies inside the image, and the image is
            // in TRANSFER_DST_OPTIMAL (first barrier, or the previous chunk).
            unsafe {
                ctx.device().cmd_copy_buffer_to_image(
                    cmd,
                    staging.raw(),
                    image.raw,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    &[region],
                )
            };
            if last {
                // upload transfer writes -> later shader/transfer access of the image (RAW), layout to final_layout
                record_image_barrier(
                    ctx,
                    cmd,
                    image,
                    vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                    final_layout,
                    (
                        vk::PipelineStageFlags::TRANSFER,
                        vk::AccessFlags::TRANSFER_WRITE,
                    ),
                    consumer_of(final_layout),
                );
            }
            Ok(())
        })?;
        z0 += n;
    }
    Ok(())
}

fn check_final_layout(image: &Image, layout: vk::ImageLayout) -> GpuResult<()> {
    if layout == vk::ImageLayout::UNDEFINED || layout == vk::ImageLayout::PREINITIALIZED {
        return Err(GpuError::Usage(format!(
            "image '{}' cannot be transitioned to {layout:?}",
            image.name
        )));
    }
    Ok(())
}

/// Transition a freshly created image from UNDEFINED to `layout` (e.g. GENERAL
/// for storage images).
pub fn transition_new(ctx: &Arc<Context>, image: &Image, layout: vk::ImageLayout) -> GpuResult<()> {
    check_final_layout(image, layout)?;
    ctx.run_commands(&format!("transition {}", image.name), |cmd| {
        // layout transition of the new image -> its first shader/transfer access (WAW on the transition)
        record_image_barrier(
            ctx,
            cmd,
            image,
            vk::ImageLayout::UNDEFINED,
            layout,
            (
                vk::PipelineStageFlags::TOP_OF_PIPE,
                vk::AccessFlags::empty(),
            ),
            consumer_of(layout),
        );
        Ok(())
    })
}

/// Record (into `cmd`) a barrier + transition and copy of `image` (currently in
/// `current_layout`, written by a compute shader) to `buffer` through
/// TRANSFER_SRC_OPTIMAL, then back to `current_layout`. Also makes the copied
/// bytes visible to host reads once the submission's fence has signalled.
///
/// Panics if `buffer` is smaller than `image.byte_size()` or `current_layout`
/// is UNDEFINED/PREINITIALIZED (programming errors; `download_image` never does this).
pub fn record_copy_to_buffer(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    image: &Image,
    current_layout: vk::ImageLayout,
    buffer: &Buffer,
) {
    assert!(
        buffer.size() >= image.byte_size(),
        "buffer '{}' ({} bytes) is too small for image '{}' ({} bytes)",
        buffer.name(),
        buffer.size(),
        image.name,
        image.byte_size()
    );
    assert!(
        current_layout != vk::ImageLayout::UNDEFINED
            && current_layout != vk::ImageLayout::PREINITIALIZED,
        "image '{}' must be in a defined layout to be copied",
        image.name
    );
    // compute (or transfer) write of the image -> transfer read by the copy (RAW)
    record_image_barrier(
        ctx,
        cmd,
        image,
        current_layout,
        vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
        PRIOR_WORK,
        (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_READ,
        ),
    );
    let region = vk::BufferImageCopy::default()
        .buffer_offset(0)
        .buffer_row_length(0)
        .buffer_image_height(0)
        .image_subresource(COLOR_LAYERS)
        .image_offset(vk::Offset3D::default())
        .image_extent(image.extent);
    // SAFETY: cmd is recording; the image is in TRANSFER_SRC_OPTIMAL after the
    // barrier above and the buffer is large enough (asserted).
    unsafe {
        ctx.device().cmd_copy_image_to_buffer(
            cmd,
            image.raw,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            buffer.raw(),
            &[region],
        )
    };
    let host_barrier = vk::BufferMemoryBarrier::default()
        .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
        .dst_access_mask(vk::AccessFlags::HOST_READ)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .buffer(buffer.raw())
        .offset(0)
        .size(vk::WHOLE_SIZE);
    // transfer write of the buffer -> host read after the fence (RAW, device-to-host visibility)
    // SAFETY: cmd is recording and the buffer is a live buffer of this device.
    unsafe {
        ctx.device().cmd_pipeline_barrier(
            cmd,
            vk::PipelineStageFlags::TRANSFER,
            vk::PipelineStageFlags::HOST,
            vk::DependencyFlags::empty(),
            &[],
            &[host_barrier],
            &[],
        )
    };
    if current_layout != vk::ImageLayout::TRANSFER_SRC_OPTIMAL {
        // transfer read by the copy -> later shader/transfer writes of the image (WAR), layout back
        record_image_barrier(
            ctx,
            cmd,
            image,
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            current_layout,
            (vk::PipelineStageFlags::TRANSFER, vk::AccessFlags::empty()),
            consumer_of(current_layout),
        );
    }
}

/// Copy the whole image to a host buffer and return its bytes (own submission).
pub fn download_image(
    ctx: &Arc<Context>,
    image: &Image,
    current_layout: vk::ImageLayout,
) -> GpuResult<Vec<u8>> {
    check_final_layout(image, current_layout)?;
    let readback = Buffer::new(
        ctx,
        &format!("{} readback", image.name),
        image.byte_size(),
        vk::BufferUsageFlags::TRANSFER_DST,
        MemoryLocation::GpuToCpu,
    )?;
    ctx.run_commands(&format!("download {}", image.name), |cmd| {
        record_copy_to_buffer(ctx, cmd, image, current_layout, &readback);
        Ok(())
    })?;
    readback.read_bytes()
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
