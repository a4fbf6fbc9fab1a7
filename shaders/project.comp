#version 450
// variants: VOLUME_BITS=8,16 PROJECT_METHOD=0,1 PROJECT_PIXEL=0,1
// variants-skip: PROJECT_METHOD=1 PROJECT_PIXEL=1
// Value projections at a constant step, one invocation per pixel: the
// largest, smallest or mean value along the ray (MIP, or the constants
// PROJECT_MINIP, PROJECT_AVERAGE, 8 and 9; blend.glsl).
// PROJECT_METHOD = METHOD_RSC reconstructs the value with Catmull-Rom,
// METHOD_SCR interpolates the voxel values trilinearly; neither classifies
// nor shades. The samples are raycast.comp's (the chord's subintervals'
// midpoints; in a brick, those in its slab) without early termination.
// PROJECT_PIXEL = 1 is the adaptive method's projection under the pixel
// budget P.options.pixel_error (R(SC) values; cpu::project::march_pixel):
// a region walk reading each block's and region's value bounds (u_blocks,
// u_bounds: the extrema::RegionBounds texels) and writing each pixel's error bound
// (u_error.x); whole renders only.
// Outputs as raycast.comp's: u_out = (gray level, samples, (SC)R samples,
// 0), u_aux = (1 - hit, ray parameter of the extreme sample, brick entry,
// cut); a carried brick (BRICK_CARRY) continues what they hold.
// mirrors: cpu::project::march
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = RAYCAST_GROUP * RAYCAST_GROUP) in;
layout(constant_id = 8) const bool PROJECT_MINIP = false;
layout(constant_id = 9) const bool PROJECT_AVERAGE = false;
#include "params.glsl"
layout(set = 0, binding = 1) uniform utexture3D u_volume_tiles;
layout(set = 0, binding = 4, rgba32f) uniform image2D u_out;
layout(set = 0, binding = 7, rgba32f) uniform image2D u_aux;
#if PROJECT_PIXEL == 1
// (hi, lo, m2, 0) of each voxel region, and the largest hi, smallest lo
// and largest m2 of each block of PROJECT_BLOCK^3 regions.
layout(set = 0, binding = 5) uniform texture3D u_bounds;
layout(set = 0, binding = 2) uniform texture3D u_blocks;
layout(set = 0, binding = 6, rg32f) uniform image2D u_error;
#endif
#include "filter.glsl"
#include "camera.glsl"
#include "grid.glsl"
#include "clip.glsl"
#include "blend.glsl"

// The 4^3 voxels around the run's cell (load_neighbourhood), loaded once
// per run of samples in one cell as raycast.comp does.
float g_vox[64];

// mirrors: cpu::project::value_rsc (p in cell c, whose neighbourhood g_vox holds)
float value_rsc(vec3 p, ivec3 c) {
    float f;
    vec3 g;
    reconstruct_from(g_vox, p - vec3(c), f, g);
    return f;
}

// mirrors: cpu::project::value_scr (from the cell's 2^3 voxels, the centre of g_vox,
// weighted and summed as filter::trilinear)
float value_scr(vec3 p, ivec3 c) {
    vec3 t = p - vec3(c);
    vec2 wx = vec2(1.0 - t.x, t.x), wy = vec2(1.0 - t.y, t.y), wz = vec2(1.0 - t.z, t.z);
    float acc = 0.0;
    [[unroll]] for (int k = 0; k < 2; k++) {
        [[unroll]] for (int j = 0; j < 2; j++) {
            [[unroll]] for (int i = 0; i < 2; i++) {
                acc += wx[i] * wy[j] * wz[k] * g_vox[(1 + i) + 4 * ((1 + j) + 4 * (1 + k))];
            }
        }
    }
    return acc;
}

#if PROJECT_METHOD == 1
#define VALUE_AT value_scr
#else
#define VALUE_AT value_rsc
#endif

#if PROJECT_PIXEL == 1
// The cell whose neighbourhood g_vox holds.
ivec3 g_loaded = ivec3(-1 << 30);

// The value (Catmull-Rom) at p, loading p's cell's neighbourhood unless
// it is the one loaded.
float value_at(vec3 p) {
    ivec3 c = ivec3(floor(p));
    if (any(notEqual(c, g_loaded))) {
        load_neighbourhood(c, g_vox);
        g_loaded = c;
    }
    return value_rsc(p, c);
}

