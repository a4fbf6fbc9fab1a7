//! GPU timestamps for timing passes.
//!
//! A `TimestampQueries` owns one timestamp query pool. Usage: `record_reset`
//! first in a command buffer, `record_write` around the work, submit (via
//! `run_commands`, which waits), then `elapsed_ms`. On devices whose compute
//! queue has no timestamp support the object still exists but records nothing
//! and reports `None`, so callers need no special case.

use std::sync::Arc;

use ash::vk;

use crate::gpu::vulkan::context::Context;
use crate::gpu::vulkan::error::{GpuError, GpuResult, VkResultExt};

/// A pool of `count` timestamp queries.
pub struct TimestampQueries {
    /// Null when the device cannot write timestamps on the compute queue.
    pool: vk::QueryPool,
    count: u32,
    name: String,
    ctx: Arc<Context>,
}

impl TimestampQueries {
    pub fn new(ctx: &Arc<Context>, name: &str, count: u32) -> GpuResult<Self> {
        if count == 0 {
            return Err(GpuError::Usage(format!(
                "timestamp pool '{name}' needs at least one query"
            )));
        }
        let mut pool = vk::QueryPool::null();
        if ctx.supports_timestamps() {
            let info = vk::QueryPoolCreateInfo::default()
                .query_type(vk::QueryType::TIMESTAMP)
                .query_count(count);
            // SAFETY: valid device; timestamp pools need no pipeline statistics flags.
            pool =
                unsafe { ctx.device().create_query_pool(&info, None) }.vk("vkCreateQueryPool")?;
            ctx.set_name(pool, name);
        }
        Ok(TimestampQueries {
            pool,
            count,
            name: name.to_string(),
            ctx: Arc::clone(ctx),
        })
    }

    /// Number of queries in the pool.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// `vkCmdResetQueryPool` over all queries; record first in the command buffer.
    pub fn record_reset(&self, cmd: vk::CommandBuffer) {
        if self.pool == vk::QueryPool::null() {
            return;
        }
        // SAFETY: cmd is recording outside a render pass (compute only); the
        // range covers exactly the pool's queries.
        unsafe {
            self.ctx
                .device()
                .cmd_reset_query_pool(cmd, self.pool, 0, self.count)
        };
    }

    /// Write timestamp `index` once all prior work reached `stage`.
    /// Panics if `index >= count` (a programming error).
    pub fn record_write(&self, cmd: vk::CommandBuffer, index: u32, stage: vk::PipelineStageFlags) {
        assert!(
            index < self.count,
            "timestamp query {index} out of range for '{}' ({} queries)",
            self.name,
            self.count
        );
        if self.pool == vk::QueryPool::null() {
            return;
        }
        // SAFETY: cmd is recording on the compute queue, which has nonzero
        // timestampValidBits (checked at creation); index is in range.
        unsafe {
            self.ctx
                .device()
                .cmd_write_timestamp(cmd, stage, self.pool, index)
        };
    }

    fn read(&self, index: u32) -> GpuResult<u64> {
        // [value, availability] per query.
        let mut data = [[0u64; 2]; 1];
        // SAFETY: index is in range; data has room for one 64-bit result plus
        // its availability word, matching the flags and the stride ash passes.
        let r = unsafe {
            self.ctx.device().get_query_pool_results(
                self.pool,
                index,
                &mut data,
                vk::QueryResultFlags::TYPE_64 | vk::QueryResultFlags::WITH_AVAILABILITY,
            )
        };
        match r {
            Ok(()) | Err(vk::Result::NOT_READY) => {}
            Err(e) => {
                return Err(crate::gpu::vulkan::error::vk_error(
                    "vkGetQueryPoolResults",
                    e,
                ))
            }
        }
        if data[0][1] == 0 {
            return Err(GpuError::Usage(format!(
                "timestamp {index} of '{}' is not available (never written, or its submission has not completed)",
                self.name
            )));
        }
        Ok(data[0][0])
    }

    /// After the submission completed: milliseconds from query `a` to query `b`
    /// (masked by timestampValidBits, scaled by timestampPeriod); `None` if the
    /// device has no timestamps.
    pub fn elapsed_ms(&self, a: u32, b: u32) -> GpuResult<Option<f64>> {
        if a >= self.count || b >= self.count {
            return Err(GpuError::Usage(format!(
                "timestamp queries {a}/{b} out of range for '{}' ({} queries)",
                self.name, self.count
            )));
        }
        if self.pool == vk::QueryPool::null() {
            return Ok(None);
        }
        let bits = self.ctx.timestamp_valid_bits();
        let mask = if bits >= 64 {
            u64::MAX
        } else {
            (1u64 << bits) - 1
        };
        let ta = self.read(a)? & mask;
        let tb = self.read(b)? & mask;
        // Wrapping difference within the valid bits handles a counter wrap.
        let ticks = tb.wrapping_sub(ta) & mask;
        Ok(Some(ticks as f64 * self.ctx.timestamp_period_ns() / 1.0e6))
    }
}

impl Drop for TimestampQueries {
    fn drop(&mut self) {
        // SAFETY: the pool belongs to this device (null is ignored) and no
        // submission using it is pending.
        unsafe { self.ctx.device().destroy_query_pool(self.pool, None) };
    }
}

/// Sum of two optional timings; `None` if either is missing (no timestamps).
pub fn add_ms(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    match (a, b) {
        (Some(a), Some(b)) => Some(a + b),
        _ => None,
    }
}
