//! Pipeline barriers: the one place that records `vkCmdPipelineBarrier`.
//! A global memory barrier between dispatches, a buffer barrier, an image
//! barrier with its layout transition, and the transitions the passes use
//! most (a fresh image to storage, kept contents to storage). Layouts are
//! not tracked by `Image`: these take the current layout as an argument,
//! which keeps the passes explicit about their synchronisation. Every
//! caller says beside the call which hazard the barrier prevents.

use ash::vk;

use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::image::{Image, COLOR_RANGE};

/// A pipeline stage and the accesses of it a barrier orders.
pub type Scope = (vk::PipelineStageFlags, vk::AccessFlags);

/// Earlier compute/transfer work that may have written an image.
pub const PRIOR_WORK: Scope = (
    vk::PipelineStageFlags::from_raw(
        vk::PipelineStageFlags::COMPUTE_SHADER.as_raw() | vk::PipelineStageFlags::TRANSFER.as_raw(),
    ),
    vk::AccessFlags::from_raw(
        vk::AccessFlags::SHADER_WRITE.as_raw() | vk::AccessFlags::TRANSFER_WRITE.as_raw(),
    ),
);

/// Records one `vkCmdPipelineBarrier` from `src` stages to `dst` stages.
/// Callers pass barriers on live handles of `ctx`'s device only (the typed
/// functions below take `&Buffer` / `&Image`, which guarantee it).
fn record(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    (src, dst): (vk::PipelineStageFlags, vk::PipelineStageFlags),
    memory: &[vk::MemoryBarrier],
    buffers: &[vk::BufferMemoryBarrier],
    images: &[vk::ImageMemoryBarrier],
) {
    // SAFETY: cmd is in the recording state (caller contract), and every
    // buffer and image a barrier names is a live handle of this device
    // (from a `Buffer` or `Image` the caller borrows); an image barrier
    // covers its only subresource.
    unsafe {
        ctx.device().cmd_pipeline_barrier(
            cmd,
            src,
            dst,
            vk::DependencyFlags::empty(),
            memory,
            buffers,
            images,
        )
    };
}

/// Record a global memory barrier from `src` to `dst` (stages, accesses).
pub fn record_memory_barrier(ctx: &Context, cmd: vk::CommandBuffer, src: Scope, dst: Scope) {
    let barrier = vk::MemoryBarrier::default()
        .src_access_mask(src.1)
        .dst_access_mask(dst.1);
    record(ctx, cmd, (src.0, dst.0), &[barrier], &[], &[]);
}

/// Record a global barrier between two dispatches in one command buffer.
pub fn record_compute_barrier(ctx: &Context, cmd: vk::CommandBuffer) {
    // compute write -> next dispatch's read/write of the same buffers/images (RAW/WAW)
    record_memory_barrier(
        ctx,
        cmd,
        (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_WRITE,
        ),
        (
            vk::PipelineStageFlags::COMPUTE_SHADER,
            vk::AccessFlags::SHADER_READ | vk::AccessFlags::SHADER_WRITE,
        ),
    );
}

/// Record a barrier over the whole of `buffer`.
pub fn record_buffer_barrier(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    buffer: &Buffer,
    src: Scope,
    dst: Scope,
) {
    let barrier = vk::BufferMemoryBarrier::default()
        .src_access_mask(src.1)
        .dst_access_mask(dst.1)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .buffer(buffer.raw())
        .offset(0)
        .size(vk::WHOLE_SIZE);
    record(ctx, cmd, (src.0, dst.0), &[], &[barrier], &[]);
}

/// Record one image memory barrier over the whole image.
pub fn record_image_barrier(
    ctx: &Context,
    cmd: vk::CommandBuffer,
    image: &Image,
    old_layout: vk::ImageLayout,
    new_layout: vk::ImageLayout,
    src: Scope,
    dst: Scope,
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
    record(ctx, cmd, (src.0, dst.0), &[], &[], &[barrier]);
}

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
pub fn record_discard_to_general(ctx: &Context, cmd: vk::CommandBuffer, image: &Image, dst: Scope) {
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

/// Stage/access of the shader work that will use an image left in `layout`.
pub fn consumer_of(layout: vk::ImageLayout) -> Scope {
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
