// The members of the GPU parameter block, once: `params/mod.rs` expands
// this list into the `#[repr(C)]` structs of `Params`, and `build.rs` into
// the GLSL declaration that shaders/include/params.glsl includes, so the
// two cannot disagree on a member; tests/shaders.rs checks the std140
// offsets glslang gives against the Rust ones. The block's first group,
// `options`, is not listed here: it is the render options a shader reads,
// declared with the options themselves (src/options/fields.rs).
//
// Each group is a struct of whole 16-byte slots (std140 packs a scalar
// after a 3-vector, and four scalars, into one slot; `_pad` members fill a
// slot and are never read). Types are GLSL's: float, uint, vec3, uvec2,
// uvec3, and arrays of vec4 / uvec4 (a length in brackets: a `layout`
// constant or a literal).
params_block! {
    /// The camera in ray-length units (world / `Grid::unit`).
    camera: CameraParams {
        /// Eye position.
        eye: vec3,
        /// 0 orthographic, 1 perspective.
        perspective: uint,
        /// Unit forward.
        forward: vec3,
        /// Half the view height (orthographic) or tan(fov / 2) (perspective).
        view_scale: float,
        /// Unit right.
        right: vec3,
        _pad0: uint,
        /// Unit image up.
        up: vec3,
        _pad1: uint,
    }
    /// The volume's grid, and the voxels the voxel textures hold.
    volume: VolumeParams {
        /// Volume size (nx, ny, nz).
        dims: uvec3,
        /// Stored precision (8 or 16 bits).
        bits: uint,
        /// Index step length per axis in ray-length units.
        ratio: vec3,
        _pad0: uint,
        /// Index coordinates of the volume centre.
        centre: vec3,
        _pad1: uint,
        /// The voxels `vox_lo ..= vox_hi` the voxel textures hold (texel 0
        /// is voxel `vox_lo`): the whole volume, or a brick's voxel box.
        vox_lo: uvec3,
        _pad2: uint,
        vox_hi: uvec3,
        _pad3: uint,
    }
    /// What one dispatch of a pass covers.
    dispatch: DispatchParams {
        /// Ray casting: pixel origin of the tile being dispatched.
        tile_origin: uvec2,
        /// Ray casting: the workgroup-to-block stride and the tile's blocks
        /// per row (`gpu::passes::raycast::block_stride`).
        block_stride: uint,
        tile_blocks_x: uint,
        /// Slabbed passes (attribute pass, RMF support, cell gather): the
        /// first slice of the slab being dispatched.
        slab_first_slice: uint,
        /// Attribute pass: workgroups per row of its work-list dispatch
        /// (`gpu::passes::attributes::list_row`).
        list_row: uint,
        /// Attribute pass: what it computes (`AttributeMode::code`).
        attribute_mode: uint,
        /// Adaptive ray casting of a pixel list (a refinement round): the
        /// list index of the dispatch's first invocation, and the list's
        /// length (0: the dispatch covers a tile instead).
        pixel_list_start: uint,
        pixel_list_len: uint,
        _pad0: uint,
        _pad1: uint,
        _pad2: uint,
    }
    /// What a render derives from its options (`options::Derived`): its
    /// error model and early termination.
    render: RenderParams {
        /// `layout::ERROR_MODEL_*`: which error measure the attribute pass
        /// stores, and which subdivision rule the adaptive caster applies.
        error_model: uint,
        /// Per-pixel mode: a ray stops once what could still reach its
        /// pixel is at most the budget it has left, and at most this (gray
        /// levels; 0: never).
        pixel_ert_cap: float,
        /// Other modes: a ray stops once its transmittance is at most this
        /// (the fixed residual over the largest emission).
        ert_transmittance: float,
        /// Error bound per unit length of an (SC)R sample from the tau/sigma
        /// texture quantisation, for the error map.
        scr_quantum: float,
        /// 1: the adaptive caster makes the a posteriori estimate
        /// (`options::Derived::estimate`; the shader takes it from the
        /// CAST_ESTIMATE specialisation constant, `CastMode`; kept so a
        /// capture shows it).
        estimate: uint,
        _pad0: uint,
        _pad1: uint,
        _pad2: uint,
        /// The paper's mode: the RRL of each attribute byte for the
        /// render's E_b and bits (`subdivision::rrl_table`), four bytes per
        /// word.
        rrl_table: uvec4[16],
    }
    /// Classification: tau and sigma scales, iso surfaces or a table.
    transfer: TransferParams {
        /// Voxel tau = texel * tau_scale, sigma = texel * sigma_scale (the
        /// largest tau and sigma the transfer function can give).
        tau_scale: float,
        sigma_scale: float,
        /// The largest emission tau / sigma (`Transfer::shade_max`).
        shade_max: float,
        /// Iso surfaces (the shaders take the count from the ISO_COUNT
        /// specialisation constant; kept so a capture shows the shape).
        iso_count: uint,
        /// Per surface (value, opacity, thickness, 0).
        iso: vec4[MAX_ISO],
        /// A transfer table (`transfer::Table`), its point counts being
        /// specialisation constants: per point (opacity value, opacity,
        /// gradient magnitude, gradient factor) ...
        table_og: vec4[MAX_TABLE_POINTS],
        /// ... and (value, red, green, blue).
        table_colour: vec4[MAX_TABLE_POINTS],
        /// `Table::density`, and whether the emission is shaded (1) or 255.
        table_density: float,
        table_shade: uint,
        _pad0: uvec2,
    }
    /// Phong shading and its lights.
    shading: ShadingParams {
        ambient: float,
        diffuse: float,
        specular: float,
        shininess: float,
        /// Fixed unit view vector for the half-vector.
        view: vec3,
        /// Lights (count from the LIGHT_COUNT specialisation constant).
        light_count: uint,
        /// Per light (direction xyz, intensity).
        lights: vec4[MAX_LIGHTS],
        /// Per light, the half-way vector `transfer::half_vector` (xyz).
        halfway: vec4[MAX_LIGHTS],
    }
    /// Clipping (`clip::Bounds`): the index-space box rays integrate in and
    /// `plane_count` kept half-spaces `n . p >= c` as (n, c).
    clip: ClipParams {
        lo: vec3,
        plane_count: uint,
        hi: vec3,
        _pad0: uint,
        planes: vec4[MAX_CLIP_PLANES],
    }
    /// Brick (`brick::Brick`): `mode` (`layout::BRICK_*`; NONE for the
    /// whole render), its regions `lo .. hi` and its faces in index
    /// coordinates (+-INF at the volume's own faces).
    brick: BrickParams {
        lo: uvec3,
        mode: uint,
        hi: uvec3,
        _pad0: uint,
        face_lo: vec3,
        _pad1: uint,
        face_hi: vec3,
        _pad2: uint,
    }
}
