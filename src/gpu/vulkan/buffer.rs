//! RAII Vulkan buffers backed by gpu-allocator memory.
//!
//! A `Buffer` owns its `vk::Buffer` and its allocation and holds an
//! `Arc<Context>` so the device outlives it. Host access goes through
//! [`Buffer::write_bytes`] / [`Buffer::read_bytes`] on persistently mapped memory
//! (gpu-allocator maps every host-visible block and always picks HOST_COHERENT
//! memory for `CpuToGpu`/`GpuToCpu`, so no flush/invalidate is needed). The
//! allocation sits behind a mutex so that concurrent host reads and writes of one
//! buffer from several threads cannot race on the mapped bytes.

use std::sync::{Arc, Mutex};

use ash::vk;
use gpu_allocator::vulkan::Allocation;
use gpu_allocator::MemoryLocation;

use crate::gpu::vulkan::context::{lock, Context};
use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};

/// A Vulkan buffer with its own memory allocation.
pub struct Buffer {
    raw: vk::Buffer,
    allocation: Mutex<Option<Allocation>>,
    allocation_size: u64,
    size: u64,
    name: String,
    ctx: Arc<Context>,
}

impl Buffer {
    /// Create a buffer of `size` bytes. Host-visible `location`s
    /// (`CpuToGpu`, `GpuToCpu`) are mapped and usable with `write_bytes`/`read_bytes`.
    ///
    /// Because `ComputePipeline::bind_buffer` binds the whole buffer, a uniform or
    /// storage buffer larger than the device's descriptor range limit is rejected
    /// here with [`GpuError::Limit`].
    pub fn new(
        ctx: &Arc<Context>,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: MemoryLocation,
    ) -> GpuResult<Buffer> {
        if size == 0 {
            return Err(GpuError::Usage(format!("buffer '{name}' has size 0")));
        }
        let limits = ctx.limits();
        if usage.contains(vk::BufferUsageFlags::UNIFORM_BUFFER)
            && size > u64::from(limits.max_uniform_buffer_range)
        {
            return Err(GpuError::Limit {
                what: format!("uniform buffer '{name}'"),
                detail: format!(
                    "{size} bytes, maxUniformBufferRange is {}",
                    limits.max_uniform_buffer_range
                ),
            });
        }
        if usage.contains(vk::BufferUsageFlags::STORAGE_BUFFER)
            && size > u64::from(limits.max_storage_buffer_range)
        {
            return Err(GpuError::Limit {
                what: format!("storage buffer '{name}'"),
                detail: format!(
                    "{size} bytes, maxStorageBufferRange is {}",
                    limits.max_storage_buffer_range
                ),
            });
        }
        let device = ctx.device();
        let info = vk::BufferCreateInfo::default()
            .size(size)
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device; size is nonzero and usage is caller-provided flags.
        let raw = unsafe { device.create_buffer(&info, None) }.vk("vkCreateBuffer")?;
        // From here on Drop cleans up whatever has been created.
        let mut buffer = Buffer {
            raw,
            allocation: Mutex::new(None),
            allocation_size: 0,
            size,
            name: name.to_string(),
            ctx: Arc::clone(ctx),
        };
        ctx.set_name(raw, name);
        // SAFETY: raw is a live buffer of this device.
        let requirements = unsafe { device.get_buffer_memory_requirements(raw) };
        let allocation = ctx.allocate(name, requirements, location, true)?;
        buffer.allocation_size = allocation.size();
        // SAFETY: the allocation satisfies the buffer's requirements (type bits,
        // size, alignment were passed to the allocator); the buffer is unbound.
        let bound =
            unsafe { device.bind_buffer_memory(raw, allocation.memory(), allocation.offset()) };
        // Store before checking so a failed bind still frees the memory in Drop.
        *lock(&buffer.allocation) = Some(allocation);
        bound.vk("vkBindBufferMemory")?;
        Ok(buffer)
    }

    pub fn raw(&self) -> vk::Buffer {
        self.raw
    }

    /// Requested size in bytes.
    pub fn size(&self) -> u64 {
        self.size
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Bytes actually allocated (>= `size`, includes alignment padding).
    pub fn allocation_size(&self) -> u64 {
        self.allocation_size
    }

    /// Copy `data` into the mapped buffer at `offset`. Host-visible buffers only.
    /// The caller must ensure the GPU is not using the buffer (true between
    /// `run_commands` calls, which wait for completion).
    pub fn write_bytes(&self, offset: u64, data: &[u8]) -> GpuResult<()> {
        let end = offset.checked_add(data.len() as u64);
        if end.is_none_or(|e| e > self.size) {
            return Err(GpuError::Usage(format!(
                "write of {} bytes at offset {offset} overflows buffer '{}' of {} bytes",
                data.len(),
                self.name,
                self.size
            )));
        }
        let mut guard = lock(&self.allocation);
        let mapped = guard
            .as_mut()
            .and_then(Allocation::mapped_slice_mut)
            .ok_or_else(|| self.not_mapped())?;
        // Bounds were checked against `size` <= mapped length above.
        let start = offset as usize;
        let dst = mapped
            .get_mut(start..start + data.len())
            .ok_or_else(|| self.not_mapped())?;
        dst.copy_from_slice(data);
        Ok(())
    }

    /// Copy the whole buffer (`size` bytes) out of mapped memory. Host-visible only.
    pub fn read_bytes(&self) -> GpuResult<Vec<u8>> {
        let guard = lock(&self.allocation);
        let mapped = guard
            .as_ref()
            .and_then(Allocation::mapped_slice)
            .ok_or_else(|| self.not_mapped())?;
        mapped
            .get(..self.size as usize)
            .map(<[u8]>::to_vec)
            .ok_or_else(|| self.not_mapped())
    }

    fn not_mapped(&self) -> GpuError {
        GpuError::Usage(format!(
            "buffer '{}' is not host-visible (create it with MemoryLocation::CpuToGpu or GpuToCpu)",
            self.name
        ))
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: the buffer belongs to this device and is not in use by the GPU:
        // run_commands waits for every submission before returning.
        unsafe { self.ctx.device().destroy_buffer(self.raw, None) };
        if let Some(allocation) = lock(&self.allocation).take() {
            self.ctx.free(allocation);
        }
    }
}