// How far a region's bounds b could lie beyond the value so far acc.x,
// gray levels (<= 0: nowhere): hi above a MIP's, lo below a MinIP's.
float beyond(vec3 acc, vec4 b, float scale) {
    return PROJECT_MINIP ? acc.x - b.y * scale : b.x * scale - acc.x;
}

// The region walk's start (grid::walk's): the cell holding the entry
// point o and its crossings.
void walk_start(vec3 o, vec3 d, ivec3 dims, out ivec3 cell, out vec3 next) {
    [[unroll]] for (int a = 0; a < 3; a++) {
        cell[a] = clamp(int(floor(o[a] + 0.5)), 0, dims[a] - 1);
        next[a] = crossing(o[a], d[a], cell[a]);
    }
}

// mirrors: cpu::project::march_pixel (the chord measured from its entry
// point o, of length len; returns the pixel's error bound; `taken` counts
// the samples, `segments` the regions sampled; `cut`: the driver ended the
// walk's loop before the walk ended, raycast.comp's cut)
float march_pixel(vec3 o, vec3 d, float t0, float len, float scale, inout vec3 acc, inout uint taken, inout uint segments, out bool cut) {
    ivec3 dims = ivec3(P.volume.dims);
    uint guard = P.volume.dims.x + P.volume.dims.y + P.volume.dims.z + 3u;
    float e_gray = P.options.pixel_error;
    float e_raw = e_gray / scale;
    float k = error_constant();
    float err = 0.0;
    ivec3 cell;
    vec3 next;
    cut = false;
    // (Not `!PROJECT_AVERAGE`: an expression of specialisation constants
    // alone is an OpSpecConstantOp, which naga does not read.)
    bool extremum = true;
    if (PROJECT_AVERAGE) {
        extremum = false;
    }
    if (extremum) {
        project_sample(acc, value_at(o) * scale, 0.0, t0);
        project_sample(acc, value_at(o + d * len) * scale, 0.0, t0 + len);
        taken += 2u;
    }
    // The walk: every region the value so far does not settle, at the
    // budget's subintervals. One flat loop, as adaptive.comp's: each
    // pass steps through the regions up to one with a sample left, then
    // takes that region's next samples that lie in one voxel cell (a
    // run, reading the cell once). Lanes in lock-step then wait for the
    // longest run of a pass, not for the region with the most samples.
    // The samples and their order are the nested walk's
    // (cpu::project::march_pixel).
    walk_start(o, d, dims, cell, next);
    float t = 0.0, tn = 0.0, h = 0.0;
    ivec3 checked = ivec3(-1);
    float checked_value = 0.0;
    uint n = 0u, i = 0u;
    bool started = false, done = false;
    uint passes = guard * (MAX_SEGMENT_SUBINTERVALS + 1u);
    for (uint it = 0u; it < passes && !done; it++) {
        if (i >= n) {
            // The next region with samples to take.
            n = 0u;
            i = 0u;
            for (uint r = 0u; r < guard; r++) {
                if (started) {
                    if (tn >= len || step_region(o, d, tn, dims, cell, next)) {
                        done = true;
                        break;
                    }
                    t = tn;
                }
                started = true;
                // A block the value so far settles is left whole (its
                // regions would all be passed over); a block is checked on
                // entry and again once a sample has moved the value.
                // (Flags, not `continue`: with a `continue` here llvmpipe
                // (Mesa 22.3) took other samples than the CPU on some rays;
                // docs/performance.md, "Projections".)
                ivec3 blk = cell / int(PROJECT_BLOCK);
                bool left = false;
                if (extremum && (any(notEqual(blk, checked)) || acc.x != checked_value)) {
                    checked = blk;
                    checked_value = acc.x;
                    float over_block = beyond(acc, texelFetch(u_blocks, blk, 0), scale);
                    if (over_block <= e_gray) {
                        err = max(err, over_block);
                        left = true;
                        done = leave_block(o, d, int(PROJECT_BLOCK), len, dims, cell, next, t);
                    }
                }
                if (done) {
                    break;
                }
                if (left) {
                    // The walk is in its next region, not yet read.
                    started = false;
                } else {
                    tn = min(min(next.x, next.y), min(next.z, len));
                    vec4 b = texelFetch(u_bounds, cell, 0);
                    float over = beyond(acc, b, scale);
                    bool settled = extremum && over <= e_gray;
                    if (tn > t && settled) {
                        err = max(err, over);
                    } else if (tn > t) {
                        n = projection_subintervals(tn - t, b.z, e_raw, k);
                        h = (tn - t) / float(n);
                        taken += n;
                        segments++;
                        float e = scale * b.z * h * h / k;
                        if (PROJECT_AVERAGE) {
                            err += e * (tn - t) / len;
                        } else {
                            err = max(err, e);
                        }
                        break;
                    }
                }
            }
            if (done || n == 0u) {
                done = true;
                continue;
            }
        }
        // A run: the region's next samples in one voxel cell.
        float m = t + (float(i) + 0.5) * h;
        vec3 p = o + d * m;
        ivec3 c = ivec3(floor(p));
        load_neighbourhood(c, g_vox);
        g_loaded = c;
        do {
            project_sample(acc, value_rsc(p, c) * scale, h / len, t0 + m);
            i++;
            m = t + (float(i) + 0.5) * h;
            p = o + d * m;
        } while (i < n && all(equal(ivec3(floor(p)), c)));
    }
    cut = cut || !done;
    return err;
}
#endif

