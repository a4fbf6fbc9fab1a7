//! Submission: every pass records into a fresh transient command pool and
//! waits on its own fence (60 s timeout; 600 s on a CPU device, whose
//! ray-casting dispatches are sized to take up to a few minutes in the worst
//! case, `gpu::passes::raycast::TILE_SAMPLES_CPU`), so recording needs no lock and
//! nested use is fine; only the queue is behind a mutex. A timeout or device
//! loss is reported with the pass's name, the loss is remembered (no later
//! work is submitted), and a pool the GPU may still use is orphaned and
//! destroyed after `vkDeviceWaitIdle` when the context drops. Faults can be
//! injected per pass, for testing the paths real drivers cannot be made to
//! take on demand.

use ash::vk;

use crate::gpu::vulkan::context::{lock, Context};
use crate::gpu::vulkan::error::{vk_error, GpuError, GpuResult, VkResultExt};

/// How long `run_commands` waits for its fence.
const FENCE_TIMEOUT_NS: u64 = 60_000_000_000;

/// How long `run_commands` waits for its fence on a CPU device: a CPU
/// implementation cannot hang the way a GPU can (precast's loops are
/// bounded, and llvmpipe ends any loop after 65535 iterations), so the
/// timeout only has to outlast the longest dispatch the ray-casting tiles
/// allow there.
const FENCE_TIMEOUT_CPU_NS: u64 = 600_000_000_000;

/// Command pool + fence that could not be destroyed because the GPU may still
/// use them (timeout / device loss); destroyed after `vkDeviceWaitIdle` in Drop.
pub(crate) struct Orphan {
    pub(crate) pool: vk::CommandPool,
    pub(crate) fence: vk::Fence,
}

impl Context {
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
    /// fence (timeout 60 s, 600 s on a CPU device -> [`GpuError::Timeout`]),
    /// free the command buffer.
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
        let timeout = if self.is_cpu() {
            FENCE_TIMEOUT_CPU_NS
        } else {
            FENCE_TIMEOUT_NS
        };
        match unsafe { d.wait_for_fences(&[sub.fence], true, timeout) } {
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
