#version 450
// The (SC)R cell gather: for every voxel (x, y, z), the 8-bit voxel tau and
// sigma of the 2^3 corners of the cell it is the lowest corner of (corners
// clamped to the volume), packed into one RGBA32_UINT texel, so that the
// constant-step (SC)R ray caster reads a cell in one texel fetch instead of
// 16 (see sample_scr_cell in sample_scr.glsl). Runs after the attribute pass
// on its R8 tau/sigma textures; a pure re-layout of their bytes.
// mirrors: cpu::scr_cells::gather (the layout, documented there)
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = ATTR_GROUP, local_size_y = ATTR_GROUP, local_size_z = ATTR_GROUP) in;
#include "params.glsl"
layout(set = 0, binding = 1) uniform texture3D u_tau;
layout(set = 0, binding = 2) uniform texture3D u_sigma;
layout(set = 0, binding = 3, rgba32ui) uniform writeonly uimage3D u_cells;

// The byte of an R8_UNORM texel value (exact: the texel is b / 255).
uint unorm8_byte(float v) {
    return uint(v * 255.0 + 0.5);
}

void main() {
    // Dispatched in z slabs of the textures; P.dispatch.slab_first_slice is the
    // slab's first slice. v is a texel, voxel v + P.volume.vox_lo.
    ivec3 v = ivec3(gl_GlobalInvocationID) + ivec3(0, 0, int(P.dispatch.slab_first_slice));
    ivec3 hi = local_dims() - 1;
    if (any(greaterThan(v, hi))) {
        return;
    }
    uvec4 cell = uvec4(0u);
    [[unroll]] for (int k = 0; k < 2; k++) {
        [[unroll]] for (int j = 0; j < 2; j++) {
            [[unroll]] for (int i = 0; i < 2; i++) {
                ivec3 c = min(v + ivec3(i, j, k), hi);
                uint shift = uint(8 * (i + 2 * j));
                cell[k] |= unorm8_byte(texelFetch(u_tau, c, 0).r) << shift;
                cell[2 + k] |= unorm8_byte(texelFetch(u_sigma, c, 0).r) << shift;
            }
        }
    }
    imageStore(u_cells, v, cell);
}
