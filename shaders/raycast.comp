#version 450
// variants: VOLUME_BITS=8,16 RAYCAST_METHOD=0,1,3 RAYCAST_RUNS=0,1 CAST_COLOUR=0,1
// variants-skip: RAYCAST_METHOD=0 RAYCAST_RUNS=0
// variants-skip: RAYCAST_METHOD=3 CAST_COLOUR=1
// Constant-step ray casting, one invocation per pixel: R(SC) (RAYCAST_METHOD =
// METHOD_RSC) or (SC)R (METHOD_SCR). The method is a compile-time variant, not
// a run-time choice, because SIMD devices that run both sides of a branch
// (llvmpipe) would otherwise pay one masked iteration of the other method's
// loop per ray (for (SC)R, a whole R(SC) sample). METHOD_SCR_CELLS is (SC)R
// reading the cell-gathered R8 tau/sigma (binding 2; see scr_cells.comp):
// the same interpolation with one texel fetch per cell instead of 16.
// CAST_COLOUR = 1 casts a colour table's three components in one walk
// (their samples are at the same places: they share sigma), u_tau then
// being its RGBA voxel tau red, green, blue and sigma, and writes green
// and blue to u_colour.
// mirrors: cpu::raycast (once per component)
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = RAYCAST_GROUP * RAYCAST_GROUP) in;
#include "params.glsl"
layout(set = 0, binding = 1) uniform utexture3D u_volume_tiles;
// (#if cannot compare with the u32 literals of src/layout.rs: 1 is
// METHOD_SCR, 3 METHOD_SCR_CELLS, checked by the array size below.)
const int method_ids_agree[METHOD_SCR == 1u && METHOD_SCR_CELLS == 3u ? 1 : -1] = int[1](0);
#if RAYCAST_METHOD == 3
#define SCR_CELLS
layout(set = 0, binding = 2) uniform utexture3D u_scr_cells;
#else
layout(set = 0, binding = 2) uniform texture3D u_tau;
layout(set = 0, binding = 3) uniform texture3D u_sigma;
#endif
// (intensity, samples, (SC)R samples, 0) and (transmittance, depth, brick
// entry, 0): see cpu::adaptive::Crossing and brick::Brick. Read as well as
// written: a carried brick (BRICK_CARRY) continues what the bricks in front
// of it left there.
layout(set = 0, binding = 4, rgba32f) uniform image2D u_out;
layout(set = 0, binding = 7, rgba32f) uniform image2D u_aux;
#if CAST_COLOUR == 1
// (green intensity, blue intensity): a colour table's (red is u_out.x).
layout(set = 0, binding = 9, rg32f) uniform image2D u_colour;
#endif
#include "filter.glsl"
#include "transfer.glsl"
#include "composite.glsl"
#include "camera.glsl"
#include "grid.glsl"
#include "clip.glsl"
#include "sample.glsl"
#include "sample_scr.glsl"

// The method's sample in three parts (see sample.glsl): the cell a
// sample reads, loading that cell's data, sampling inside the loaded cell.
#if RAYCAST_METHOD == 3
#define CELL_OF scr_cells_cell
#define LOAD_CELL scr_cells_load
#define SAMPLE_AT sample_scr_cell
#elif RAYCAST_METHOD == 1 && CAST_COLOUR == 1
#define CELL_OF scr_cell
#define LOAD_CELL scr_load_rgb
#define SAMPLE_AT sample_scr_rgb
#elif RAYCAST_METHOD == 1
#define CELL_OF scr_cell
#define LOAD_CELL scr_load
#define SAMPLE_AT sample_scr
#elif CAST_COLOUR == 1
#define CELL_OF rsc_cell
#define LOAD_CELL rsc_load
#define SAMPLE_AT sample_rsc_rgb
#else
#define CELL_OF rsc_cell
#define LOAD_CELL rsc_load
#define SAMPLE_AT sample_rsc
#endif

