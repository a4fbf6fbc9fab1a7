//! Presentation for the viewer: a swapchain on the context's window surface
//! and the upload of one 8-bit RGBA frame into its next image per call.
//!
//! The frame is composed on the CPU (the ray-cast image, as the headless
//! path produces it, plus the overlay text) and copied from a host-visible
//! staging buffer with `vkCmdCopyBufferToImage`: the swapchain images only
//! need `TRANSFER_DST`, every format of four 8-bit channels works (BGRA is
//! swizzled on the CPU), and the pixels on screen are exactly the bytes of
//! a headless PNG. Frames are synchronous (one in flight: the fence is
//! waited before returning), which keeps the semaphores simple: one for
//! acquisition, reused after the fence wait, and one "ready to present" per
//! swapchain image, since presentation may still wait on an image's
//! semaphore when the next frame starts.
//!
//! Out-of-date and suboptimal swapchains are reported to the caller, which
//! recreates at the window's new size; a zero-sized (minimised) window has
//! no swapchain and presents nothing. Surface loss and device loss are
//! errors naming the `presentation` pass.

use std::sync::Arc;

use ash::vk;
use gpu_allocator::MemoryLocation;

use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::{lock, Context};
use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};

/// How long to wait for an image or the frame's fence.
const TIMEOUT_NS: u64 = 10_000_000_000;

/// What happened to a frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Presented {
    /// Shown.
    Ok,
    /// Shown, but the swapchain no longer matches the surface well, or not
    /// shown because it is out of date: recreate before the next frame.
    Recreate,
    /// The window has no area (minimised): nothing to show.
    Minimised,
}

pub struct Swapchain {
    loader: ash::khr::swapchain::Device,
    handle: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    format: vk::Format,
    extent: [u32; 2],
    vsync: bool,
    present_mode: vk::PresentModeKHR,
    acquired: vk::Semaphore,
    ready: Vec<vk::Semaphore>,
    fence: vk::Fence,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    staging: Option<Buffer>,
    /// How many times the swapchain was (re)created.
    pub generations: u32,
    ctx: Arc<Context>,
}

fn surface_error(call: &'static str, r: vk::Result) -> GpuError {
    match r {
        vk::Result::ERROR_DEVICE_LOST => GpuError::DeviceLost("presentation".to_string()),
        vk::Result::ERROR_SURFACE_LOST_KHR => {
            GpuError::SurfaceLost(format!("presentation ({call})"))
        }
        _ => GpuError::Pass {
            pass: "presentation".to_string(),
            call,
            result: r,
        },
    }
}

