//! The viewer's input: keys, mouse drags and what they change (camera,
//! method and precision, the transfer function), on the viewer's state.

use std::path::PathBuf;
use std::time::Instant;

use glam::{DMat3, DVec3};
use winit::event::MouseButton;
use winit::event_loop::ActiveEventLoop;
use winit::keyboard::{Key, NamedKey};

use super::{controls, view_path, App};
use crate::clip::Clip;
use crate::error::{Error, Result};
use crate::grid::Grid;
use crate::layout::{MAX_ISO, MAX_LIGHTS};
use crate::params::Method;

/// Range of the per-pixel budget the viewer's [ and ] step through (gray
/// levels).
const MIN_PIXEL_BUDGET: f64 = 1.0 / 64.0;
const MAX_PIXEL_BUDGET: f64 = 64.0;

impl App {
    /// Applies a changed transfer function (reruns the attribute pass on
    /// the next frame, through the renderer's cache key). A change of its
    /// shape (iso-surface or light count) also needs new specialised
    /// pipelines, which llvmpipe compiles at their first dispatch (seconds
    /// for the attribute pass when that shape was never compiled before):
    /// the next frame is then a coarse R(SC) preview, which needs neither,
    /// and the full frame follows.
    pub(super) fn transfer_changed(&mut self) {
        let tf = &self.scene.transfer;
        let shape = tf.shape();
        if let Some(g) = self.gpu.as_mut() {
            let old = &g.renderer.transfer;
            if old.shape() != shape && self.render.method != Method::Rsc {
                self.preview_pending = true;
            }
            g.renderer.set_transfer(tf.clone());
        }
    }

    /// Cycles the classification: the scene's own, then each built-in
    /// preset through the scene's preset map (`Scene::preset_table`). The
    /// shading and lights stay as they are (edits to them included).
    fn next_preset(&mut self) {
        use crate::transfer_table::builtin;
        let names = builtin::names();
        self.preset = (self.preset + 1) % (names.len() + 1);
        let mut tf = self.scene.transfer.clone();
        if self.preset == 0 {
            tf.surfaces = self.own_transfer.surfaces.clone();
            tf.table = self.own_transfer.table.clone();
            self.status = String::from("the scene's transfer function");
        } else {
            let name = names[self.preset - 1];
            match builtin::get(name) {
                Ok(t) => {
                    tf.surfaces.clear();
                    tf.table = Some(self.scene.preset_table(&t));
                    self.status = format!("preset {name}");
                }
                Err(e) => {
                    self.status = e;
                    return;
                }
            }
        }
        self.scene.transfer = tf;
        self.transfer_changed();
    }

    /// Reads the scene's transfer function again (its file or its preset
    /// file changed on disk); a scene that no longer parses keeps the old
    /// one and says why.
    pub(super) fn reload_transfer(&mut self) {
        match self.scene.reload_transfer() {
            Ok(()) => {
                if let Ok(text) = std::fs::read_to_string(&self.opts.scene) {
                    self.scene_text = text;
                }
                self.own_transfer = self.scene.transfer.clone();
                self.preset = 0;
                self.selected_iso = 0;
                self.status = String::from("transfer function reloaded");
                self.transfer_changed();
            }
            Err(e) => self.status = format!("not reloaded: {e}"),
        }
    }

    /// Adds an iso surface (a copy of the selected one at a value 10 % of
    /// the range above it) and selects it; at most `MAX_ISO`.
    fn add_iso(&mut self) {
        let full = self.scene.volume.max_value();
        let surfaces = &mut self.scene.transfer.surfaces;
        if surfaces.len() >= MAX_ISO as usize {
            self.status = format!("at most {MAX_ISO} iso surfaces");
            return;
        }
        let Some(&base) = surfaces.get(self.selected_iso).or(surfaces.last()) else {
            return;
        };
        let mut s = base;
        s.value = (s.value + 0.1 * full).min(full);
        surfaces.push(s);
        self.selected_iso = surfaces.len() - 1;
        self.status = format!("{} iso surfaces", surfaces.len());
        self.transfer_changed();
    }

