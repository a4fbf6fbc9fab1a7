//! `precast view`: an interactive walk-through of a scene in a window.
//!
//! The viewer adds only presentation and input to the headless path: each
//! frame is `Renderer::render` (the same GPU passes, the same attribute
//! cache, so a camera move never reruns the attribute pass while a change
//! of classification, shading, E_b or bits does), composed with the status
//! text into RGBA8 (`overlay`) and copied to the window's swapchain
//! (`gpu::vulkan::swapchain`). Camera manipulation is in `controls`.
//!
//! Progressive refinement: while the camera moves (input in the last
//! [`SETTLE`]), frames are rendered at 1/d of the window's resolution in
//! each axis and scaled up, d chosen from the measured ray-casting time so
//! that a moving frame takes about [`MOVING_FRAME_MS`] (d = 1 on a device
//! fast enough, at most 8; 2 before anything was measured); when the view
//! rests, one full-resolution frame follows. Lower resolution rather than a
//! coarser E_b, because a different E_b would rerun the attribute pass at
//! every switch.
//!
//! Scripted use (`--frames N`): N frames along a camera path that orbits
//! `--orbit` degrees about the scene's up axis and ends exactly at the
//! scene's camera (the last frame at full resolution), an optional scripted
//! window resize, then the last frame saved (`--screenshot`) and a report.
//! Screenshots are the rendered image without the overlay, so they equal a
//! headless render of the same view.
//!
//! One concern a module: this one holds the viewer's options, report and
//! state and runs the event loop; `events` answers the window's events
//! (creating the GPU state on start, dropping it at exit); `frame`
//! renders, composes and presents a frame, choosing its resolution;
//! `input` handles keys and the mouse; `controls` moves the camera;
//! `overlay` draws the status text.

pub mod controls;
mod events;
mod frame;
mod input;
pub mod overlay;

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use glam::DVec3;
use raw_window_handle::{HasDisplayHandle, HasWindowHandle};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::ModifiersState;
use winit::window::{Window, WindowId};

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::gpu::vulkan::swapchain::{Presented, Swapchain};
use crate::gpu::{Context, ContextOptions, WindowHandles};
use crate::params::{Method, RenderOptions};
use crate::render::{Backend, Renderer};
use crate::scene::Scene;
use crate::stats::Rendered;

pub use frame::{coarse_divisor, MOVING_FRAME_MS, SETTLE};

/// How to run the viewer.
#[derive(Clone, Debug)]
pub struct ViewerOptions {
    pub scene: PathBuf,
    /// Initial window (and frame) size.
    pub size: [u32; 2],
    /// Scripted: render this many frames, then exit.
    pub frames: Option<u32>,
    /// Scripted: save the last frame here.
    pub screenshot: Option<PathBuf>,
    /// Scripted: degrees of orbit over the camera path (0: a still camera).
    pub orbit: f64,
    /// Scripted: after this frame, resize the window to this size.
    pub resize: Option<(u32, [u32; 2])>,
    pub vsync: bool,
    /// Half resolution while moving.
    pub progressive: bool,
    pub device: Option<String>,
    pub validate: bool,
    /// Render options (the scene's, with command-line overrides).
    pub render: RenderOptions,
}

/// What a viewer run did (printed as JSON by `precast view --json`).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct ViewerReport {
    pub frames: u32,
    /// Frames rendered at reduced resolution while moving.
    pub coarse_frames: u32,
    pub attribute_passes: u32,
    /// Swapchain (re)creations, the first included.
    pub swapchains: u32,
    pub final_size: [u32; 2],
    pub mean_frame_ms: f64,
    /// Median wall time of full-resolution frames that reused the
    /// attributes (the view at rest), and of coarse frames (moving).
    pub rest_frame_ms: Option<f64>,
    pub moving_frame_ms: Option<f64>,
    /// Resolution divisor of the last coarse frame.
    pub moving_divisor: u32,
    /// Coarse R(SC) previews shown after transfer-function shape changes.
    pub preview_frames: u32,
    pub present_mode: String,
    pub device: String,
    /// Validation errors over the whole run, shutdown (leaks) included.
    pub validation_errors: u32,
    pub validation_messages: Vec<String>,
}

