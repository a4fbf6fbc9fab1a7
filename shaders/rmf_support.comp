#version 450
// variants: TS_FORMAT=r8,r16,r32f
// Second dispatch of the attribute pre-pass: the support condition of the RMF.
// A region keeps RMF = (SC)R only if the stored voxel tau/sigma that trilinear
// interpolation inside it reads (the 3^3 voxels around it) all equal its own,
// so (SC)R reproduces the constant exactly there; a region demoted to R(SC)
// takes its RRL from the largest D(c) of that neighbourhood, since its own
// samples (all constant) give D = 0 (see cpu::attributes::rmf_support).
// CPU mirror: cpu::attributes::rmf_support
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = ATTR_GROUP, local_size_y = ATTR_GROUP, local_size_z = ATTR_GROUP) in;
#include "params.glsl"
layout(set = 0, binding = 1) uniform texture3D u_tau;
layout(set = 0, binding = 2) uniform texture3D u_sigma;
layout(set = 0, binding = 3, r8ui) uniform uimage3D u_attr;
layout(set = 0, binding = 4) uniform texture3D u_d;
// How many regions keep RMF = (SC)R with a non-zero voxel tau or sigma: the
// renderer picks the adaptive ray caster without an (SC)R sampling path when
// there are none (see adaptive.comp, NONEMPTY_SCR). And the largest final RRL
// of any region, which bounds the work of a ray (gpu::raycast::tile_edge).
layout(set = 0, binding = 5, std430) buffer SupportCounts {
    uint u_nonempty_scr;
    uint u_max_rrl;
};

// Raises u_max_rrl to `rrl` (the plain read first keeps most invocations
// off the atomic once the maximum is reached; a stale read only costs an
// extra atomic).
void note_rrl(uint rrl) {
    if (rrl > u_max_rrl) {
        atomicMax(u_max_rrl, rrl);
    }
}
#include "attributes.glsl"

void main() {
    // The pass is dispatched in z slabs; P.tile.z is the slab's first slice.
    ivec3 v = ivec3(gl_GlobalInvocationID) + ivec3(0, 0, int(P.tile.z));
    ivec3 hi = ivec3(P.dims.xyz) - 1;
    if (any(greaterThan(v, hi))) {
        return;
    }
    uint a = imageLoad(u_attr, v).r;
    if ((a & ATTR_RMF_BIT) == 0u) {
        note_rrl(a & ATTR_RRL_MASK);
        return;
    }
    float t0 = texelFetch(u_tau, v, 0).r;
    float s0 = texelFetch(u_sigma, v, 0).r;
    bool same = true;
    float dmax = 0.0;
    [[unroll]] for (int z = -1; z <= 1; z++) {
        [[unroll]] for (int y = -1; y <= 1; y++) {
            [[unroll]] for (int x = -1; x <= 1; x++) {
                ivec3 c = clamp(v + ivec3(x, y, z), ivec3(0), hi);
                same = same && texelFetch(u_tau, c, 0).r == t0 && texelFetch(u_sigma, c, 0).r == s0;
                dmax = max(dmax, texelFetch(u_d, c, 0).r);
            }
        }
    }
    if (!same) {
        uint rrl = rrl_from_d(dmax, P.march.y, P.image.w);
        imageStore(u_attr, v, uvec4(pack_attribute(false, rrl)));
        note_rrl(rrl);
    } else {
        note_rrl(a & ATTR_RRL_MASK);
        if (t0 != 0.0 || s0 != 0.0) {
            atomicAdd(u_nonempty_scr, 1u);
        }
    }
}