    /// Removes the selected iso surface (one always stays).
    fn remove_iso(&mut self) {
        let surfaces = &mut self.scene.transfer.surfaces;
        if surfaces.len() <= 1 {
            self.status = String::from("the last iso surface stays");
            return;
        }
        surfaces.remove(self.selected_iso.min(surfaces.len() - 1));
        self.selected_iso = self.selected_iso.min(surfaces.len() - 1);
        self.status = format!("{} iso surfaces", surfaces.len());
        self.transfer_changed();
    }

    /// Adds a light opposite the first (`remove`: removes the last; one
    /// always stays); at most `MAX_LIGHTS`.
    fn change_lights(&mut self, remove: bool) {
        let lights = &mut self.scene.transfer.shading.lights;
        if remove {
            if lights.len() <= 1 {
                self.status = String::from("the last light stays");
                return;
            }
            lights.pop();
        } else {
            if lights.len() >= MAX_LIGHTS as usize {
                self.status = format!("at most {MAX_LIGHTS} lights");
                return;
            }
            let Some(&first) = lights.first() else {
                return;
            };
            let mut l = first;
            l.direction = -l.direction;
            lights.push(l);
        }
        self.status = format!("{} lights", lights.len());
        self.transfer_changed();
    }

    /// Moves a face of the clip box (`controls::cut_clip_face`); ray
    /// casting only: the attribute textures do not depend on the clip.
    fn cut_clip(&mut self, axis: usize, high: bool) {
        let vol = &self.scene.volume;
        let grid = Grid::new(vol.dims(), vol.spacing());
        let world = |i: DVec3| (i - grid.centre()) * grid.spacing;
        let (lo, hi) = (world(DVec3::splat(-0.5)), world(grid.dims_f() - 0.5));
        self.render.clip = controls::cut_clip_face(&self.render.clip, lo, hi, axis, high);
        let (min, max) = (
            self.render.clip.min.unwrap_or(lo.to_array()),
            self.render.clip.max.unwrap_or(hi.to_array()),
        );
        self.status = format!(
            "clip box [{:.1}, {:.1}] x [{:.1}, {:.1}] x [{:.1}, {:.1}]",
            min[0], max[0], min[1], max[1], min[2], max[2]
        );
    }

