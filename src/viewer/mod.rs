//! `precast view`: an interactive walk-through of a scene in a window.
//!
//! The viewer adds only presentation and input to the headless path: each
//! frame is `Renderer::render` (the same GPU passes, the same attribute
//! cache, so a camera move never reruns the attribute pass while a change
//! of classification, shading, E_b or bits does), composed with the status
//! text into RGBA8 (`overlay`) and copied to the window's swapchain
//! (`gpu::swapchain`). Camera manipulation is in `controls`.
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

pub mod controls;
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
use crate::gpu::swapchain::{Presented, Swapchain};
use crate::gpu::{Context, ContextOptions, WindowHandles};
use crate::params::{Method, RenderOptions};
use crate::render::{Backend, Renderer};
use crate::scene::Scene;
use crate::stats::Rendered;

/// How long after the last input the view counts as at rest.
pub const SETTLE: Duration = Duration::from_millis(200);

/// Ray-casting time a moving frame aims at.
pub const MOVING_FRAME_MS: f64 = 50.0;

/// The resolution divisor of a moving frame, from an estimate of the
/// full-resolution ray-casting time (see the module notes).
pub fn coarse_divisor(full_ms: Option<f64>) -> u32 {
    match full_ms {
        None => 2,
        Some(ms) if ms.is_finite() && ms > 0.0 => {
            ((ms / MOVING_FRAME_MS).sqrt().ceil() as u32).clamp(1, 8)
        }
        Some(_) => 1,
    }
}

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

impl App {
    fn fail(&mut self, el: &ActiveEventLoop, e: Error) {
        if self.error.is_none() {
            self.error = Some(e);
        }
        el.exit();
    }

    fn init(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let [w, h] = self.opts.size;
        let attrs = Window::default_attributes()
            .with_title(format!("precast - {}", self.opts.scene.display()))
            .with_inner_size(PhysicalSize::new(w, h));
        let window = el
            .create_window(attrs)
            .map_err(|e| Error::Window(format!("cannot create a window: {e}")))?;
        let handles = WindowHandles {
            display: window
                .display_handle()
                .map_err(|e| Error::Window(format!("no display handle: {e}")))?
                .as_raw(),
            window: window
                .window_handle()
                .map_err(|e| Error::Window(format!("no window handle: {e}")))?
                .as_raw(),
        };
        let mut copts = ContextOptions::from_env(self.opts.device.clone());
        copts.validation |= self.opts.validate;
        copts.window = Some(handles);
        let ctx = Context::new(&copts)?;
        self.validation = ctx.validation_counters();
        let size = window.inner_size();
        let swapchain = Swapchain::new(&ctx, [size.width, size.height], self.opts.vsync)?;
        let renderer = Renderer::new(&self.scene, Backend::Gpu, Some(ctx.clone()))?;
        self.report.device = ctx.device_name().to_string();
        self.gpu = Some(Gpu {
            swapchain,
            renderer,
        });
        window.request_redraw();
        self.window = Some(window);
        Ok(())
    }

    /// Drops the GPU state (then the window) and reads the validation
    /// counters, which by then include anything still alive at shutdown.
    fn shutdown(&mut self) {
        if let Some(g) = self.gpu.take() {
            self.report.attribute_passes = g.renderer.attribute_passes();
            self.report.swapchains = g.swapchain.generations;
            self.report.present_mode = format!("{:?}", g.swapchain.present_mode());
            drop(g);
        }
        self.window = None;
        if let Some(v) = &self.validation {
            self.report.validation_errors = v.errors();
            self.report.validation_messages = v.messages();
        }
        if !self.frame_ms.is_empty() {
            self.report.mean_frame_ms =
                self.frame_ms.iter().sum::<f64>() / self.frame_ms.len() as f64;
        }
        self.report.rest_frame_ms = crate::stats::median(self.rest_ms.clone());
        self.report.moving_frame_ms = crate::stats::median(self.moving_ms.clone());
    }

    fn scripted(&self) -> bool {
        self.opts.frames.is_some()
    }

    /// The camera of scripted frame `i` of `n`: an orbit that ends at the
    /// scene camera exactly.
    fn path_camera(&self, i: u32, n: u32) -> Camera {
        if i + 1 >= n || self.opts.orbit == 0.0 {
            return self.scene.camera;
        }
        let left = f64::from(n - 1 - i) / f64::from(n - 1);
        controls::orbit(
            &self.scene.camera,
            self.world_up,
            (self.opts.orbit * left).to_radians(),
            0.0,
        )
    }

    fn moving(&self) -> bool {
        self.last_input.is_some_and(|t| t.elapsed() < SETTLE)
    }

