//! Image barriers and the transfers that move texels between host and
//! image (uploads, downloads, layout transitions of new images). Layouts are
//! not tracked by `Image`: these take the current layout as an argument,
//! which keeps the passes explicit about their synchronisation.

use std::sync::Arc;

use ash::vk;

use gpu_allocator::MemoryLocation;

use crate::gpu::buffer::Buffer;
use crate::gpu::context::Context;
use crate::gpu::error::{GpuError, GpuResult};

use crate::gpu::image::{Image, COLOR_LAYERS, COLOR_RANGE};

/// Record the transition of a freshly created image to GENERAL for compute
/// shader storage writes.
pub fn record_fresh_for_storage(ctx: &Context, cmd: vk::CommandBuffer, image: &Image) {
    // fresh image -> shader storage writes (layout change only, nothing to wait for)
    record_discard_to_general(
        ctx,
        cmd,
        image,
        (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_WRITE,
        ),
    );
}

/// Record the transition of an image whose contents are discarded to
/// GENERAL, before the writes `dst` (stage, access).
fn record_discard_to_general(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    image: &Image,
    dst: (vk::PipelineStageFlags, vk::AccessFlags),
) {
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
        dst,
    );
}

/// Record the barrier before a shader continues an image's contents
/// (GENERAL, written by an earlier dispatch or a clear, and read back by a
/// copy).
pub fn record_kept_for_storage(ctx: &Context, cmd: vk::CommandBuffer, image: &Image) {
    // earlier shader writes and copy reads -> this shader's reads and writes
    // (read-after-write and write-after-read on the kept contents)
    record_image_barrier(
        ctx,
        cmd,
        image,
        vk::ImageLayout::GENERAL,
        vk::ImageLayout::GENERAL,
        (
            vk::PipelineStageFlags::COMPUTE_SHADER | vk::PipelineStageFlags::TRANSFER,
            vk::AccessFlags::SHADER_WRITE
                | vk::AccessFlags::TRANSFER_READ
                | vk::AccessFlags::TRANSFER_WRITE,
        ),
        (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
        ),
    );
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
        .image(image.raw())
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
    let region = vk::BufferImageCopy::default()
        .buffer_offset(0)
        .buffer_row_length(0)
        .buffer_image_height(0)
        .image_subresource(COLOR_LAYERS)
        .image_offset(vk::Offset3D::default())
        .image_extent(image.extent_3d());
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
