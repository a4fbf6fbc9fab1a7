//! What `GpuRenderer` offers besides rendering: the memory a method reads
//! (the paper's Table 1), the attribute pass timed in parts (Table 2), and
//! the attribute textures read back for inspection and tests.

use ash::vk;

use super::*;

/// The attribute pass timed in parts (Table 2 of the paper); `None` where
/// the device has no timestamps.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct AttributeTiming {
    /// tau and sigma by R(SC) at the 4^3 points of every voxel region.
    pub evaluation_ms: Option<f64>,
    /// Haar coefficients, derivative estimates, D(c), RMF and RRL.
    pub wavelet_ms: Option<f64>,
    /// The RMF support check (last dispatch).
    pub support_ms: Option<f64>,
}

impl AttributeTiming {
    /// The whole pass: the full first dispatches and the support check.
    pub fn total_ms(&self) -> Option<f64> {
        Some(self.evaluation_ms? + self.wavelet_ms? + self.support_ms?)
    }
}

/// Attribute images read back for inspection (`precast attributes`, tests).
pub struct AttributeReadback {
    pub tau: Vec<f32>,
    pub sigma: Vec<f32>,
    pub attr: Vec<u8>,
    pub d: Vec<f32>,
    pub gpu_ms: Option<f64>,
}

impl GpuRenderer {
    /// GPU memory (bytes actually allocated) of the images `method` reads
    /// (for (SC)R, from the cell-gathered copy if `scr_cells`: 16 B/voxel).
    pub fn memory(&self, method: Method, scr_cells: bool) -> Memory {
        let voxels = self.box_dims().iter().map(|&d| d as u64).product::<u64>();
        let volume = self.volume.as_ref().map_or(0, Image::allocation_size);
        let (ts, attr, ts_texel) = match &self.cached {
            Some((k, t)) => (
                t.tau_sigma_bytes(),
                if t.full { t.attr.allocation_size() } else { 0 },
                (attributes::tau_sigma_components(t.colour()) * k.format.bytes() as u64) as f64,
            ),
            None => (0, 0, 0.0),
        };
        let vol_texel = self.bits as f64 / 8.0;
        let cells = self
            .cells()
            .filter(|_| scr_cells)
            .map(Image::allocation_size);
        let (v, ts, a, texel) = match method {
            Method::Rsc => (volume, 0, 0, vol_texel),
            Method::Scr => match cells {
                Some(c) => (0, c, 0, scr_cells::CELL_BYTES as f64),
                None => (0, ts, 0, ts_texel),
            },
            Method::Adaptive => (volume, ts, attr, vol_texel + ts_texel + 1.0),
        };
        Memory {
            voxels,
            volume_bytes: v,
            tau_sigma_bytes: ts,
            attribute_bytes: a,
            texel_bytes_per_voxel: texel,
        }
    }

    /// Times the attribute pass in its parts (the paper's Table 2), without
    /// touching the cached attributes: the tau/sigma evaluation at the 4^3
    /// points per region (a run of the pass that stops there), the Haar
    /// analysis, D(c) and RRL (the rest of the first dispatches), and the
    /// RMF support check (the last dispatch). Each the median of `reps`.
    pub fn time_attribute_parts(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
        reps: usize,
    ) -> GpuResult<AttributeTiming> {
        if !self.renders_whole(opts) {
            return Err(GpuError::Usage(String::from(
                "timing the attribute pass in parts needs the whole volume on the device",
            )));
        }
        self.ensure_whole()?;
        // (The context's budget decides; `opts.memory_budget` is not
        // applied to timing runs.)
        self.use_transfer(tf);
        let (f, c) = (opts.tau_sigma_format, self.colour);
        let voxels = self.pipeline(Pass::AttributeVoxels(f, c), tf)?;
        let list = self.pipeline(Pass::AttributeList(f, c), tf)?;
        let support = self.pipeline(Pass::RmfSupport(f), tf)?;
        let params = self.attribute_params(camera, tf, opts);
        let (voxels, list, support) = (
            self.pipelines.get(voxels)?,
            self.pipelines.get(list)?,
            self.pipelines.get(support)?,
        );
        let mut eval = Vec::new();
        let mut first = Vec::new();
        let mut second = Vec::new();
        for _ in 0..reps.max(1) {
            for evaluate_only in [true, false] {
                let mode = if evaluate_only {
                    AttributeMode::EvaluateOnly { list }
                } else {
                    AttributeMode::Full {
                        list,
                        support,
                        keep_d: false,
                    }
                };
                let t = attributes::run(&self.ctx, &self.attribute_job(voxels, mode, &params, f)?)?;
                if let Some((a, b)) = t.split_ms {
                    if evaluate_only {
                        eval.push(a);
                    } else {
                        first.push(a);
                        second.push(b);
                    }
                }
            }
        }
        let (e, f, s) = (
            crate::stats::median(eval),
            crate::stats::median(first),
            crate::stats::median(second),
        );
        Ok(AttributeTiming {
            evaluation_ms: e,
            wavelet_ms: match (e, f) {
                (Some(e), Some(f)) => Some((f - e).max(0.0)),
                _ => None,
            },
            support_ms: s,
        })
    }

