//! Compute pipelines with their own descriptor set.
//!
//! precast's passes are small fixed shaders with a handful of bindings in set
//! 0, executed one submission at a time. So each `ComputePipeline` owns its
//! layouts, a tiny descriptor pool and exactly one descriptor set that is
//! updated in place (`bind_*`) before recording; callers rebind between uses.
//! The binding kinds are declared up front so the `bind_*` calls can check that
//! a resource of the right kind goes to each slot.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

use ash::vk;

use crate::gpu::vulkan::buffer::Buffer;
use crate::gpu::vulkan::context::{lock, Context};
use crate::gpu::vulkan::error::{vk_error, GpuError, GpuResult, VkResultExt};
use crate::gpu::vulkan::image::{Image, Sampler};

const SPIRV_MAGIC: u32 = 0x0723_0203;

/// What a binding of set 0 holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BindingKind {
    UniformBuffer,
    StorageBuffer,
    SampledImage,
    StorageImage,
    Sampler,
}

impl BindingKind {
    fn descriptor_type(self) -> vk::DescriptorType {
        match self {
            BindingKind::UniformBuffer => vk::DescriptorType::UNIFORM_BUFFER,
            BindingKind::StorageBuffer => vk::DescriptorType::STORAGE_BUFFER,
            BindingKind::SampledImage => vk::DescriptorType::SAMPLED_IMAGE,
            BindingKind::StorageImage => vk::DescriptorType::STORAGE_IMAGE,
            BindingKind::Sampler => vk::DescriptorType::SAMPLER,
        }
    }
}

/// Convert little-endian SPIR-V bytes to words, checking length and magic.
fn spirv_words(name: &str, spirv: &[u8]) -> GpuResult<Vec<u32>> {
    if spirv.len() < 20 || spirv.len() % 4 != 0 {
        return Err(GpuError::Spirv(format!(
            "{name} ({} bytes, not a whole number of 32-bit words or shorter than a header)",
            spirv.len()
        )));
    }
    let words: Vec<u32> = spirv
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    if words[0] != SPIRV_MAGIC {
        return Err(GpuError::Spirv(format!(
            "{name} (bad magic {:#010x}, expected little-endian {SPIRV_MAGIC:#010x})",
            words[0]
        )));
    }
    Ok(words)
}

/// A compute pipeline plus the one descriptor set its dispatches use.
pub struct ComputePipeline {
    pipeline: vk::Pipeline,
    pipeline_layout: vk::PipelineLayout,
    set_layout: vk::DescriptorSetLayout,
    pool: vk::DescriptorPool,
    set: vk::DescriptorSet,
    bindings: Vec<BindingKind>,
    /// vkUpdateDescriptorSets needs the set externally synchronised.
    update_lock: Mutex<()>,
    name: String,
    /// Wall time of building the module, layouts and pipeline.
    build_ms: f64,
    /// Whether a dispatch was recorded with it (drivers may finish
    /// compiling a pipeline at its first use: llvmpipe does).
    dispatched: AtomicBool,
    ctx: Arc<Context>,
}

impl ComputePipeline {
    /// `spirv` is little-endian SPIR-V (entry point `main`); binding `i` of set 0
    /// has kind `bindings[i]`; `spec` holds `(constant_id, u32 value)` pairs.
    pub fn new(
        ctx: &Arc<Context>,
        name: &str,
        spirv: &[u8],
        bindings: &[BindingKind],
        spec: &[(u32, u32)],
    ) -> GpuResult<ComputePipeline> {
        let words = spirv_words(name, spirv)?;
        let t0 = Instant::now();
        let device = ctx.device();
        // Handles are filled in as they are created; Drop destroys the non-null ones.
        let mut p = ComputePipeline {
            pipeline: vk::Pipeline::null(),
            pipeline_layout: vk::PipelineLayout::null(),
            set_layout: vk::DescriptorSetLayout::null(),
            pool: vk::DescriptorPool::null(),
            set: vk::DescriptorSet::null(),
            bindings: bindings.to_vec(),
            update_lock: Mutex::new(()),
            name: name.to_string(),
            build_ms: 0.0,
            dispatched: AtomicBool::new(false),
            ctx: Arc::clone(ctx),
        };

        let layout_bindings: Vec<vk::DescriptorSetLayoutBinding> = bindings
            .iter()
            .enumerate()
            .map(|(i, kind)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(i as u32)
                    .descriptor_type(kind.descriptor_type())
                    .descriptor_count(1)
                    .stage_flags(vk::ShaderStageFlags::COMPUTE)
            })
            .collect();
        let set_layout_info =
            vk::DescriptorSetLayoutCreateInfo::default().bindings(&layout_bindings);
        // SAFETY: valid device; bindings are distinct, count 1, compute stage.
        p.set_layout = unsafe { device.create_descriptor_set_layout(&set_layout_info, None) }
            .vk("vkCreateDescriptorSetLayout")?;
        ctx.set_name(p.set_layout, &format!("{name} set layout"));

