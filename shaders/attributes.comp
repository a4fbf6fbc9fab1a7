#version 450
// variants: VOLUME_BITS=8,16 TS_FORMAT=r8,r16,r32f,rgba8,rgba16,rgba32f ATTR_LIST=0,1 ATTR_COLOUR=0,1
// variants-skip: TS_FORMAT=r8 ATTR_COLOUR=1
// variants-skip: TS_FORMAT=r16 ATTR_COLOUR=1
// variants-skip: TS_FORMAT=r32f ATTR_COLOUR=1
// variants-skip: TS_FORMAT=rgba8 ATTR_COLOUR=0
// variants-skip: TS_FORMAT=rgba16 ATTR_COLOUR=0
// variants-skip: TS_FORMAT=rgba32f ATTR_COLOUR=0
// Attribute pre-pass (Sano et al. 3-4.1), in two dispatches of this shader:
// - ATTR_LIST=0, one invocation per voxel: voxel tau/sigma (for (SC)R) and,
//   when P.dispatch.attribute_mode != 0, the attribute byte and D(c) of every region whose
//   4^3 sub-samples are known to equal its centre's (region_is_constant);
//   the other regions go on a work list.
// - ATTR_LIST=1, one invocation per listed region (an indirect dispatch whose
//   size the first dispatch counted): the 64 R(SC) sub-samples, their Haar
//   analysis, D(c) and the attribute byte.
// The split is a schedule, not a change of the result: every region gets
// what cpu::attributes::attribute_voxel computes. It keeps the regions that
// need no reconstruction off the SIMD lanes of the expensive part (llvmpipe
// runs both sides of every `if` on a whole vector of lanes).
// rmf_support.comp, the pass's last dispatch, reads the attributes and D(c).
// ATTR_COLOUR=1 is the pass for a colour table: its three components in
// one pass, tau red, green, blue and sigma in one RGBA texture (binding 2;
// binding 3 is unused), and one attribute byte whose D(c) is the largest of
// the components' (an RMF of (SC)R only where all are constant), which
// serves the caster of every component (cpu::attributes::attribute_voxel).
// mirrors: cpu::attributes (the per-region computation; the split into two
// dispatches is a schedule)
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
#if ATTR_LIST == 1
layout(local_size_x = ATTR_LIST_GROUP) in;
#else
layout(local_size_x = ATTR_GROUP, local_size_y = ATTR_GROUP, local_size_z = ATTR_GROUP) in;
#endif
#include "params.glsl"
layout(set = 0, binding = 1) uniform utexture3D u_volume_tiles;
layout(set = 0, binding = 2, TS_FORMAT) uniform writeonly image3D u_tau_out;
#if ATTR_COLOUR == 0
layout(set = 0, binding = 3, TS_FORMAT) uniform writeonly image3D u_sigma_out;
#endif
layout(set = 0, binding = 4, r8ui) uniform writeonly uimage3D u_attr_out;
layout(set = 0, binding = 5, r32f) uniform writeonly image3D u_d_out;
// The regions that need their sub-samples reconstructed, as voxel indices
// x + dims.x (y + dims.y (z - slab's first slice)), with the indirect
// dispatch size of the ATTR_LIST=1 dispatch: u_list_groups counts
// ATTR_LIST_GROUP-sized groups in rows of at most P.dispatch.list_row groups
// (layout::ATTR_LIST_ROW unless a test shrinks it). The host zeroes the
// header (z = 1) before each slab. Layout: gpu::passes::attributes::WORK_LIST_HEADER.
layout(set = 0, binding = 6, std430) buffer WorkList {
    uint u_list_groups[3];
    uint u_list_count;
    uint u_list[];
};

// The work-list entry of texel v (voxel v + P.volume.vox_lo) of the slab starting
// at slice P.dispatch.slab_first_slice of the textures.
uint list_entry(ivec3 v) {
    uvec3 n = uvec3(local_dims());
    return uint(v.x) + n.x * (uint(v.y) + n.y * (uint(v.z) - P.dispatch.slab_first_slice));
}

// The texel of work-list entry e (inverse of list_entry).
ivec3 list_texel(uint e) {
    uvec3 n = uvec3(local_dims());
    return ivec3(e % n.x, (e / n.x) % n.y, e / (n.x * n.y) + P.dispatch.slab_first_slice);
}
#include "filter.glsl"
#include "transfer.glsl"
#include "sample.glsl"
// A sub-sample: (tau, sigma), or a colour table's (tau red, green, blue,
// sigma); TAU_COMPONENTS of tau, sigma last.
#if ATTR_COLOUR == 1
#define TS vec4
#define TAU_COMPONENTS 3
#define TAU_SIGMA tau_sigma_rgb
#else
#define TS vec2
#define TAU_COMPONENTS 1
#define TAU_SIGMA tau_sigma
#endif
#include "attributes.glsl"

