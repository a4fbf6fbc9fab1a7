//! Moving bytes between host and device: uploads of images through
//! host-visible staging buffers, readbacks of images, clears, and
//! the layout transition of a new image. Each runs its own submission and
//! waits for it (`Context::run_commands`), so a staging buffer is free
//! again when the call returns; `record_copy_to_buffer` is the one piece
//! a pass records into its own command buffer (the ray casters' readback).

use std::sync::Arc;

use ash::vk;

use gpu_allocator::MemoryLocation;

use crate::gpu::vulkan::barrier::{
    consumer_of, record_buffer_barrier, record_discard_to_general, record_image_barrier, PRIOR_WORK,
};
use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::{GpuError, GpuResult};
use crate::gpu::vulkan::image::{Image, COLOR_LAYERS, COLOR_RANGE};

/// Largest staging buffer `upload_image` uses (whole z-slices per chunk).
const UPLOAD_CHUNK_BYTES: u64 = 64 * 1024 * 1024;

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
            image.name(),
            image.format(),
            image.byte_size(),
            bytes.len()
        )));
    }
    check_final_layout(image, final_layout)?;
    // Stage whole z-slices, at most UPLOAD_CHUNK_BYTES at a time (one slice at
    // least), so big volumes need neither a huge staging buffer nor one
    // allocation beyond maxMemoryAllocationSize.
    let [w, h, d] = image.extent();
    let slice_bytes = u64::from(w) * u64::from(h) * u64::from(Image::texel_size(image.format()));
    let slices_per_chunk = (UPLOAD_CHUNK_BYTES / slice_bytes).clamp(1, u64::from(d)) as u32;
    let staging = Buffer::new(
        ctx,
        &format!("{} staging", image.name()),
        u64::from(slices_per_chunk) * slice_bytes,
        vk::BufferUsageFlags::TRANSFER_SRC,
        MemoryLocation::CpuToGpu,
    )?;
    let label = format!("upload {}", image.name());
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
            let region = slices_region(
                z0,
                vk::Extent3D {
                    width: w,
                    height: h,
                    depth: n,
                },
            );
            // SAFETY: cmd is recording; the staging buffer holds exactly the n
            // slices copied, the region lies inside the image, and the image is
            // in TRANSFER_DST_OPTIMAL (first barrier, or the previous chunk).
            unsafe {
                ctx.device().cmd_copy_buffer_to_image(
                    cmd,
                    staging.raw(),
                    image.raw(),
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
            image.name()
        )));
    }
    Ok(())
}

/// Transition a freshly created image from UNDEFINED to `layout` (e.g. GENERAL
/// for storage images).
pub fn transition_new(ctx: &Arc<Context>, image: &Image, layout: vk::ImageLayout) -> GpuResult<()> {
    check_final_layout(image, layout)?;
    ctx.run_commands(&format!("transition {}", image.name()), |cmd| {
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
        image.name(),
        image.byte_size()
    );
    assert!(
        current_layout != vk::ImageLayout::UNDEFINED
            && current_layout != vk::ImageLayout::PREINITIALIZED,
        "image '{}' must be in a defined layout to be copied",
        image.name()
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
    let region = slices_region(0, image.extent_3d());
    // SAFETY: cmd is recording; the image is in TRANSFER_SRC_OPTIMAL after the
    // barrier above and the buffer is large enough (asserted).
    unsafe {
        ctx.device().cmd_copy_image_to_buffer(
            cmd,
            image.raw(),
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
            buffer.raw(),
            &[region],
        )
    };
    // transfer write of the buffer -> host read after the fence (RAW, device-to-host visibility)
    record_buffer_barrier(
        ctx,
        cmd,
        buffer,
        (
            vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::TRANSFER_WRITE,
        ),
        (vk::PipelineStageFlags::HOST, vk::AccessFlags::HOST_READ),
    );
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
        &format!("{} readback", image.name()),
        image.byte_size(),
        vk::BufferUsageFlags::TRANSFER_DST,
        MemoryLocation::GpuToCpu,
    )?;
    ctx.run_commands(&format!("download {}", image.name()), |cmd| {
        record_copy_to_buffer(ctx, cmd, image, current_layout, &readback);
        Ok(())
    })?;
    readback.read_bytes()
}

/// The copy of whole z-slices `z0 ..` of `extent` (tightly packed in the
/// buffer from its start) to or from an image.
fn slices_region(z0: u32, extent: vk::Extent3D) -> vk::BufferImageCopy {
    vk::BufferImageCopy::default()
        .buffer_offset(0)
        .buffer_row_length(0)
        .buffer_image_height(0)
        .image_subresource(COLOR_LAYERS)
        .image_offset(vk::Offset3D {
            x: 0,
            y: 0,
            z: z0 as i32,
        })
        .image_extent(extent)
}

/// Fills each image with its value (RGBA, float formats) and leaves it
/// GENERAL; its contents before are discarded.
pub fn clear_images(ctx: &Context, label: &str, images: &[(&Image, [f32; 4])]) -> GpuResult<()> {
    ctx.run_commands(label, |cmd| {
        for (image, value) in images {
            // discarded contents -> the clear's writes (layout change only)
            record_discard_to_general(
                ctx,
                cmd,
                image,
                (
                    vk::PipelineStageFlags::TRANSFER,
                    vk::AccessFlags::TRANSFER_WRITE,
                ),
            );
            let colour = vk::ClearColorValue { float32: *value };
            // SAFETY: the image is live, GENERAL (just transitioned) and was
            // created with TRANSFER_DST; cmd is recording.
            unsafe {
                ctx.device().cmd_clear_color_image(
                    cmd,
                    image.raw(),
                    vk::ImageLayout::GENERAL,
                    &colour,
                    &[COLOR_RANGE],
                );
            }
        }
        Ok(())
    })
}
