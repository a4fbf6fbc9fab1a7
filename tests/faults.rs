//! GPU faults and limits: a volume or texture set beyond the device-memory
//! budget renders in bricks, and a budget too small for one brick is
//! refused before allocating, with the numbers; device loss and
//! out-of-memory are reported naming the pass (injected at submission,
//! since no driver loses a device on demand); and nothing leaks: the
//! validation layer's object tracker, which reports every Vulkan object
//! still alive when the device and instance are destroyed, stays silent
//! after a context has rendered with every method.

mod common;

use std::sync::Arc;

use ash::vk;
use precast::gpu::Context;
use precast::params::{Method, RenderOptions, TexFormat};
use precast::render::{Backend, Renderer};

/// A context of this test's own (the faults and budgets below must not
/// reach the shared one), validation on.
fn own_context() -> Arc<Context> {
    common::own_ctx()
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

/// A budget the whole render does not fit renders in bricks (never holding
/// more than the budget at once), with every method and texture format; a
/// budget too small for one brick is refused before allocating, with the
/// numbers, and leaves the renderer usable.
#[test]
fn memory_budget_bricks_or_refuses_before_allocating() {
    let ctx = own_context();
    let counters = ctx.validation_counters().unwrap();
    let scene = common::shipped("jaw.toml"); // 64^3, 8-bit: 256 KiB of voxels
    let budget = 400 * 1024;
    ctx.limit_device_memory(budget);
    let mut r = Renderer::new(&scene, Backend::Gpu, Some(ctx.clone()))
        .expect("a volume beyond the budget still makes a (bricked) renderer");
    let adaptive = small(&scene.render, Method::Adaptive);
    let cases = [
        small(&scene.render, Method::Rsc),
        small(&scene.render, Method::Scr),
        RenderOptions {
            scr_cells: false,
            ..small(&scene.render, Method::Scr)
        },
        adaptive.clone(),
        RenderOptions {
            tau_sigma_format: TexFormat::R32f,
            ..adaptive.clone()
        },
    ];
    for o in &cases {
        let out = r
            .render(&scene.camera, o)
            .unwrap_or_else(|e| panic!("{:?} {:?}: {e}", o.method, o.tau_sigma_format));
        let bricks = out.stats.bricks.unwrap_or(1);
        let peak = out.stats.device_bytes_peak.unwrap_or(u64::MAX);
        assert!(bricks >= 2, "{:?}: {bricks} bricks", o.method);
        assert!(peak <= budget, "{:?}: peak {peak} > {budget}", o.method);
    }
    // Too small for one brick (7^3 voxels with the 24x24 output images).
    ctx.limit_device_memory(20 * 1024);
    let e = r
        .render(&scene.camera, &adaptive)
        .err()
        .unwrap()
        .to_string();
    assert!(
        e.contains("memory budget of 0.02 MiB is too small")
            && e.contains("a brick of one region with its 3 ghost layers (7x7x7 voxels)")
            && e.contains("give --memory-budget at least"),
        "{e}"
    );
    // The refusal left the renderer usable; with room, it renders whole.
    ctx.limit_device_memory(16 << 20);
    let out = r.render(&scene.camera, &adaptive).unwrap();
    assert_eq!(out.stats.bricks, None);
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