        let set_layouts = [p.set_layout];
        let layout_info = vk::PipelineLayoutCreateInfo::default().set_layouts(&set_layouts);
        // SAFETY: the set layout was just created on this device.
        p.pipeline_layout = unsafe { device.create_pipeline_layout(&layout_info, None) }
            .vk("vkCreatePipelineLayout")?;
        ctx.set_name(p.pipeline_layout, &format!("{name} pipeline layout"));

        let module_info = vk::ShaderModuleCreateInfo::default().code(&words);
        // SAFETY: the code is word-aligned SPIR-V with a valid magic number; the
        // driver (and validation, when on) checks the rest.
        let module = unsafe { device.create_shader_module(&module_info, None) }
            .vk("vkCreateShaderModule")?;
        let module = ShaderModule { ctx, raw: module };
        ctx.set_name(module.raw, name);

        let spec_entries: Vec<vk::SpecializationMapEntry> = spec
            .iter()
            .enumerate()
            .map(|(i, &(id, _))| vk::SpecializationMapEntry {
                constant_id: id,
                offset: (i * 4) as u32,
                size: 4,
            })
            .collect();
        let spec_data: Vec<u8> = spec.iter().flat_map(|&(_, v)| v.to_ne_bytes()).collect();
        let spec_info = vk::SpecializationInfo::default()
            .map_entries(&spec_entries)
            .data(&spec_data);
        let mut stage = vk::PipelineShaderStageCreateInfo::default()
            .stage(vk::ShaderStageFlags::COMPUTE)
            .module(module.raw)
            .name(c"main");
        if !spec.is_empty() {
            stage = stage.specialization_info(&spec_info);
        }
        let pipeline_info = vk::ComputePipelineCreateInfo::default()
            .stage(stage)
            .layout(p.pipeline_layout);
        // SAFETY: module and layout are live objects of this device; all
        // referenced arrays outlive the call.
        let created = unsafe {
            device.create_compute_pipelines(ctx.pipeline_cache(), &[pipeline_info], None)
        };
        p.pipeline = match created {
            Ok(v) => v
                .into_iter()
                .next()
                .ok_or_else(|| vk_error("vkCreateComputePipelines", vk::Result::ERROR_UNKNOWN))?,
            Err((partial, e)) => {
                for pl in partial {
                    // SAFETY: any handle returned alongside an error is null or
                    // unused; destroying null is a no-op.
                    unsafe { device.destroy_pipeline(pl, None) };
                }
                return Err(vk_error("vkCreateComputePipelines", e));
            }
        };
        ctx.set_name(p.pipeline, name);
        ctx.pipeline_created();
        drop(module);
        p.build_ms = t0.elapsed().as_secs_f64() * 1e3;

