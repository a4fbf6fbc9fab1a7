#version 450
// variants: VOLUME_BITS=8,16 TS_FORMAT=r8,r16,r32f
// Attribute pre-pass (Sano et al. 3-4.1), one invocation per voxel: voxel tau/sigma
// (for (SC)R) and, when P.counts.z != 0, the RMF/RRL attribute byte and D(c)
// (read by rmf_support.comp, the pass's second dispatch).
// CPU mirror: src/cpu/attributes.rs
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = ATTR_GROUP, local_size_y = ATTR_GROUP, local_size_z = ATTR_GROUP) in;
#include "params.glsl"
layout(set = 0, binding = 1, std430) readonly buffer VolumeWords { uint u_volume_words[]; };
layout(set = 0, binding = 2, TS_FORMAT) uniform writeonly image3D u_tau_out;
layout(set = 0, binding = 3, TS_FORMAT) uniform writeonly image3D u_sigma_out;
layout(set = 0, binding = 4, r8ui) uniform writeonly uimage3D u_attr_out;
layout(set = 0, binding = 5, r32f) uniform writeonly image3D u_d_out;
#include "filter.glsl"
#include "transfer.glsl"
#include "sample.glsl"
#include "attributes.glsl"

// mirrors: attributes::far_from_surfaces
bool far_from_surfaces(float lo, float hi) {
    float range = hi - lo;
    for (uint n = 0u; n < P.counts.x; n++) {
        vec4 s = P.iso[n];
        float m = (FAR_VALUE_MARGIN + FAR_GRADIENT_MARGIN * s.z) * range;
        if (s.x >= lo - m && s.x <= hi + m) {
            return false;
        }
    }
    return true;
}

// The 4^3 R(SC) samples of the voxel region centred on voxel v, sharing the
// 5^3 voxels they read. Same arithmetic as filter::reconstruct at
// v + (sample_offset(i), sample_offset(j), sample_offset(k)):
// offset -3/8, -1/8 -> base v - 1, t = 5/8, 7/8; offset 1/8, 3/8 -> base v, t = 1/8, 3/8.
// mirrors: the sub-sample loop of cpu::attributes::attribute_voxel
// Returns false without computing anything when every sub-sample is known to
// equal the centre's tau/sigma: the 5^3 voxels are all equal, or no iso
// surface is reachable from their value range (see far_from_surfaces).
// mirrors: the `skip` case of cpu::attributes::attribute_voxel
bool region_samples(ivec3 v, out float ct[64], out float cs[64]) {
    float vox[125];
    float lo = 3.0e38, hi = -3.0e38;
    [[unroll]] for (int z = 0; z < 5; z++) {
        [[unroll]] for (int y = 0; y < 5; y++) {
            [[unroll]] for (int x = 0; x < 5; x++) {
                float val = voxel_value(v + ivec3(x, y, z) - 2);
                vox[x + 5 * (y + 5 * z)] = val;
                lo = min(lo, val);
                hi = max(hi, val);
            }
        }
    }
    if (hi == lo || far_from_surfaces(lo, hi)) {
        return false;
    }
    const float ts[4] = float[4](0.625, 0.875, 0.125, 0.375);
    [[unroll]] for (int k = 0; k < 4; k++) {
        int bk = k < 2 ? 0 : 1;
        vec4 wz = catmull_rom(ts[k]), dz = c1_2ef(ts[k]);
        [[unroll]] for (int j = 0; j < 4; j++) {
            int bj = j < 2 ? 0 : 1;
            vec4 wy = catmull_rom(ts[j]), dy = c1_2ef(ts[j]);
            [[unroll]] for (int i = 0; i < 4; i++) {
                int bi = i < 2 ? 0 : 1;
                vec4 wx = catmull_rom(ts[i]), dx = c1_2ef(ts[i]);
                float value = 0.0;
                vec3 grad = vec3(0.0);
                [[unroll]] for (int c = 0; c < 4; c++) {
                    [[unroll]] for (int b = 0; b < 4; b++) {
                        float sv = 0.0, sd = 0.0;
                        [[unroll]] for (int a = 0; a < 4; a++) {
                            float val = vox[(bi + a) + 5 * ((bj + b) + 5 * (bk + c))];
                            sv += wx[a] * val;
                            sd += dx[a] * val;
                        }
                        value += wy[b] * wz[c] * sv;
                        grad.x += wy[b] * wz[c] * sd;
                        grad.y += dy[b] * wz[c] * sv;
                        grad.z += wy[b] * dz[c] * sv;
                    }
                }
                vec2 s = tau_sigma(value, grad / P.ratio.xyz);
                ct[i + 4 * (j + 4 * k)] = s.x;
                cs[i + 4 * (j + 4 * k)] = s.y;
            }
        }
    }
    return true;
}

void main() {
    // The pass is dispatched in z slabs; P.tile.z is the slab's first slice.
    ivec3 v = ivec3(gl_GlobalInvocationID) + ivec3(0, 0, int(P.tile.z));
    if (any(greaterThanEqual(v, ivec3(P.dims.xyz)))) {
        return;
    }
    vec2 centre = sample_rsc(vec3(v));
    imageStore(u_tau_out, v, vec4(P.march.z > 0.0 ? centre.x / P.march.z : 0.0));
    imageStore(u_sigma_out, v, vec4(P.march.w > 0.0 ? centre.y / P.march.w : 0.0));
    if (P.counts.z == 0u) {
        return;
    }
    float ct[64], cs[64];
    if (!region_samples(v, ct, cs)) {
        [[unroll]] for (int i = 0; i < 64; i++) {
            ct[i] = centre.x;
            cs[i] = centre.y;
        }
    }
    if (P.counts.z == 2u) {
        // Timing mode (Table 2): stop after the tau/sigma evaluation, keeping
        // its result alive through a store the caller discards.
        float sum = 0.0;
        for (int i = 0; i < 64; i++) {
            sum += ct[i] + cs[i];
        }
        imageStore(u_d_out, v, vec4(sum));
        return;
    }
    float ht[56], hs[56];
    haar_coefficients(ct, ht);
    haar_coefficients(cs, hs);
    vec3 delta = P.ratio.xyz * 0.25;
    float d = error_measure(centre.x, centre.y, haar_derivatives(ht, delta), haar_derivatives(hs, delta));
    bool scr = is_constant(ht, P.attr.x) && is_constant(hs, P.attr.x);
    imageStore(u_attr_out, v, uvec4(pack_attribute(scr, rrl_from_d(d, P.march.y, P.image.w))));
    imageStore(u_d_out, v, vec4(d));
}
