// The one uniform block of every shader.
// mirrors: params::Params (same members, same order; layout checked by tests/shaders.rs)
layout(set = 0, binding = 0, std140) uniform ParamsBlock {
    vec3 eye;
    uint perspective;
    vec3 forward;
    float view_scale;
    vec3 right;
    uint _pad0;
    vec3 up;
    uint _pad1;
    uvec3 dims;
    uint volume_bits;
    vec3 ratio;
    uint _pad2;
    vec3 centre;
    uint _pad3;
    uint width;
    uint height;
    uint method;
    uint rrl_bits;
    float step;
    float eb;
    float tau_scale;
    float sigma_scale;
    float ambient;
    float diffuse;
    float specular;
    float shininess;
    vec3 view;
    uint _pad4;
    uint iso_count;
    uint light_count;
    uint attribute_mode;
    float rmf_tolerance;
    uint error_model;
    float shade_max;
    float pixel_error;
    float ert_residual;
    uvec2 tile_origin;
    uint block_stride;
    uint tile_blocks_x;
    uint slab_first_slice;
    uint list_row;
    float scr_quantum;
    float ert_transmittance;
    vec3 clip_lo;
    uint clip_plane_count;
    vec3 clip_hi;
    uint _pad6;
    vec4 clip_planes[MAX_CLIP_PLANES];
    uvec3 brick_lo;
    uint brick_mode;
    uvec3 brick_hi;
    uint _pad7;
    vec3 brick_face_lo;
    uint _pad8;
    vec3 brick_face_hi;
    uint _pad9;
    uvec3 vox_lo;
    uint _pad10;
    uvec3 vox_hi;
    uint _pad11;
    uvec4 rrl_table[16];
    vec4 iso[MAX_ISO];
    vec4 lights[MAX_LIGHTS];
    vec4 halfway[MAX_LIGHTS];
    vec4 table_og[MAX_TABLE_POINTS];
    vec4 table_colour[MAX_TABLE_POINTS];
    float table_density;
    uint table_shade;
    uvec2 _pad12;
} P;

// The voxel textures (the volume's tiles, voxel tau/sigma, attributes,
// D(c), (SC)R cells) hold voxels P.vox_lo ..= P.vox_hi: the whole volume,
// or one brick's voxel box in a bricked render (brick::Brick::voxel_box).
// Indices elsewhere are the volume's.

// Voxels per axis the voxel textures hold.
ivec3 local_dims() {
    return ivec3(P.vox_hi - P.vox_lo) + 1;
}

// The texel of voxel v, clamped to the edge: for the whole volume, the
// clamp-to-edge of every reconstruction; in a brick, the same for every
// voxel its regions read (the ghost layers hold them).
ivec3 voxel_texel(ivec3 v) {
    return clamp(v, ivec3(P.vox_lo), ivec3(P.vox_hi)) - ivec3(P.vox_lo);
}