        if !bindings.is_empty() {
            let mut sizes: Vec<vk::DescriptorPoolSize> = Vec::new();
            for kind in bindings {
                let ty = kind.descriptor_type();
                match sizes.iter_mut().find(|s| s.ty == ty) {
                    Some(s) => s.descriptor_count += 1,
                    None => sizes.push(vk::DescriptorPoolSize {
                        ty,
                        descriptor_count: 1,
                    }),
                }
            }
            let pool_info = vk::DescriptorPoolCreateInfo::default()
                .max_sets(1)
                .pool_sizes(&sizes);
            // SAFETY: valid device; sizes are nonzero and cover exactly one set.
            p.pool = unsafe { device.create_descriptor_pool(&pool_info, None) }
                .vk("vkCreateDescriptorPool")?;
            ctx.set_name(p.pool, &format!("{name} descriptor pool"));
            let alloc_info = vk::DescriptorSetAllocateInfo::default()
                .descriptor_pool(p.pool)
                .set_layouts(&set_layouts);
            // SAFETY: the pool has room for exactly this one set of this layout.
            p.set = unsafe { device.allocate_descriptor_sets(&alloc_info) }
                .vk("vkAllocateDescriptorSets")?
                .into_iter()
                .next()
                .ok_or_else(|| vk_error("vkAllocateDescriptorSets", vk::Result::ERROR_UNKNOWN))?;
            ctx.set_name(p.set, &format!("{name} descriptor set"));
        }
        Ok(p)
    }

    pub fn raw(&self) -> vk::Pipeline {
        self.pipeline
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// Wall time `new` took (shader module, layouts, pipeline), ms.
    pub fn build_ms(&self) -> f64 {
        self.build_ms
    }

    /// Whether a dispatch has been recorded with this pipeline.
    pub fn dispatched(&self) -> bool {
        self.dispatched.load(Ordering::Relaxed)
    }

    pub fn layout(&self) -> vk::PipelineLayout {
        self.pipeline_layout
    }

    pub fn bindings(&self) -> &[BindingKind] {
        &self.bindings
    }

    /// Kind declared for `binding`; panics on a binding the pipeline does not have
    /// or a kind mismatch (programming errors in pass code, not runtime conditions).
    fn expect_kind(&self, binding: u32, allowed: &[BindingKind]) -> BindingKind {
        let kind = self.bindings.get(binding as usize).copied();
        match kind {
            Some(k) if allowed.contains(&k) => k,
            _ => panic!(
                "pipeline '{}': binding {binding} is {kind:?}, cannot bind a {allowed:?} resource",
                self.name
            ),
        }
    }

    fn write(&self, write: vk::WriteDescriptorSet<'_>) {
        let _guard = lock(&self.update_lock);
        // SAFETY: the set is live and externally synchronised by update_lock, the
        // write matches the declared binding kind (checked by expect_kind), and no
        // submission using the set is pending because run_commands waits.
        unsafe { self.ctx.device().update_descriptor_sets(&[write], &[]) };
    }

    /// Bind the whole `buffer` as a uniform or storage buffer (per the binding's kind).
    pub fn bind_buffer(&self, binding: u32, buffer: &Buffer) {
        let kind = self.expect_kind(
            binding,
            &[BindingKind::UniformBuffer, BindingKind::StorageBuffer],
        );
        let info = [vk::DescriptorBufferInfo {
            buffer: buffer.raw(),
            offset: 0,
            range: vk::WHOLE_SIZE,
        }];
        self.write(
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(binding)
                .descriptor_type(kind.descriptor_type())
                .buffer_info(&info),
        );
    }

    /// Bind `image` as a sampled image in SHADER_READ_ONLY_OPTIMAL layout.
    pub fn bind_sampled_image(&self, binding: u32, image: &Image) {
        self.bind_sampled_image_in_layout(
            binding,
            image,
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
        );
    }

    /// Bind `image` as a sampled image that will be in `layout` (e.g. GENERAL when
    /// the image is also written as a storage image by another pass).
    pub fn bind_sampled_image_in_layout(
        &self,
        binding: u32,
        image: &Image,
        layout: vk::ImageLayout,
    ) {
        self.expect_kind(binding, &[BindingKind::SampledImage]);
        self.write_image(binding, image, layout, vk::DescriptorType::SAMPLED_IMAGE);
    }

    /// Bind the alpha of `image` as a sampled image reading it as red
    /// (`Image::alpha_view`), in `layout`; panics if the image has no such
    /// view (a programming error in pass code, as a kind mismatch is).
    pub fn bind_sampled_alpha(&self, binding: u32, image: &Image, layout: vk::ImageLayout) {
        self.expect_kind(binding, &[BindingKind::SampledImage]);
        let Some(view) = image.alpha_view() else {
            panic!(
                "pipeline '{}': image '{}' has no alpha view",
                self.name,
                image.name()
            )
        };
        self.write_view(binding, view, layout, vk::DescriptorType::SAMPLED_IMAGE);
    }

    /// Bind `image` as a storage image in GENERAL layout.
    pub fn bind_storage_image(&self, binding: u32, image: &Image) {
        self.expect_kind(binding, &[BindingKind::StorageImage]);
        self.write_image(
            binding,
            image,
            vk::ImageLayout::GENERAL,
            vk::DescriptorType::STORAGE_IMAGE,
        );
    }

    fn write_image(
        &self,
        binding: u32,
        image: &Image,
        layout: vk::ImageLayout,
        ty: vk::DescriptorType,
    ) {
        self.write_view(binding, image.view(), layout, ty);
    }

    fn write_view(
        &self,
        binding: u32,
        view: vk::ImageView,
        layout: vk::ImageLayout,
        ty: vk::DescriptorType,
    ) {
        let info = [vk::DescriptorImageInfo {
            sampler: vk::Sampler::null(),
            image_view: view,
            image_layout: layout,
        }];
        self.write(
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(binding)
                .descriptor_type(ty)
                .image_info(&info),
        );
    }

    pub fn bind_sampler(&self, binding: u32, sampler: &Sampler) {
        self.expect_kind(binding, &[BindingKind::Sampler]);
        let info = [vk::DescriptorImageInfo {
            sampler: sampler.raw(),
            image_view: vk::ImageView::null(),
            image_layout: vk::ImageLayout::UNDEFINED,
        }];
        self.write(
            vk::WriteDescriptorSet::default()
                .dst_set(self.set)
                .dst_binding(binding)
                .descriptor_type(vk::DescriptorType::SAMPLER)
                .image_info(&info),
        );
    }

    /// Record bind pipeline + descriptor set.
    fn record_bind(&self, cmd: vk::CommandBuffer) {
        self.dispatched.store(true, Ordering::Relaxed);
        let device = self.ctx.device();
        // SAFETY: cmd is recording (callers' contract); pipeline, layout and set
        // are live objects of this device and the set matches the layout.
        unsafe {
            device.cmd_bind_pipeline(cmd, vk::PipelineBindPoint::COMPUTE, self.pipeline);
            if self.set != vk::DescriptorSet::null() {
                device.cmd_bind_descriptor_sets(
                    cmd,
                    vk::PipelineBindPoint::COMPUTE,
                    self.pipeline_layout,
                    0,
                    &[self.set],
                    &[],
                );
            }
        }
    }

    /// Record bind pipeline + descriptor set + `vkCmdDispatch(groups)`.
    /// (Check sizes first with `Context::check_workgroups` if they come from user input.)
    pub fn record_dispatch(&self, cmd: vk::CommandBuffer, groups: [u32; 3]) {
        self.record_bind(cmd);
        // SAFETY: cmd is recording with this pipeline and its set bound.
        unsafe {
            self.ctx
                .device()
                .cmd_dispatch(cmd, groups[0], groups[1], groups[2])
        };
    }

    /// Record bind pipeline + descriptor set + `vkCmdDispatchIndirect` with
    /// the group counts at `offset` of `args` (written by an earlier dispatch,
    /// with a barrier to DRAW_INDIRECT between).
    pub fn record_dispatch_indirect(&self, cmd: vk::CommandBuffer, args: &Buffer, offset: u64) {
        self.record_bind(cmd);
        // SAFETY: cmd is recording with this pipeline and its set bound; args
        // is a live buffer with INDIRECT_BUFFER usage holding 12 bytes at the
        // 4-aligned `offset`.
        unsafe {
            self.ctx
                .device()
                .cmd_dispatch_indirect(cmd, args.raw(), offset)
        };
    }
}