    pub(super) fn key(&mut self, el: &ActiveEventLoop, key: &Key) -> Result<()> {
        let shift = self.modifiers.shift_key();
        let ctrl = self.modifiers.control_key();
        let dist = (self.camera.eye - self.camera.target).length().max(1.0);
        let fly_step = 0.05 * dist;
        let camera_before = self.camera;
        let mut handled = true;
        match key {
            Key::Named(NamedKey::Escape) => {
                if self.fly {
                    self.fly = false;
                } else {
                    el.exit();
                }
            }
            Key::Named(NamedKey::ArrowUp | NamedKey::ArrowDown) if ctrl => {
                let up = matches!(key, Key::Named(NamedKey::ArrowUp));
                self.turn_light(0.0, if up { 0.1 } else { -0.1 });
            }
            Key::Named(NamedKey::ArrowLeft | NamedKey::ArrowRight) if ctrl => {
                let right = matches!(key, Key::Named(NamedKey::ArrowRight));
                self.turn_light(if right { 0.1 } else { -0.1 }, 0.0);
            }
            Key::Named(NamedKey::ArrowUp | NamedKey::ArrowDown) => {
                let full = self.scene.volume.max_value();
                let step = full / 256.0 * if shift { 10.0 } else { 1.0 };
                let sign = if matches!(key, Key::Named(NamedKey::ArrowUp)) {
                    1.0
                } else {
                    -1.0
                };
                let i = self.selected_iso;
                if let Some(s) = self.scene.transfer.surfaces.get_mut(i) {
                    s.value = (s.value + sign * step).clamp(0.0, full);
                }
                self.transfer_changed();
            }
            Key::Named(NamedKey::ArrowLeft | NamedKey::ArrowRight) => {
                let sign = if matches!(key, Key::Named(NamedKey::ArrowRight)) {
                    1.0
                } else {
                    -1.0
                };
                let i = self.selected_iso;
                if let Some(s) = self.scene.transfer.surfaces.get_mut(i) {
                    s.opacity = (s.opacity + sign * 0.05).clamp(0.0, 1.0);
                }
                self.transfer_changed();
            }
            Key::Named(NamedKey::PageUp | NamedKey::PageDown) => {
                let f = if matches!(key, Key::Named(NamedKey::PageUp)) {
                    1.25
                } else {
                    0.8
                };
                let i = self.selected_iso;
                if let Some(s) = self.scene.transfer.surfaces.get_mut(i) {
                    s.thickness = (s.thickness * f).clamp(0.05, 50.0);
                }
                self.transfer_changed();
            }
            Key::Named(NamedKey::Insert) => self.add_iso(),
            Key::Named(NamedKey::Delete) => self.remove_iso(),
            Key::Named(NamedKey::Tab) => {
                let n = self.scene.transfer.surfaces.len().max(1);
                self.selected_iso = (self.selected_iso + 1) % n;
            }
            Key::Character(c) => match c.to_ascii_lowercase().as_str() {
                "w" if self.fly => self.camera = controls::fly(&self.camera, fly_step, 0.0, 0.0),
                "s" if self.fly => self.camera = controls::fly(&self.camera, -fly_step, 0.0, 0.0),
                "a" if self.fly => self.camera = controls::fly(&self.camera, 0.0, -fly_step, 0.0),
                "d" if self.fly => self.camera = controls::fly(&self.camera, 0.0, fly_step, 0.0),
                "e" if self.fly => self.camera = controls::fly(&self.camera, 0.0, 0.0, fly_step),
                "q" if self.fly => self.camera = controls::fly(&self.camera, 0.0, 0.0, -fly_step),
                "f" => self.fly = !self.fly,
                "r" => self.camera = self.scene.camera,
                d @ ("1" | "2" | "3" | "4" | "5" | "6") => {
                    // 1-6: anterior, posterior, left, right, superior,
                    // inferior (by the file's orientation).
                    let view = crate::orientation::View::ALL[usize::from(d.as_bytes()[0] - b'1')];
                    let aspect =
                        f64::from(self.render.width) / f64::from(self.render.height.max(1));
                    let framed = self.scene.anatomical_camera(view, aspect);
                    self.camera = controls::anatomical_view(&self.camera, &framed);
                }
                "m" => {
                    self.render.method = match self.render.method {
                        Method::Rsc => Method::Scr,
                        // A projection casts at a constant step only.
                        Method::Scr if self.render.blend.projects() => Method::Rsc,
                        Method::Scr => Method::Adaptive,
                        Method::Adaptive => Method::Rsc,
                    };
                    // The per-pixel mode is the adaptive method's only.
                    if self.render.method != Method::Adaptive {
                        self.render.pixel_error = None;
                    }
                }
                "," => self.render.step = (self.render.step / 2.0).max(0.01),
                "." => self.render.step = (self.render.step * 2.0).min(4.0),
                // The precision: the per-pixel budget in the per-pixel mode,
                // else the paper's E_b. Either is applied at render time,
                // without an attribute pass.
                "[" => match &mut self.render.pixel_error {
                    Some(e) => *e = (*e / 2.0).max(MIN_PIXEL_BUDGET),
                    None => {
                        self.render.eb = if self.render.eb < 0.25 {
                            0.0
                        } else {
                            self.render.eb / 2.0
                        }
                    }
                },
                "]" => match &mut self.render.pixel_error {
                    Some(e) => *e = (*e * 2.0).min(MAX_PIXEL_BUDGET),
                    None => {
                        self.render.eb = if self.render.eb == 0.0 {
                            0.25
                        } else {
                            (self.render.eb * 2.0).min(255.0)
                        }
                    }
                },
                // The per-pixel mode on and off (its error model differs
                // from the paper's: the attribute pass reruns, once).
                "e" => {
                    self.render.method = Method::Adaptive;
                    self.render.blend = crate::blend::Blend::Composite;
                    self.render.pixel_error = match self.render.pixel_error {
                        Some(_) => None,
                        None => Some(1.0),
                    };
                }
                "b" => self.render.bits = self.render.bits % 7 + 1,
                // The blend: compositing, then the value projections, which
                // cast at a constant step (R(SC) unless (SC)R is on).
                "i" => {
                    self.render.blend = self.render.blend.next();
                    if self.render.blend.projects() && self.render.method == Method::Adaptive {
                        self.render.method = Method::Rsc;
                        self.render.pixel_error = None;
                    }
                }
                a @ ("x" | "y" | "z") => self.cut_clip(usize::from(a.as_bytes()[0] - b'x'), shift),
                "k" => {
                    self.render.clip = Clip::default();
                    self.status = String::from("no clip");
                }
                "+" | "=" => self.add_iso(),
                "-" => self.remove_iso(),
                "l" => self.change_lights(shift),
                "h" => self.help = !self.help,
                "t" => self.next_preset(),
                "v" => {
                    if let (Some(g), Some(win)) = (self.gpu.as_mut(), &self.window) {
                        let s = win.inner_size();
                        let vsync = !g.swapchain.vsync();
                        g.swapchain.recreate([s.width, s.height], vsync)?;
                        self.status = format!("vsync {}", if vsync { "on" } else { "off" });
                    }
                }
                "p" => self.screenshot()?,
                "c" => self.save_view()?,
                _ => handled = false,
            },
            _ => handled = false,
        }
        if self.camera != camera_before {
            // A camera move: coarse frames until the view settles.
            self.touch();
        } else if handled {
            // Anything else: one full-resolution frame.
            if let Some(w) = &self.window {
                w.request_redraw();
            }
        }
        Ok(())
    }

