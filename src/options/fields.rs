// The fields of `RenderOptions`, once: `options/mod.rs` expands this list
// into the struct (serde attributes as written), its `Default` (the value
// after `=`) and, for a field marked `=> float` or `=> uint`, a member of
// the GPU block's `options` group of the same name (`OptionParams`), which
// `build.rs` expands from this same file into GLSL. So an option a shader
// reads is declared here once: no block member, no fill line elsewhere.
render_options! {
    /// The ray-casting method (`layout::METHOD_*` on the GPU).
    pub method: Method = Method::Rsc => uint,
    /// What a ray does with its samples: composite them (the paper's
    /// model), or project the reconstructed value, its largest (`mip`),
    /// smallest (`minip`) or mean (`average`) along the ray (`blend`). A
    /// projection casts at the constant `step` with R(SC) (Catmull-Rom) or
    /// (SC)R (trilinear) values.
    pub blend: Blend = Blend::Composite,
    /// Constant step of R(SC) and (SC)R, in ray-length units (voxels).
    pub step: f64 = 0.1 => float,
    /// The paper's error bound E_b of the adaptive method (gray levels):
    /// the bound Eq. 6 gives on the midpoint-rule error of one voxel
    /// segment's integral counted from full transmittance (Eqs. 9-12). It
    /// does not bound a pixel; [`pixel_error`](Self::pixel_error) does.
    pub eb: f64 = 1.0 => float,
    /// RRL bits n of the adaptive method, 1..7 (the paper's mode).
    pub bits: u32 = 3 => uint,
    /// The per-pixel mode of the adaptive method: every pixel's intensity
    /// within this many gray levels of the exact integral of the same model
    /// (reconstruction, classification, shading), to the accuracy of the
    /// error model (docs/design.md, "Error model"). `None`: the paper's
    /// mode (`eb`, `bits`); 0 on the GPU.
    pub pixel_error: Option<f64> = None => float,
    /// Early ray termination: a ray stops once what could still reach its
    /// pixel, its transmittance times the largest emission, is at most this
    /// many gray levels, which is then the termination's error bound. 0
    /// turns it off (`--no-ert`). In the per-pixel mode the residual is
    /// instead the budget the ray has left (off if this is 0). The shaders
    /// read what follows from it (`Derived`).
    pub ert_residual: f64 = DEFAULT_ERT_RESIDUAL,
    /// Per-pixel mode: the most its early termination may leave (gray
    /// levels) where that is less than the budget a ray has left; `None`:
    /// the budget left. Not a scene key: `precast bench` holds it at E
    /// while it asks for k E, so that its calibration scales the
    /// quadrature's bound alone.
    #[serde(skip)]
    pub pixel_ert_cap: Option<f64> = None,
    /// Per-pixel mode: render first with the quadrature's a priori budget
    /// this many times `pixel_error` (early termination leaving at most
    /// `pixel_error`), then render again, at `pixel_error`, only the
    /// pixels whose a posteriori estimate (`estimate::Estimate`) exceeds
    /// it (docs/design.md, "Refinement"). 1: one pass at `pixel_error`,
    /// every pixel's a priori bound within it. 1..=64.
    pub refine: f64 = DEFAULT_REFINE,
    /// Per-pixel mode: make the a posteriori estimate of every pixel
    /// (`Rendered::error_estimate`) in a render of one pass as well (a
    /// refined render always does; it costs the caster some arithmetic
    /// per sample).
    pub estimate: bool = false,
    /// Image width in pixels.
    pub width: u32 = 256 => uint,
    /// Image height in pixels.
    pub height: u32 = 256 => uint,
    /// Format of the voxel tau/sigma textures ((SC)R and adaptive).
    pub tau_sigma_format: TexFormat = TexFormat::R8,
    /// Largest |Haar coefficient| still counted as zero for the RMF (default 0).
    pub rmf_tolerance: f64 = 0.0 => float,
    /// Constant-step (SC)R at R8 tau/sigma reads a cell-gathered copy (one
    /// 16-byte texel per cell instead of 16 fetches; 16 B/voxel more GPU
    /// memory, kept with the cached attributes until they are replaced; the
    /// same image up to f32 rounding). `false` reads the plain textures
    /// (2 B/voxel). No effect at R16 / R32F or on other methods (see
    /// `cpu::scr_cells`).
    pub scr_cells: bool = true,
    /// What of the volume is rendered (the scene's `[clip]` table, not
    /// `[render]`'s: it is geometry, like the camera).
    #[serde(skip)]
    pub clip: Clip = Clip::default(),
    /// Render only this slab's samples (`brick`; `render --brick i/N`).
    #[serde(skip)]
    pub brick: Option<Brick> = None,
    /// Cap on the device memory the GPU renderer allocates, in bytes
    /// (`--memory-budget`; default: the largest device-local heap). A
    /// volume whose render does not fit it (or `maxImageDimension3D`) is
    /// rendered in bricks (`gpu::renderer::bricked`). It applies to the
    /// device context for the render's duration and counts precast's own
    /// allocations (the allocator's blocks may hold more). Scenes may give
    /// a number of bytes or a string with a unit ("512 MiB", "2G").
    #[serde(deserialize_with = "crate::bytes::deserialize_opt")]
    pub memory_budget: Option<u64> = None,
}