impl Drop for ComputePipeline {
    fn drop(&mut self) {
        let device = self.ctx.device();
        // SAFETY: all handles belong to this device (null ones are ignored), the
        // set is freed with its pool, and no submission using them is pending.
        unsafe {
            device.destroy_pipeline(self.pipeline, None);
            device.destroy_descriptor_pool(self.pool, None);
            device.destroy_pipeline_layout(self.pipeline_layout, None);
            device.destroy_descriptor_set_layout(self.set_layout, None);
        }
    }
}

/// Shader module that only needs to live until its pipeline is created.
struct ShaderModule<'a> {
    ctx: &'a Context,
    raw: vk::ShaderModule,
}

impl Drop for ShaderModule<'_> {
    fn drop(&mut self) {
        // SAFETY: modules may be destroyed once pipeline creation returned.
        unsafe { self.ctx.device().destroy_shader_module(self.raw, None) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spirv_checks() {
        assert!(matches!(
            spirv_words("a", &[1, 2, 3]),
            Err(GpuError::Spirv(_))
        ));
        assert!(matches!(
            spirv_words("b", &[0u8; 24]),
            Err(GpuError::Spirv(_))
        ));
        let mut ok = vec![0u8; 20];
        ok[..4].copy_from_slice(&SPIRV_MAGIC.to_le_bytes());
        assert_eq!(spirv_words("c", &ok).map(|w| w.len()).ok(), Some(5));
        let mut bad = ok.clone();
        bad.push(0);
        assert!(matches!(spirv_words("d", &bad), Err(GpuError::Spirv(_))));
    }
}