    /// The cell-gathered (SC)R texels for `opts` (made as a (SC)R render
    /// would make them), read back: for tests of the layout against
    /// `cpu::scr_cells::gather`.
    #[doc(hidden)]
    pub fn read_scr_cells(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<Vec<[u32; 4]>> {
        let o = RenderOptions {
            method: Method::Scr,
            tau_sigma_format: TexFormat::R8,
            ..opts.clone()
        };
        if !self.renders_whole(&o) {
            return Err(GpuError::Usage(String::from(
                "reading the (SC)R cells needs the whole volume on the device",
            )));
        }
        self.ensure_whole()?;
        self.ensure_attributes(camera, tf, &o, AttributeKey::for_render(tf, &o), false)?;
        let ctx = Arc::clone(&self.ctx);
        let (_, cells) = self.ensure_cells(camera, tf, &o)?;
        let bytes = download_image(&ctx, cells, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, [u32; 4]>(&bytes))
    }

    /// Runs (or reuses) the full attribute pass with D(c) and reads the
    /// images back (a bricked renderer runs it brick by brick and gathers
    /// each brick's regions).
    pub fn read_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<AttributeReadback> {
        self.use_transfer(tf);
        let saved = self.apply_budget(opts);
        let out = if self.renders_whole(opts) {
            self.ensure_whole()
                .and_then(|()| self.read_loaded_attributes(camera, tf, opts))
        } else {
            self.read_attributes_bricked(camera, tf, opts)
        };
        self.restore_budget(saved);
        out
    }

    /// [`read_attributes`](Self::read_attributes) of the voxel box on the
    /// device.
    pub(super) fn read_loaded_attributes(
        &mut self,
        camera: &Camera,
        tf: &Transfer,
        opts: &RenderOptions,
    ) -> GpuResult<AttributeReadback> {
        let ctx = Arc::clone(&self.ctx);
        let (prepass, tex) =
            self.ensure_attributes(camera, tf, opts, AttributeKey::full(tf, opts), true)?;
        let ms = match prepass {
            Prepass::Ran(ms) => ms,
            Prepass::Reused => None,
        };
        let to_f32 = |img: &Image| -> GpuResult<Vec<f32>> {
            let bytes = download_image(&ctx, img, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?;
            Ok(match img.format() {
                vk::Format::R8_UNORM | vk::Format::R8G8B8A8_UNORM => {
                    bytes.iter().map(|&b| b as f32 / 255.0).collect()
                }
                vk::Format::R16_UNORM | vk::Format::R16G16B16A16_UNORM => {
                    bytemuck::pod_collect_to_vec::<u8, u16>(&bytes)
                        .iter()
                        .map(|&v| v as f32 / 65535.0)
                        .collect()
                }
                _ => bytemuck::pod_collect_to_vec::<u8, f32>(&bytes),
            })
        };
        // A colour table's texture holds tau red, green, blue and sigma:
        // tau is the component `tf` renders.
        let (tau, sigma) = match &tex.sigma {
            Some(sigma) => (to_f32(&tex.tau)?, to_f32(sigma)?),
            None => {
                let all = to_f32(&tex.tau)?;
                let c = tf.table.as_ref().and_then(|t| t.component()).unwrap_or(0);
                let nth = |k: usize| all.iter().skip(k).step_by(4).copied().collect();
                (nth(c), nth(3))
            }
        };
        Ok(AttributeReadback {
            tau,
            sigma,
            attr: download_image(&ctx, &tex.attr, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL)?,
            d: match &tex.d {
                Some(d) => to_f32(d)?,
                None => Vec::new(),
            },
            gpu_ms: ms,
        })
    }
}