void main() {
    uvec2 px = invocation_pixel();
    if (px.x >= P.options.width || px.y >= P.options.height) {
        return;
    }
    vec3 o, d;
    pixel_ray(px, o, d);
    vec3 acc = vec3(0.0);
    // Where a brick's samples begin (0 for a whole render).
    float entry = P.brick.mode != BRICK_NONE ? INF : 0.0;
    float carried = 0.0;
    // The driver ended the sample loop before the ray did (raycast.comp):
    // a projection's every sample can change it, so the host refuses it.
    bool cut = false;
    if (P.brick.mode == BRICK_CARRY) {
        vec4 prev = imageLoad(u_out, ivec2(px));
        vec4 aux = imageLoad(u_aux, ivec2(px));
        acc = vec3(prev.x, 1.0 - aux.x, aux.y);
        carried = prev.y;
        entry = aux.z;
        cut = aux.w != 0.0;
    }
    uint taken = 0u;
    // The pixel budget's error bound and regions sampled (PROJECT_PIXEL).
    float err = 0.0;
    uint segments = 0u;
    float t0, t1;
    if (clip_chord(o, d, t0, t1)) {
        // Measure from the entry point (as cpu::project::march).
        o += d * t0;
        float len = t1 - t0;
        uint n = chord_subintervals(len, P.options.step);
        float h = len / float(n);
        float inv_n = 1.0 / float(n);
        uint k0 = 0u, k1 = n;
        if (P.brick.mode != BRICK_NONE) {
            brick_sample_range(o, d, h, n, k0, k1);
            if (k1 > k0) {
                entry = min(entry, t0 + (float(k0) + 0.5) * h);
            }
        }
        float scale = gray_scale();
#if PROJECT_PIXEL == 1
        bool walk_cut;
        err = march_pixel(o, d, t0, len, scale, acc, taken, segments, walk_cut);
        cut = cut || walk_cut;
        k1 = k0;
#endif
        uint i = k0;
        while (i < k1) {
            float m = (float(i) + 0.5) * h;
            vec3 p = o + d * m;
            ivec3 c = ivec3(floor(p));
            load_neighbourhood(c, g_vox);
            do {
                project_sample(acc, VALUE_AT(p, c) * scale, inv_n, t0 + m);
                i++;
                m = (float(i) + 0.5) * h;
                p = o + d * m;
            } while (i < k1 && all(equal(ivec3(floor(p)), c)));
        }
        taken += i - k0;
        cut = cut || i < k1;
    }
    float all_taken = carried + float(taken);
    bool hit = acc.y > 0.0;
    imageStore(u_out, ivec2(px), vec4(hit ? acc.x : 0.0, all_taken, PROJECT_METHOD == 1 ? all_taken : 0.0, float(segments)));
#if PROJECT_PIXEL == 1
    imageStore(u_error, ivec2(px), vec4(err, 0.0, 0.0, 0.0));
#endif
    // (A specialisation constant beside run-time values only: an expression of
    // constants alone would be an OpSpecConstantOp, which naga does not read.)
    float depth = hit ? (PROJECT_AVERAGE ? INF : acc.z) : INF;
    imageStore(u_aux, ivec2(px), vec4(hit ? 0.0 : 1.0, depth, entry, cut ? 1.0 : 0.0));
}