void main() {
    uvec2 px = invocation_pixel();
    if (px.x >= P.options.width || px.y >= P.options.height) {
        return;
    }
    vec3 o, d;
    pixel_ray(px, o, d);
    vec2 acc = vec2(0.0, 1.0);
    // Green and blue intensity (CAST_COLOUR = 1).
    vec2 acc_gb = vec2(0.0);
    // The subinterval where T crossed 1/2: (start, T before, sigma); start
    // < 0 for none.
    vec3 half_at = vec3(-1.0, 0.0, 0.0);
    // Where a brick's samples begin (0 for a whole render).
    float entry = P.brick.mode != BRICK_NONE ? INF : 0.0;
    // What the bricks in front left: samples, depth (INF: none yet).
    float carried = 0.0, carried_depth = INF;
    // The driver ended the sample loop before the ray did (llvmpipe stops
    // every loop of an invocation after 65535 iterations in all) while what
    // it left could show (cut_shows): the host refuses such an image rather
    // than return it short. aux.w carries it from brick to brick.
    bool cut = false;
    if (P.brick.mode == BRICK_CARRY) {
        vec4 prev = imageLoad(u_out, ivec2(px));
        vec4 aux = imageLoad(u_aux, ivec2(px));
        acc = vec2(prev.x, aux.x);
#if CAST_COLOUR == 1
        acc_gb = imageLoad(u_colour, ivec2(px)).xy;
#endif
        carried = prev.y;
        carried_depth = aux.y;
        entry = aux.z;
        cut = aux.w != 0.0;
    }
    uint n = 0u, i_taken = 0u;
    const bool scr = RAYCAST_METHOD != METHOD_RSC;
    float t0, t1;
    if (clip_chord(o, d, t0, t1)) {
        // Measure from the entry point (as cpu::raycast::march).
        o += d * t0;
        float len = t1 - t0;
        n = chord_subintervals(len, P.options.step);
        float h = len / float(n);
        // Samples i = 0 .. n - 1 in order. RAYCAST_RUNS = 1 takes them in
        // runs that share one cell's data (sample.glsl), reading a cell once
        // per run; RAYCAST_RUNS = 0 reads the cell at every sample, which is
        // cheaper when runs are about one sample long (coarse steps; see
        // gpu::passes::raycast::takes_runs, which uses it for (SC)R only, so the
        // R(SC) variant with RAYCAST_RUNS = 0 is not built).
        // Either way the samples, their arithmetic and their order are the
        // same, and so is the image.
        // Early ray termination as in adaptive.comp: stop once what could
        // still reach the pixel is at most the residual (never, for 0).
        // A brick takes the whole chord's subintervals whose midpoints are
        // in its box (brick::Brick::sample_range): the samples stay where
        // the whole render has them.
        uint k0 = 0u, k1 = n;
        if (P.brick.mode != BRICK_NONE) {
            brick_sample_range(o, d, h, n, k0, k1);
            if (k1 > k0) {
                entry = min(entry, t0 + (float(k0) + 0.5) * h);
            }
        }
        uint i = k0;
        while (i < k1 && !terminates(acc.y)) {
            vec3 p = o + d * ((float(i) + 0.5) * h);
            ivec3 c = CELL_OF(p);
            LOAD_CELL(c);
#if RAYCAST_RUNS
            do {
                CAST_TS ts = SAMPLE_AT(p, c);
                float before = acc.y;
                COMPOSITE(ts, h);
                if (crosses_half(before, acc.y)) {
                    half_at = vec3(t0 + float(i) * h, before, TS_SIGMA(ts));
                }
                i++;
                p = o + d * ((float(i) + 0.5) * h);
            } while (i < k1 && all(equal(CELL_OF(p), c)) && !terminates(acc.y));
#else
            CAST_TS ts = SAMPLE_AT(p, c);
            float before = acc.y;
            COMPOSITE(ts, h);
            if (crosses_half(before, acc.y)) {
                half_at = vec3(t0 + float(i) * h, before, TS_SIGMA(ts));
            }
            i++;
#endif
        }
        i_taken = i - k0;
        // The loop ends at k1 or once the ray terminates; else it was cut.
        cut = cut || (i < k1 && !terminates(acc.y) && cut_shows(acc.y));
    }
    // Samples taken (n, unless the ray terminated early).
    float taken = carried + float(i_taken);
    imageStore(u_out, ivec2(px), vec4(acc.x, taken, scr ? taken : 0.0, 0.0));
#if CAST_COLOUR == 1
    imageStore(u_colour, ivec2(px), vec4(acc_gb, 0.0, 0.0));
#endif
    float depth = half_at.x >= 0.0 ? half_opacity_depth(half_at.x, half_at.y, half_at.z) : carried_depth;
    imageStore(u_aux, ivec2(px), vec4(acc.y, depth, entry, cut ? 1.0 : 0.0));
}