// R(SC) at the voxel itself from its 5^3 neighbourhood: the 4^3 around it
// in load_neighbourhood's order, at fraction 0, so the same arithmetic and
// result as sample_rsc(vec3(v), v) without reading the voxels again.
// mirrors: cpu::sample::sample_rsc (at the voxel: the `tau, sigma` of attribute_voxel)
TS centre_sample(in float vox[125]) {
    float n[64];
    [[unroll]] for (int k = 0; k < 4; k++) {
        [[unroll]] for (int j = 0; j < 4; j++) {
            [[unroll]] for (int i = 0; i < 4; i++) {
                n[i + 4 * (j + 4 * k)] = vox[(i + 1) + 5 * ((j + 1) + 5 * (k + 1))];
            }
        }
    }
    float f;
    vec3 g;
    reconstruct_from(n, vec3(0.0), f, g);
    return TAU_SIGMA(f, g / P.volume.ratio);
}

// True when every sub-sample of the region is known to equal the centre's
// tau/sigma without computing it: its 5^3 voxels are all equal, or no
// opacity is reachable from their value range (see transparent_over).
// mirrors: cpu::attributes::attribute_voxel (its `skip` case)
bool region_is_constant(float lo, float hi) {
    return hi == lo || transparent_over(lo, hi);
}

// The 4^3 R(SC) samples of the voxel region centred on voxel v, from the
// 5^3 voxels they read (reconstruct_region: the weights of
// filter::reconstruct at v + (sample_offset(i), sample_offset(j),
// sample_offset(k)), applied one axis at a time).
// mirrors: cpu::attributes::attribute_voxel (its sub-sample loop)
#if ATTR_COLOUR == 1
// A colour table's: (tau, sigma) of each component k in c[k] (sigma the
// same in all three), computed once per sub-sample, for the gray analysis
// of each component below; `sum` adds them all up for the timing mode.
// (A loop over c for that sum, as the gray pass has, added 6 s to the
// pass's first-dispatch compile on llvmpipe.)
void region_samples(in float vox[125], out vec2 c[TAU_COMPONENTS][64], out float sum) {
    float value[64];
    vec3 grad[64];
    reconstruct_region(vox, value, grad);
    // A table's classification is long code: unrolled 64 times it took
    // llvmpipe over 20 s to compile (64 iterations here are far below its
    // 65535-iteration loop limit).
    sum = 0.0;
    [[dont_unroll]] for (int n = 0; n < 64; n++) {
        vec4 s = tau_sigma_rgb(value[n], grad[n] / P.volume.ratio);
        [[unroll]] for (int k = 0; k < TAU_COMPONENTS; k++) {
            c[k][n] = vec2(s[k], s.w);
        }
        sum += dot(s, vec4(1.0));
    }
}
#else
void region_samples(in float vox[125], out vec2 c[64]) {
    float value[64];
    vec3 grad[64];
    reconstruct_region(vox, value, grad);
    if (table_mode()) {
        // As above.
        [[dont_unroll]] for (int n = 0; n < 64; n++) {
            c[n] = tau_sigma(value[n], grad[n] / P.volume.ratio);
        }
    } else {
        [[unroll]] for (int n = 0; n < 64; n++) {
            c[n] = tau_sigma(value[n], grad[n] / P.volume.ratio);
        }
    }
}
#endif

// The error measure of a region of centre (tau, sigma) with the Haar
// derivative estimates dt (tau's) and ds (sigma's).
float region_measure(vec2 centre, Derivatives dt, Derivatives ds) {
    return P.render.error_model == ERROR_MODEL_PIXEL
        ? pixel_error_measure(centre.x, centre.y, dt, ds, P.transfer.shade_max)
        : error_measure(centre.x, centre.y, dt, ds);
}

// Stores the attribute byte and D(c) of region v.
void store_attributes(ivec3 v, float d, bool scr) {
    imageStore(u_attr_out, v, uvec4(pack_attribute(scr, d)));
    imageStore(u_d_out, v, vec4(d));
}

