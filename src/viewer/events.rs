//! The viewer's answers to the window's events: the GPU state (context,
//! swapchain, renderer) made when the window first appears and dropped
//! before it at exit, resizes, redraws, input handed to `input`, and the
//! wait between frames (refining a moving view once it settles, looking
//! for changed transfer-function files).

use super::*;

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
    pub(super) fn shutdown(&mut self) {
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
}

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
