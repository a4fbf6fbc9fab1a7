#version 450
// variants: TS_FORMAT=r8,r16,r32f
// Second dispatch of the attribute pre-pass: the support condition of the RMF.
// A region keeps RMF = (SC)R only if the stored voxel tau/sigma that trilinear
// interpolation inside it reads (the 3^3 voxels around it) all equal its own,
// so (SC)R reproduces the constant exactly there; a region demoted to R(SC)
// takes as its D(c) the largest of that neighbourhood, since its own
// samples (all constant) give D = 0; in the per-pixel mode every R(SC)
// region takes the largest of its own and its six face neighbours' (see
// cpu::rmf_support::rmf_support). tau is compared in all its
// components: a colour table's RGBA tau/sigma texture is bound as u_tau
// (its red, green and blue) and, through a view reading its alpha, as
// u_sigma; a gray R texture reads (tau, 0, 0).
// mirrors: cpu::rmf_support::rmf_support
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
// there are none (see adaptive.comp, NONEMPTY_SCR). And the largest final
// attribute byte of any region (the largest D), which bounds the work of a
// ray (gpu::passes::raycast::tile_edge).
layout(set = 0, binding = 5, std430) buffer SupportCounts {
    uint u_nonempty_scr;
    uint u_max_code;
};

// Raises u_max_code to `code` (the plain read first keeps most invocations
// off the atomic once the maximum is reached; a stale read only costs an
// extra atomic).
void note_code(uint code) {
    if (code > u_max_code) {
        atomicMax(u_max_code, code);
    }
}
#include "transfer.glsl"
#include "attributes.glsl"

// Each invocation takes SUPPORT_RUN voxels along x and reads the 3^3
// neighbourhoods of all of them once, as one (SUPPORT_RUN + 2) x 3 x 3
// block: 3 (SUPPORT_RUN + 2) / SUPPORT_RUN texels per voxel and image
// instead of 27 (SIMD devices pay every fetch of a masked branch). Results
// are per voxel, the same whatever the grouping.
const int SPAN = int(SUPPORT_RUN) + 2;
void main() {
    // The pass is dispatched in z slabs of the textures; P.dispatch.slab_first_slice
    // is the slab's first slice. v0 is a texel, voxel v0 + P.volume.vox_lo.
    ivec3 v0 = ivec3(gl_GlobalInvocationID) * ivec3(int(SUPPORT_RUN), 1, 1) + ivec3(0, 0, int(P.dispatch.slab_first_slice));
    ivec3 hi = local_dims() - 1;
    if (any(greaterThan(v0, hi))) {
        return;
    }
    // Block (x, y, z) = voxel v0 + (x - 1, y - 1, z - 1), clamped per axis.
    vec3 bt[SPAN * 9];
    float bs[SPAN * 9], bd[SPAN * 9];
    [[unroll]] for (int z = 0; z < 3; z++) {
        [[unroll]] for (int y = 0; y < 3; y++) {
            [[unroll]] for (int x = 0; x < SPAN; x++) {
                ivec3 c = voxel_texel(v0 + ivec3(P.volume.vox_lo) + ivec3(x - 1, y - 1, z - 1));
                int i = x + SPAN * (y + 3 * z);
                bt[i] = texelFetch(u_tau, c, 0).rgb;
                bs[i] = texelFetch(u_sigma, c, 0).r;
                bd[i] = texelFetch(u_d, c, 0).r;
            }
        }
    }
    uint max_code = 0u, nonempty = 0u;
    [[unroll]] for (int j = 0; j < int(SUPPORT_RUN); j++) {
        ivec3 v = v0 + ivec3(j, 0, 0);
        if (v.x <= hi.x) {
            uint code = imageLoad(u_attr, v).r;
            if (code != ATTR_SCR && P.render.error_model == ERROR_MODEL_PIXEL) {
                // Per-pixel mode: an R(SC) region's D is the largest of its
                // own and its six face neighbours' (the Haar estimates are
                // local to each region; see cpu::rmf_support::rmf_support).
                float dmax = 0.0;
                [[unroll]] for (int z = 0; z < 3; z++) {
                    [[unroll]] for (int y = 0; y < 3; y++) {
                        [[unroll]] for (int x = 0; x < 3; x++) {
                            if (abs(x - 1) + abs(y - 1) + abs(z - 1) <= 1) {
                                dmax = max(dmax, bd[(j + x) + SPAN * (y + 3 * z)]);
                            }
                        }
                    }
                }
                code = pack_attribute(false, dmax);
                imageStore(u_attr, v, uvec4(code));
            } else if (code == ATTR_SCR) {
                int centre = (j + 1) + SPAN * (1 + 3 * 1);
                vec3 t0 = bt[centre];
                float s0 = bs[centre];
                bool same = true;
                float dmax = 0.0;
                [[unroll]] for (int z = 0; z < 3; z++) {
                    [[unroll]] for (int y = 0; y < 3; y++) {
                        [[unroll]] for (int x = 0; x < 3; x++) {
                            int i = (j + x) + SPAN * (y + 3 * z);
                            same = same && bt[i] == t0 && bs[i] == s0;
                            dmax = max(dmax, bd[i]);
                        }
                    }
                }
                if (!same) {
                    code = pack_attribute(false, dmax);
                    imageStore(u_attr, v, uvec4(code));
                } else if (t0 != vec3(0.0) || s0 != 0.0) {
                    nonempty += 1u;
                }
            }
            max_code = max(max_code, code);
        }
    }
    note_code(max_code);
    if (nonempty != 0u) {
        atomicAdd(u_nonempty_scr, nonempty);
    }
}