#if ATTR_LIST == 0
void main() {
    // The pass is dispatched in z slabs of the textures; P.dispatch.slab_first_slice
    // is the slab's first slice. v is a texel, voxel v + P.volume.vox_lo.
    ivec3 v = ivec3(gl_GlobalInvocationID) + ivec3(0, 0, int(P.dispatch.slab_first_slice));
    if (any(greaterThanEqual(v, local_dims()))) {
        return;
    }
    float vox[125];
    float lo, hi;
    region_voxels(v + ivec3(P.volume.vox_lo), vox, lo, hi);
    TS centre = centre_sample(vox);
#if ATTR_COLOUR == 1
    imageStore(u_tau_out, v, vec4(P.transfer.tau_scale > 0.0 ? centre.rgb / P.transfer.tau_scale : vec3(0.0),
                                  P.transfer.sigma_scale > 0.0 ? centre.a / P.transfer.sigma_scale : 0.0));
#else
    imageStore(u_tau_out, v, vec4(P.transfer.tau_scale > 0.0 ? centre.x / P.transfer.tau_scale : 0.0));
    imageStore(u_sigma_out, v, vec4(P.transfer.sigma_scale > 0.0 ? centre.y / P.transfer.sigma_scale : 0.0));
#endif
    if (P.dispatch.attribute_mode == 0u) {
        return;
    }
    if (region_is_constant(lo, hi)) {
        // Every sub-sample equals the centre: all Haar coefficients are 0,
        // so are the derivative estimates, and the region is (SC)R.
        if (P.dispatch.attribute_mode == 1u) {
            // (D is the measure of zero derivatives, the largest of the
            // components'.)
            Derivatives zero = Derivatives(vec3(0.0), vec3(0.0), vec3(0.0));
            float d = region_measure(centre.xy, zero, zero);
            [[unroll]] for (int c = 1; c < TAU_COMPONENTS; c++) {
                d = max(d, region_measure(vec2(centre[c], centre[TAU_COMPONENTS]), zero, zero));
            }
            store_attributes(v, d, true);
        }
    } else {
        uint i = atomicAdd(u_list_count, 1u);
        u_list[i] = list_entry(v);
        if (i % ATTR_LIST_GROUP == 0u) {
            // Entry i opens group g: the dispatch needs min(g + 1, row)
            // groups per row and g / row + 1 rows.
            uint g = i / ATTR_LIST_GROUP, row = P.dispatch.list_row;
            atomicMax(u_list_groups[0], min(g + 1u, row));
            atomicMax(u_list_groups[1], g / row + 1u);
        }
    }
}
#else
void main() {
    uint group = gl_WorkGroupID.x + gl_NumWorkGroups.x * gl_WorkGroupID.y;
    uint e = group * ATTR_LIST_GROUP + gl_LocalInvocationID.x;
    if (e >= u_list_count) {
        return;
    }
    ivec3 v = list_texel(u_list[e]);
    float vox[125];
    float lo, hi;
    region_voxels(v + ivec3(P.volume.vox_lo), vox, lo, hi);
    // Again, in f32: the first dispatch stored it quantised to the texture.
    TS centre = centre_sample(vox);
#if ATTR_COLOUR == 1
    vec2 c[TAU_COMPONENTS][64];
    float sum;
    region_samples(vox, c, sum);
#else
    vec2 c[64];
    region_samples(vox, c);
#endif
    if (P.dispatch.attribute_mode == 2u) {
        // Timing mode (Table 2): stop after the tau/sigma evaluation, keeping
        // its result alive through a store the caller discards.
#if ATTR_COLOUR == 0
        float sum = 0.0;
        for (int i = 0; i < 64; i++) {
            sum += c[i].x + c[i].y;
        }
#endif
        imageStore(u_d_out, v, vec4(sum));
        return;
    }
    vec3 delta = P.volume.ratio * 0.25;
#if ATTR_COLOUR == 1
    // Each tau component with sigma through the gray analysis (the Haar
    // stages work per component), the largest D, and an RMF of (SC)R only
    // where all are constant. Of the forms tried, this one compiles fastest
    // on llvmpipe (at its first dispatch): about half the time of one
    // analysis of vec4 sub-samples, or of this loop not unrolled (timings in
    // docs/design.md, "Colour and transfer tables").
    float d = 0.0;
    bool scr = true;
    [[unroll]] for (int k = 0; k < TAU_COMPONENTS; k++) {
        vec2 h[56];
        haar_coefficients(c[k], h);
        scr = scr && is_constant(h, P.options.rmf_tolerance);
        Derivatives dt, ds;
        haar_derivatives(h, delta, dt, ds);
        float dk = region_measure(vec2(centre[k], centre.w), dt, ds);
        d = k == 0 ? dk : max(d, dk);
    }
    store_attributes(v, d, scr);
#else
    vec2 h[56];
    haar_coefficients(c, h);
    bool scr = is_constant(h, P.options.rmf_tolerance);
    Derivatives dt, ds;
    haar_derivatives(h, delta, dt, ds);
    store_attributes(v, region_measure(centre, dt, ds), scr);
#endif
}
#endif