/// GPU state, dropped before the window it presents to.
struct Gpu {
    swapchain: Swapchain,
    renderer: Renderer,
}

struct App {
    opts: ViewerOptions,
    scene: Scene,
    scene_text: String,
    camera: Camera,
    render: RenderOptions,
    world_up: DVec3,
    gpu: Option<Gpu>,
    window: Option<Window>,
    error: Option<Error>,
    report: ViewerReport,
    validation: Option<crate::gpu::ValidationCounters>,
    // Input state.
    modifiers: ModifiersState,
    cursor: Option<(f64, f64)>,
    dragging: Option<MouseButton>,
    last_input: Option<Instant>,
    fly: bool,
    selected_iso: usize,
    help: bool,
    /// The last full-resolution frame (for screenshots).
    last_full: Option<Rendered>,
    last_stats: Option<crate::render::RenderStats>,
    last_attribute_ms: Option<f64>,
    frame_ms: Vec<f64>,
    rest_ms: Vec<f64>,
    moving_ms: Vec<f64>,
    /// Ray-casting time of a full-resolution frame, measured or scaled
    /// from a coarse one.
    full_ms_estimate: Option<f64>,
    refine_pending: bool,
    /// The next frame is a coarse R(SC) preview (after a shape change of
    /// the transfer function; see `transfer_changed`).
    preview_pending: bool,
    screenshots: u32,
    status: String,
    /// The transfer function shown: 0 the scene's own (`own_transfer`),
    /// then the built-in presets (`next_preset`).
    preset: usize,
    own_transfer: crate::transfer::Transfer,
    /// The scene's transfer-function files and their modification times,
    /// checked every `WATCH` for a reload.
    watched: Vec<(PathBuf, Option<std::time::SystemTime>)>,
    last_watch: Instant,
}

/// How often the viewer looks for a changed scene or preset file.
const WATCH: Duration = Duration::from_millis(500);

fn modified(p: &Path) -> Option<std::time::SystemTime> {
    std::fs::metadata(p).and_then(|m| m.modified()).ok()
}

/// Runs the viewer until the window closes (or the scripted frames are done).
pub fn run(opts: ViewerOptions) -> Result<ViewerReport> {
    let scene = Scene::load(&opts.scene)?;
    let scene_text = std::fs::read_to_string(&opts.scene).map_err(|e| Error::Io {
        path: opts.scene.clone(),
        cause: e,
    })?;
    let event_loop = EventLoop::new().map_err(|e| {
        Error::Window(format!(
            "cannot open a window (is a display available? DISPLAY / WAYLAND_DISPLAY): {e}"
        ))
    })?;
    event_loop.set_control_flow(ControlFlow::Wait);
    let mut render = opts.render.clone();
    [render.width, render.height] = opts.size;
    let watched = scene
        .transfer_files()
        .into_iter()
        .map(|p| {
            let t = modified(&p);
            (p, t)
        })
        .collect();
    let mut app = App {
        preset: 0,
        own_transfer: scene.transfer.clone(),
        watched,
        last_watch: Instant::now(),
        camera: scene.camera,
        world_up: scene.camera.up.normalize(),
        render,
        scene,
        scene_text,
        opts,
        gpu: None,
        window: None,
        error: None,
        report: ViewerReport::default(),
        validation: None,
        modifiers: ModifiersState::empty(),
        cursor: None,
        dragging: None,
        last_input: None,
        fly: false,
        selected_iso: 0,
        help: false,
        last_full: None,
        last_stats: None,
        last_attribute_ms: None,
        frame_ms: Vec::new(),
        rest_ms: Vec::new(),
        moving_ms: Vec::new(),
        full_ms_estimate: None,
        refine_pending: false,
        preview_pending: false,
        screenshots: 0,
        status: String::new(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| Error::Window(format!("event loop failed: {e}")))?;
    app.shutdown();
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    Ok(app.report)
}

/// Where the viewer saves a view of `scene`: `NAME.view.toml` beside it.
pub fn view_path(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    scene.with_file_name(format!("{stem}.view.toml"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn view_path_sits_beside_the_scene() {
        assert_eq!(
            view_path(Path::new("scenes/jaw.toml")),
            PathBuf::from("scenes/jaw.view.toml")
        );
    }
}