    fn turn_light(&mut self, yaw: f64, pitch: f64) {
        let up = self.world_up;
        if let Some(l) = self.scene.transfer.shading.lights.first_mut() {
            let d = DMat3::from_axis_angle(up, yaw) * l.direction;
            let right = d.cross(up).normalize_or_zero();
            let d = if right == DVec3::ZERO {
                d
            } else {
                DMat3::from_axis_angle(right, pitch) * d
            };
            l.direction = d.normalize();
        }
        self.transfer_changed();
    }

    fn screenshot(&mut self) -> Result<()> {
        let Some(img) = &self.last_full else {
            return Ok(());
        };
        let stem = self
            .opts
            .scene
            .file_stem()
            .map_or("precast".into(), |s| s.to_string_lossy().into_owned());
        let path = PathBuf::from(format!("{stem}-{:03}.png", self.screenshots));
        img.save_png(&path, false)?;
        self.screenshots += 1;
        self.status = format!("saved {}", path.display());
        Ok(())
    }

    /// Writes the current view as `SCENE.view.toml` beside the scene.
    fn save_view(&mut self) -> Result<()> {
        // The scene's own classification (its [[iso]] or [transfer] text),
        // not a built-in preset cycled to (`next_preset`).
        let mut tf = self.scene.transfer.clone();
        if self.preset != 0 {
            tf.surfaces = self.own_transfer.surfaces.clone();
            tf.table = self.own_transfer.table.clone();
        }
        let text = crate::scene::with_view(
            &self.scene_text,
            &self.scene,
            &self.camera,
            &tf,
            &self.render,
        )?;
        let path = view_path(&self.opts.scene);
        std::fs::write(&path, text).map_err(|e| Error::Io {
            path: path.clone(),
            cause: e,
        })?;
        self.status = format!("saved view to {}", path.display());
        Ok(())
    }

    pub(super) fn touch(&mut self) {
        self.last_input = Some(Instant::now());
        if let Some(w) = &self.window {
            w.request_redraw();
        }
    }

    pub(super) fn mouse_moved(&mut self, x: f64, y: f64) {
        let Some((px, py)) = self.cursor.replace((x, y)) else {
            return;
        };
        let Some(button) = self.dragging else {
            return;
        };
        let (dx, dy) = (x - px, y - py);
        let size = self.window.as_ref().map_or((1.0, 1.0), |w| {
            let s = w.inner_size();
            (f64::from(s.width.max(1)), f64::from(s.height.max(1)))
        });
        let pan = button != MouseButton::Left || self.modifiers.shift_key();
        self.camera = if pan {
            controls::pan(&self.camera, dx / size.1, dy / size.1)
        } else if self.fly {
            controls::look(&self.camera, self.world_up, -dx * 0.005, -dy * 0.005)
        } else {
            controls::orbit(&self.camera, self.world_up, -dx * 0.01, dy * 0.01)
        };
        self.touch();
    }
}
