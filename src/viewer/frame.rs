//! One frame of the viewer: its camera (the scripted path's, or the one
//! the input moved), its resolution (progressive refinement while moving,
//! a coarse R(SC) preview after a shape change of the transfer function;
//! see the notes of `viewer`), the render, the status text composed over
//! it, and the present; then what the report counts.

use super::*;

/// How long after the last input the view counts as at rest.
pub const SETTLE: Duration = Duration::from_millis(200);

/// Ray-casting time a moving frame aims at.
pub const MOVING_FRAME_MS: f64 = 50.0;

/// The resolution divisor of a moving frame, from an estimate of the
/// full-resolution ray-casting time (see the notes of `viewer`).
pub fn coarse_divisor(full_ms: Option<f64>) -> u32 {
    match full_ms {
        None => 2,
        Some(ms) if ms.is_finite() && ms > 0.0 => {
            ((ms / MOVING_FRAME_MS).sqrt().ceil() as u32).clamp(1, 8)
        }
        Some(_) => 1,
    }
}

/// Resolution divisor (at least) of the R(SC) preview after a change of
/// the transfer function's shape.
const PREVIEW_DIVISOR: u32 = 4;

impl App {
    pub(super) fn scripted(&self) -> bool {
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

    pub(super) fn frame(&mut self, el: &ActiveEventLoop) -> Result<()> {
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
        let method = if r.blend.projects() {
            format!("{} of {method}", r.blend.name().to_uppercase())
        } else {
            method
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
}