    fn frame(&mut self, el: &ActiveEventLoop) -> Result<()> {
        let Some([w, h]) = self.gpu.as_ref().map(|g| g.swapchain.extent()) else {
            return Ok(());
        };
        if w == 0 || h == 0 {
            return Ok(());
        }
        let started = Instant::now();
        let index = self.report.frames;
        let (camera, moving) = match self.opts.frames {
            Some(n) => (self.path_camera(index, n), index + 1 < n),
            None => (self.camera, self.moving()),
        };
        let preview = std::mem::take(&mut self.preview_pending);
        let d =
            coarse_divisor(self.full_ms_estimate).max(if preview { PREVIEW_DIVISOR } else { 1 });
        let coarse = preview || (self.opts.progressive && moving && d > 1);
        let (rw, rh) = if coarse {
            ((w / d).max(1), (h / d).max(1))
        } else {
            (w, h)
        };
        let mut opts = RenderOptions {
            width: rw,
            height: rh,
            ..self.render.clone()
        };
        if preview {
            opts.method = Method::Rsc;
            opts.step = opts.step.max(1.0);
        }
        let Some(gpu) = self.gpu.as_mut() else {
            return Ok(());
        };
        let rendered = gpu.renderer.render(&camera, &opts)?;
        if rendered.stats.attribute_ms.is_some() && !rendered.stats.attributes_reused {
            self.last_attribute_ms = rendered.stats.attribute_ms;
        }
        let scale = if coarse { f64::from(d * d) } else { 1.0 };
        let wall = rendered.stats.raycast_ms.unwrap_or(rendered.stats.wall_ms);
        if !preview {
            self.full_ms_estimate = Some(wall * scale);
        }
        let render_ms = started.elapsed().as_secs_f64() * 1e3;
        let lines = self.overlay_lines(&rendered.stats, coarse, preview, render_ms);
        let Some(gpu) = self.gpu.as_mut() else {
            return Ok(());
        };
        let rgba = overlay::compose(&rendered.image, rendered.colour.as_deref(), w, h, &lines);
        match gpu.swapchain.present(&rgba)? {
            Presented::Ok | Presented::Minimised => {}
            Presented::Recreate => {
                if let Some(win) = &self.window {
                    let s = win.inner_size();
                    gpu.swapchain
                        .recreate([s.width, s.height], gpu.swapchain.vsync())?;
                }
            }
        }
        self.report.frames += 1;
        if coarse {
            self.report.coarse_frames += 1;
            self.refine_pending = true;
            if preview {
                self.report.preview_frames += 1;
            }
        } else {
            self.last_full = Some(rendered.clone());
            self.refine_pending = false;
        }
        let reused = rendered.stats.attributes_reused;
        self.last_stats = Some(rendered.stats);
        let ms = started.elapsed().as_secs_f64() * 1e3;
        self.frame_ms.push(ms);
        if coarse {
            self.moving_ms.push(ms);
            self.report.moving_divisor = d;
        } else if reused {
            self.rest_ms.push(ms);
        }
        self.report.final_size = [w, h];

        if let Some(n) = self.opts.frames {
            if let Some((at, size)) = self.opts.resize {
                if self.report.frames == at {
                    if let Some(win) = &self.window {
                        let _ = win.request_inner_size(PhysicalSize::new(size[0], size[1]));
                    }
                }
            }
            if self.report.frames >= n {
                if let (Some(path), Some(img)) = (self.opts.screenshot.clone(), &self.last_full) {
                    img.save_png(&path, false)?;
                }
                el.exit();
                return Ok(());
            }
        }
        if self.scripted() || self.moving() || self.refine_pending {
            if let Some(win) = &self.window {
                win.request_redraw();
            }
        }
        Ok(())
    }

    /// Status text; `render_ms` is this frame's time so far (rendering done,
    /// composing and presenting to come, which take a small fraction).
    fn overlay_lines(
        &self,
        s: &crate::render::RenderStats,
        coarse: bool,
        preview: bool,
        render_ms: f64,
    ) -> Vec<String> {
        let r = &self.render;
        let frame = format!("{render_ms:.0} ms ({:.1} fps)", 1e3 / render_ms.max(1e-3));
        let method = match r.method {
            Method::Rsc => format!("R(SC) step {}", r.step),
            Method::Scr => format!("(SC)R step {}", r.step),
            Method::Adaptive => match r.pixel_error {
                Some(e) => format!("adaptive, every pixel within {e} gray levels"),
                None => format!("adaptive E_b {} bits {}", r.eb, r.bits),
            },
        };
        let mut lines = vec![
            format!(
                "{method}  {}x{}{}{}",
                s.width,
                s.height,
                match (preview, coarse) {
                    (true, _) => " (R(SC) preview while the new shape's pipelines build)",
                    (false, true) => " (moving)",
                    (false, false) => "",
                },
                if self.fly { "  [fly]" } else { "" }
            ),
            format!(
                "frame {frame}  ray casting {}",
                s.raycast_ms.map_or("-".into(), |v| format!("{v:.1} ms")),
            ),
            format!(
                "attribute pass {}  {:.1} samples/ray, {:.0}% (SC)R",
                self.last_attribute_ms
                    .map_or("-".into(), |v| format!("{v:.0} ms (last run)")),
                s.mean_samples_per_ray,
                100.0 * s.scr_fraction,
            ),
        ];
        if let (Some(max), Some(mean)) = (s.error_bound_max, s.error_bound_mean) {
            lines.push(format!(
                "estimated error bound: max {max:.3}, mean {mean:.3} gray levels"
            ));
        }
        if let Some(iso) = self.scene_iso() {
            lines.push(format!(
                "iso {}/{}: value {} opacity {:.2} thickness {:.2}",
                self.selected_iso + 1,
                self.scene.transfer.surfaces.len(),
                self.scene.physical_value_text(iso.value),
                iso.opacity,
                iso.thickness
            ));
        }
        if !self.status.is_empty() {
            lines.push(self.status.clone());
        }
        if self.help {
            lines.extend(overlay::HELP.iter().map(|l| l.to_string()));
        } else {
            lines.push("H: help".to_string());
        }
        lines
    }