impl Swapchain {
    /// A swapchain for a window of `size` pixels (used when the surface
    /// leaves the extent to the application), FIFO if `vsync`, else
    /// MAILBOX or IMMEDIATE where available.
    pub fn new(ctx: &Arc<Context>, size: [u32; 2], vsync: bool) -> GpuResult<Swapchain> {
        if ctx.surface().is_none() {
            return Err(GpuError::Usage(
                "the context was made without a window (ContextOptions::window)".to_string(),
            ));
        }
        let d = ctx.device();
        let loader = ash::khr::swapchain::Device::new(ctx.instance(), d);
        let sem = || {
            // SAFETY: valid device, default create info.
            unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                .vk("vkCreateSemaphore")
        };
        let acquired = sem()?;
        // SAFETY: valid device; signaled so the first wait returns at once.
        let fence = unsafe {
            d.create_fence(
                &vk::FenceCreateInfo::default().flags(vk::FenceCreateFlags::SIGNALED),
                None,
            )
        }
        .vk("vkCreateFence")?;
        let pool_info = vk::CommandPoolCreateInfo::default()
            .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER)
            .queue_family_index(ctx.queue_family_index());
        // SAFETY: valid device and the context's queue family.
        let pool = unsafe { d.create_command_pool(&pool_info, None) }.vk("vkCreateCommandPool")?;
        let mut sc = Swapchain {
            loader,
            handle: vk::SwapchainKHR::null(),
            images: Vec::new(),
            format: vk::Format::UNDEFINED,
            extent: [0, 0],
            vsync,
            present_mode: vk::PresentModeKHR::FIFO,
            acquired,
            ready: Vec::new(),
            fence,
            pool,
            cmd: vk::CommandBuffer::null(),
            staging: None,
            generations: 0,
            ctx: ctx.clone(),
        };
        ctx.set_name(acquired, "swapchain image acquired");
        ctx.set_name(fence, "frame fence");
        ctx.set_name(pool, "presentation");
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: the pool was just created and is used by this object only.
        sc.cmd = unsafe { d.allocate_command_buffers(&alloc) }
            .vk("vkAllocateCommandBuffers")?
            .into_iter()
            .next()
            .ok_or_else(|| GpuError::Usage("no command buffer allocated".to_string()))?;
        sc.recreate(size, vsync)?;
        Ok(sc)
    }

    /// The image size frames must have (`[0, 0]` while minimised).
    pub fn extent(&self) -> [u32; 2] {
        self.extent
    }

    pub fn format(&self) -> vk::Format {
        self.format
    }

    pub fn present_mode(&self) -> vk::PresentModeKHR {
        self.present_mode
    }

    pub fn vsync(&self) -> bool {
        self.vsync
    }

    /// Recreates the swapchain for a window now `size` pixels (after a
    /// resize, an out-of-date report, or a vsync change).
    pub fn recreate(&mut self, size: [u32; 2], vsync: bool) -> GpuResult<()> {
        let ctx = self.ctx.clone();
        let d = ctx.device();
        let Some((surface, sl)) = ctx.surface() else {
            return Err(GpuError::Usage("no surface".to_string()));
        };
        // SAFETY: the fence belongs to this device; waiting has no other precondition.
        unsafe { d.wait_for_fences(&[self.fence], true, TIMEOUT_NS) }
            .map_err(|r| surface_error("vkWaitForFences", r))?;
        let pd = ctx.physical_device();
        // SAFETY: live physical device and surface.
        let caps = unsafe { sl.get_physical_device_surface_capabilities(pd, surface) }
            .map_err(|r| surface_error("vkGetPhysicalDeviceSurfaceCapabilitiesKHR", r))?;
        let extent = if caps.current_extent.width == u32::MAX {
            [
                size[0].clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                size[1].clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            ]
        } else {
            [caps.current_extent.width, caps.current_extent.height]
        };
        self.vsync = vsync;
        if extent[0] == 0 || extent[1] == 0 {
            self.destroy_swapchain();
            self.extent = [0, 0];
            return Ok(());
        }
        if !caps
            .supported_usage_flags
            .contains(vk::ImageUsageFlags::TRANSFER_DST)
        {
            return Err(GpuError::Usage(
                "the window surface does not accept transfers into its images".to_string(),
            ));
        }
        // SAFETY: live physical device and surface.
        let formats = unsafe { sl.get_physical_device_surface_formats(pd, surface) }
            .map_err(|r| surface_error("vkGetPhysicalDeviceSurfaceFormatsKHR", r))?;
        let preferred = [
            vk::Format::B8G8R8A8_UNORM,
            vk::Format::R8G8B8A8_UNORM,
            vk::Format::B8G8R8A8_SRGB,
            vk::Format::R8G8B8A8_SRGB,
        ];
        let chosen = preferred
            .iter()
            .find_map(|p| formats.iter().find(|f| f.format == *p))
            .copied()
            .ok_or_else(|| {
                GpuError::Usage(format!(
                    "the window surface offers no 8-bit RGBA/BGRA format (it offers {:?})",
                    formats.iter().map(|f| f.format).collect::<Vec<_>>()
                ))
            })?;
        // SAFETY: live physical device and surface.
        let modes = unsafe { sl.get_physical_device_surface_present_modes(pd, surface) }
            .map_err(|r| surface_error("vkGetPhysicalDeviceSurfacePresentModesKHR", r))?;
        self.present_mode = if vsync {
            vk::PresentModeKHR::FIFO
        } else {
            [vk::PresentModeKHR::MAILBOX, vk::PresentModeKHR::IMMEDIATE]
                .into_iter()
                .find(|m| modes.contains(m))
                .unwrap_or(vk::PresentModeKHR::FIFO)
        };
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(surface)
            .min_image_count(count)
            .image_format(chosen.format)
            .image_color_space(chosen.color_space)
            .image_extent(vk::Extent2D {
                width: extent[0],
                height: extent[1],
            })
            .image_array_layers(1)
            .image_usage(vk::ImageUsageFlags::TRANSFER_DST)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            .present_mode(self.present_mode)
            .clipped(true)
            .old_swapchain(self.handle);
        // SAFETY: the create info references a live surface and the old
        // swapchain (retired by this call, destroyed just below); no frame is
        // in flight (the fence was waited).
        let handle = unsafe { self.loader.create_swapchain(&info, None) }
            .map_err(|r| surface_error("vkCreateSwapchainKHR", r))?;
        self.destroy_swapchain();
        self.handle = handle;
        ctx.set_name(handle, "swapchain");
        // SAFETY: the swapchain was just created from this loader's device.
        self.images = unsafe { self.loader.get_swapchain_images(handle) }
            .map_err(|r| surface_error("vkGetSwapchainImagesKHR", r))?;
        for (i, &img) in self.images.iter().enumerate() {
            ctx.set_name(img, &format!("swapchain image {i}"));
        }
        while self.ready.len() < self.images.len() {
            // SAFETY: valid device, default create info.
            let s = unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                .vk("vkCreateSemaphore")?;
            ctx.set_name(s, &format!("swapchain image {} ready", self.ready.len()));
            self.ready.push(s);
        }
        self.format = chosen.format;
        self.extent = extent;
        self.generations += 1;
        Ok(())
    }

    /// Destroys the swapchain handle (not the semaphores, fence or pool).
    fn destroy_swapchain(&mut self) {
        if self.handle != vk::SwapchainKHR::null() {
            let d = self.ctx.device();
            // SAFETY: the queue may still hold presentation requests that
            // wait on this swapchain's semaphores; idle the device first.
            let _ = unsafe { d.device_wait_idle() };
            // SAFETY: no frame is in flight and the handle is not used again.
            unsafe { self.loader.destroy_swapchain(self.handle, None) };
            self.handle = vk::SwapchainKHR::null();
            self.images.clear();
        }
    }

    /// Shows one frame of `extent()` pixels, `rgba` holding 4 bytes per pixel
    /// (R, G, B, A) row by row from the top.
    pub fn present(&mut self, rgba: &[u8]) -> GpuResult<Presented> {
        if self.handle == vk::SwapchainKHR::null() {
            return Ok(Presented::Minimised);
        }
        let [w, h] = self.extent;
        let bytes = u64::from(w) * u64::from(h) * 4;
        if rgba.len() as u64 != bytes {
            return Err(GpuError::Usage(format!(
                "frame has {} bytes, the {w}x{h} swapchain needs {bytes}",
                rgba.len()
            )));
        }
        let ctx = self.ctx.clone();
        let d = ctx.device();
        if ctx.lost_during().is_some() {
            return Err(GpuError::DeviceLost("presentation".to_string()));
        }
        // SAFETY: the fence belongs to this device.
        unsafe { d.wait_for_fences(&[self.fence], true, TIMEOUT_NS) }
            .map_err(|r| surface_error("vkWaitForFences", r))?;
        // SAFETY: live swapchain; the acquire semaphore is unsignaled (its last
        // wait completed before the fence above was signaled).
        let index = match unsafe {
            self.loader.acquire_next_image(
                self.handle,
                TIMEOUT_NS,
                self.acquired,
                vk::Fence::null(),
            )
        } {
            Ok((i, _suboptimal)) => i,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => return Ok(Presented::Recreate),
            Err(vk::Result::TIMEOUT) | Err(vk::Result::NOT_READY) => {
                return Err(GpuError::Timeout(
                    "presentation (acquiring an image)".to_string(),
                ))
            }
            Err(r) => return Err(surface_error("vkAcquireNextImageKHR", r)),
        };
        let image = self.images[index as usize];

        let fits = matches!(&self.staging, Some(b) if b.size() == bytes);
        if !fits {
            self.staging = None;
            self.staging = Some(Buffer::new(
                &ctx,
                "frame staging",
                bytes,
                vk::BufferUsageFlags::TRANSFER_SRC,
                MemoryLocation::CpuToGpu,
            )?);
        }
        let Some(staging) = self.staging.as_ref() else {
            return Err(GpuError::Usage("staging buffer missing".to_string()));
        };
        if matches!(
            self.format,
            vk::Format::B8G8R8A8_UNORM | vk::Format::B8G8R8A8_SRGB
        ) {
            let mut bgra = rgba.to_vec();
            for px in bgra.chunks_exact_mut(4) {
                px.swap(0, 2);
            }
            staging.write_bytes(0, &bgra)?;
        } else {
            staging.write_bytes(0, rgba)?;
        }

        let cmd = self.cmd;
        let range = vk::ImageSubresourceRange {
            aspect_mask: vk::ImageAspectFlags::COLOR,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: 0,
            layer_count: 1,
        };
        // SAFETY: the command buffer is not in use (the fence was waited) and
        // its pool allows resetting individual buffers.
        unsafe {
            d.reset_command_buffer(cmd, vk::CommandBufferResetFlags::empty())
                .vk("vkResetCommandBuffer")?;
            d.begin_command_buffer(
                cmd,
                &vk::CommandBufferBeginInfo::default()
                    .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
            )
            .vk("vkBeginCommandBuffer")?;
        }
        // Write-after-read: the copy must not overwrite the image before the
        // presentation engine is done with it (ordered after the acquire
        // semaphore wait at the transfer stage); old contents are discarded.
        let to_dst = vk::ImageMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::empty())
            .dst_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .old_layout(vk::ImageLayout::UNDEFINED)
            .new_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(range);
        // Read-after-write: presentation reads the copied pixels (visibility
        // to the presentation engine comes with the semaphore signal).
        let to_present = vk::ImageMemoryBarrier::default()
            .src_access_mask(vk::AccessFlags::TRANSFER_WRITE)
            .dst_access_mask(vk::AccessFlags::empty())
            .old_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .new_layout(vk::ImageLayout::PRESENT_SRC_KHR)
            .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
            .image(image)
            .subresource_range(range);
        let region = vk::BufferImageCopy::default()
            .image_subresource(vk::ImageSubresourceLayers {
                aspect_mask: vk::ImageAspectFlags::COLOR,
                mip_level: 0,
                base_array_layer: 0,
                layer_count: 1,
            })
            .image_extent(vk::Extent3D {
                width: w,
                height: h,
                depth: 1,
            });
        // SAFETY: cmd is recording; the image is the acquired swapchain image
        // and the staging buffer holds exactly w*h*4 bytes.
        unsafe {
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::TRANSFER,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_dst],
            );
            d.cmd_copy_buffer_to_image(
                cmd,
                staging.raw(),
                image,
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                &[region],
            );
            d.cmd_pipeline_barrier(
                cmd,
                vk::PipelineStageFlags::TRANSFER,
                vk::PipelineStageFlags::BOTTOM_OF_PIPE,
                vk::DependencyFlags::empty(),
                &[],
                &[],
                &[to_present],
            );
            d.end_command_buffer(cmd).vk("vkEndCommandBuffer")?;
        }
        let ready = self.ready[index as usize];
        let waits = [self.acquired];
        let stages = [vk::PipelineStageFlags::TRANSFER];
        let cmds = [cmd];
        let signals = [ready];
        let submit = vk::SubmitInfo::default()
            .wait_semaphores(&waits)
            .wait_dst_stage_mask(&stages)
            .command_buffers(&cmds)
            .signal_semaphores(&signals);
        let (queue, queue_lock) = ctx.queue();
        let _guard = lock(queue_lock);
        // SAFETY: the fence is signaled (waited above) and no longer in use.
        unsafe { d.reset_fences(&[self.fence]) }.vk("vkResetFences")?;
        // SAFETY: the queue is externally synchronised by its lock; every
        // handle in the submit info is live.
        unsafe { d.queue_submit(queue, &[submit], self.fence) }
            .map_err(|r| surface_error("vkQueueSubmit", r))?;
        let swapchains = [self.handle];
        let indices = [index];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&signals)
            .swapchains(&swapchains)
            .image_indices(&indices);
        let result = match ctx.take_injected("presentation") {
            // The submit above still runs, so nothing is left pending.
            Some(r) => Err(r),
            // SAFETY: as above; the image index was acquired from this swapchain.
            None => unsafe { self.loader.queue_present(queue, &present) },
        };
        let shown = match result {
            Ok(false) => Presented::Ok,
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Presented::Recreate,
            Err(vk::Result::ERROR_DEVICE_LOST) => return Err(ctx.device_lost("presentation")),
            Err(r) => return Err(surface_error("vkQueuePresentKHR", r)),
        };
        Ok(shown)
    }
}

impl Drop for Swapchain {
    fn drop(&mut self) {
        let ctx = self.ctx.clone();
        let d = ctx.device();
        // SAFETY: waiting idle makes every object below unused.
        let _ = unsafe { d.device_wait_idle() };
        self.destroy_swapchain();
        // SAFETY: the device is idle, so none of these is in use; each is
        // destroyed exactly once.
        unsafe {
            for &s in &self.ready {
                d.destroy_semaphore(s, None);
            }
            d.destroy_semaphore(self.acquired, None);
            d.destroy_fence(self.fence, None);
            d.destroy_command_pool(self.pool, None);
        }
    }
}
