//! GPU faults and limits: a volume or texture set beyond the device-memory
//! budget is refused before allocating, with the numbers; device loss and
//! out-of-memory are reported naming the pass (injected at submission,
//! since no driver loses a device on demand); and nothing leaks: the
//! validation layer's object tracker, which reports every Vulkan object
//! still alive when the device and instance are destroyed, stays silent
//! after a context has rendered with every method.

mod common;

use std::sync::Arc;

use ash::vk;
use precast::gpu::{Context, ContextOptions};
use precast::params::{Method, RenderOptions, TexFormat};
use precast::render::{Backend, Renderer};

/// A context of this test's own (the faults and budgets below must not
/// reach the shared one), validation on.
fn own_context() -> Arc<Context> {
    Context::new(&ContextOptions {
        device: None,
        validation: true,
        window: None,
        ..Default::default()
    })
    .expect("no Vulkan device with validation (is lavapipe installed?)")
}

fn small(o: &RenderOptions, method: Method) -> RenderOptions {
    RenderOptions {
        method,
        width: 24,
        height: 24,
        step: 1.0,
        ..o.clone()
    }
}

#[test]
fn memory_budget_refuses_before_allocating() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let scene = common::shipped("jaw.toml"); // 64^3, 8-bit: 256 KiB of voxels
    ctx.limit_device_memory(200 * 1024);
    let e = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone()))
        .err()
        .expect("a 256 KiB volume cannot fit a 200 KiB budget")
        .to_string();
    assert!(
        e.contains("volume 64x64x64 (8-bit) exceeds device limit")
            && e.contains("it needs 1.0 MiB of device memory")
            && e.contains("budget is 0.2 MiB"),
        "{e}"
    );
    // Room for the volume and the adaptive method's R8 textures (tau, sigma,
    // attributes: 1 B/voxel each) with what the pass needs while it runs
    // (f32 D(c) and the u32 work list, 4 B/voxel each): 2.75 MiB, not for
    // R32F tau/sigma (17 B/voxel: 4.25 MiB).
    ctx.limit_device_memory(7 << 19);
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    let o = small(&scene.render, Method::Adaptive);
    r.render(&scene.camera, &o).unwrap();
    let big = RenderOptions {
        tau_sigma_format: TexFormat::R32f,
        ..o.clone()
    };
    let e = r.render(&scene.camera, &big).err().unwrap().to_string();
    assert!(
        e.contains("attribute textures for 64x64x64 (R32f tau/sigma) exceeds device limit"),
        "{e}"
    );
    // The refusal left the renderer usable.
    r.render(&scene.camera, &o).unwrap();
    // (SC)R's cell-gathered copy (16 B/voxel: 4 MiB) does not fit either;
    // the error says so and names the way out, which works.
    let scr = small(&scene.render, Method::Scr);
    let e = r.render(&scene.camera, &scr).err().unwrap().to_string();
    assert!(
        e.contains("(SC)R cell-gathered tau/sigma for 64x64x64")
            && e.contains("--scr-plain")
            && e.contains("exceeds device limit"),
        "{e}"
    );
    let plain = RenderOptions {
        scr_cells: false,
        ..scr
    };
    r.render(&scene.camera, &plain).unwrap();
    drop(r);
    drop(ctx);
    assert_eq!(counters.errors(), 0, "{:?}", counters.messages());
}

#[test]
fn device_loss_names_the_pass_and_sticks() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let scene = common::shipped("marschner.toml");
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    ctx.inject_fault("attribute pass", vk::Result::ERROR_DEVICE_LOST);
    let e = r
        .render(&scene.camera, &small(&scene.render, Method::Adaptive))
        .err()
        .unwrap()
        .to_string();
    assert_eq!(e, "device lost during attribute pass");
    assert_eq!(ctx.lost_during().as_deref(), Some("attribute pass"));
    // Nothing can be trusted afterwards: every later pass fails, saying why.
    let e = r
        .render(&scene.camera, &small(&scene.render, Method::Rsc))
        .err()
        .unwrap()
        .to_string();
    assert_eq!(
        e,
        "device lost during ray casting (the device was lost earlier, during attribute pass)"
    );
    drop(r);
    drop(ctx);
    assert_eq!(counters.errors(), 0, "{:?}", counters.messages());
}

#[test]
fn out_of_memory_names_the_pass_and_recovers() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let scene = common::shipped("marschner.toml");
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    let o = small(&scene.render, Method::Rsc);
    let want = r.render(&scene.camera, &o).unwrap().image;
    ctx.inject_fault("ray casting", vk::Result::ERROR_OUT_OF_DEVICE_MEMORY);
    let e = r.render(&scene.camera, &o).err().unwrap().to_string();
    assert_eq!(
        e,
        "ray casting: vkQueueSubmit failed: A device memory allocation has failed"
    );
    // Out of memory is not a lost device: the next render works and agrees.
    assert_eq!(r.render(&scene.camera, &o).unwrap().image.data, want.data);
    drop(r);
    drop(ctx);
    assert_eq!(counters.errors(), 0, "{:?}", counters.messages());
}

#[test]
fn nothing_leaks_at_shutdown() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let scene = common::shipped("jaw.toml");
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone())).unwrap();
    for method in [Method::Rsc, Method::Scr, Method::Adaptive] {
        for format in [TexFormat::R8, TexFormat::R32f] {
            let o = RenderOptions {
                tau_sigma_format: format,
                ..small(&scene.render, method)
            };
            r.render(&scene.camera, &o).unwrap();
        }
    }
    drop(r);
    drop(ctx);
    assert_eq!(
        counters.errors(),
        0,
        "objects alive at shutdown:\n{}",
        counters.messages().join("\n")
    );
}

/// The leak check above can fail: a buffer created and never destroyed is
/// reported by the object tracker when the device is destroyed.
#[test]
fn leak_detector_sees_a_leaked_buffer() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let info = vk::BufferCreateInfo::default()
        .size(256)
        .usage(vk::BufferUsageFlags::STORAGE_BUFFER);
    // SAFETY: valid device and create info; the buffer is leaked on purpose.
    let _leaked = unsafe { ctx.device().create_buffer(&info, None) }.unwrap();
    drop(ctx);
    assert!(counters.errors() > 0, "the leaked VkBuffer went unreported");
    let text = counters.messages().join("\n");
    assert!(text.contains("VkBuffer"), "{text}");
}