    fn scene_iso(&self) -> Option<&crate::transfer::IsoSurface> {
        self.scene.transfer.surfaces.get(self.selected_iso)
    }
}

/// Where the viewer saves a view of `scene`: `NAME.view.toml` beside it.
pub fn view_path(scene: &Path) -> PathBuf {
    let stem = scene
        .file_stem()
        .map_or("scene".into(), |s| s.to_string_lossy().into_owned());
    scene.with_file_name(format!("{stem}.view.toml"))
}

/// Resolution divisor (at least) of the R(SC) preview after a change of
/// the transfer function's shape.
const PREVIEW_DIVISOR: u32 = 4;

impl ApplicationHandler for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_none() {
            if let Err(e) = self.init(el) {
                self.fail(el, e);
            }
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let result = match event {
            WindowEvent::CloseRequested => {
                el.exit();
                Ok(())
            }
            WindowEvent::Resized(size) => match self.gpu.as_mut() {
                Some(g) => {
                    let vsync = g.swapchain.vsync();
                    let r = g
                        .swapchain
                        .recreate([size.width, size.height], vsync)
                        .map_err(Error::from);
                    if let Some(w) = &self.window {
                        w.request_redraw();
                    }
                    r
                }
                None => Ok(()),
            },
            WindowEvent::RedrawRequested => self.frame(el),
            WindowEvent::ModifiersChanged(m) => {
                self.modifiers = m.state();
                Ok(())
            }
            WindowEvent::KeyboardInput { event, .. } if event.state == ElementState::Pressed => {
                self.key(el, &event.logical_key)
            }
            WindowEvent::MouseInput { state, button, .. } => {
                self.dragging = (state == ElementState::Pressed).then_some(button);
                Ok(())
            }
            WindowEvent::CursorMoved { position, .. } => {
                self.mouse_moved(position.x, position.y);
                Ok(())
            }
            WindowEvent::CursorLeft { .. } => {
                self.cursor = None;
                Ok(())
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let lines = match delta {
                    MouseScrollDelta::LineDelta(_, y) => f64::from(y),
                    MouseScrollDelta::PixelDelta(p) => p.y / 40.0,
                };
                self.camera = controls::zoom(&self.camera, 0.9f64.powf(lines));
                self.touch();
                Ok(())
            }
            _ => Ok(()),
        };
        if let Err(e) = result {
            self.fail(el, e);
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        // Reload the transfer function when its files change on disk.
        if !self.scripted() && self.last_watch.elapsed() >= WATCH {
            self.last_watch = Instant::now();
            let mut changed = false;
            for (p, t) in &mut self.watched {
                let now = modified(p);
                if now != *t {
                    *t = now;
                    changed = true;
                }
            }
            if changed {
                self.reload_transfer();
                if let Some(w) = &self.window {
                    w.request_redraw();
                }
            }
        }
        // While moving, wake up when the view settles to refine it; and in
        // time for the next look at the watched files.
        let mut wake = (!self.scripted()).then_some(self.last_watch + WATCH);
        if !self.scripted() && self.refine_pending {
            match self.last_input {
                Some(t) if t.elapsed() < SETTLE => {
                    wake = wake.map(|w| w.min(t + SETTLE)).or(Some(t + SETTLE));
                }
                _ => {
                    if let Some(w) = &self.window {
                        w.request_redraw();
                    }
                }
            }
        }
        el.set_control_flow(wake.map_or(ControlFlow::Wait, ControlFlow::WaitUntil));
    }

    fn exiting(&mut self, _el: &ActiveEventLoop) {
        self.shutdown();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coarse_divisor_aims_at_the_moving_frame_time() {
        assert_eq!(coarse_divisor(None), 2);
        assert_eq!(coarse_divisor(Some(10.0)), 1);
        assert_eq!(coarse_divisor(Some(50.0)), 1);
        assert_eq!(coarse_divisor(Some(51.0)), 2);
        assert_eq!(coarse_divisor(Some(800.0)), 4);
        assert_eq!(coarse_divisor(Some(1e9)), 8);
        assert_eq!(coarse_divisor(Some(f64::NAN)), 1);
    }

    #[test]
    fn view_path_sits_beside_the_scene() {
        assert_eq!(
            view_path(Path::new("scenes/jaw.toml")),
            PathBuf::from("scenes/jaw.view.toml")
        );
    }
}
