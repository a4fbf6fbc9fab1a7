#version 450
// variants: VOLUME_BITS=8,16 NONEMPTY_SCR=0,1 CAST_COLOUR=0,1
// The proposed method's ray caster (Sano et al. 4.2), one invocation per pixel.
// CAST_COLOUR = 1 casts a colour table's three components in one walk, as
// raycast.comp does (one attribute byte serves all three: its D(c) is the
// largest component's, so the walk is each component's own).
// mirrors: cpu::adaptive (once per component)
//
// NONEMPTY_SCR = 0 is the variant for attributes in which every region with
// RMF = (SC)R is empty (voxel tau = sigma = 0; the RMF support pass counts
// the others): such regions are skipped by their RMF bit alone and the shader
// has no (SC)R sampling path. The image is the same as NONEMPTY_SCR = 1's; the
// variant exists because SIMD devices that run both sides of a branch with
// lanes masked off (llvmpipe among them) would otherwise pay for 16 texel
// fetches of an (SC)R cell at every run of R(SC) samples.
#extension GL_EXT_samplerless_texture_functions : require
#extension GL_EXT_control_flow_attributes : require
layout(local_size_x = RAYCAST_GROUP * RAYCAST_GROUP) in;
#include "params.glsl"
layout(set = 0, binding = 1) uniform utexture3D u_volume_tiles;
layout(set = 0, binding = 2) uniform texture3D u_tau;
layout(set = 0, binding = 3) uniform texture3D u_sigma;
// (intensity, samples, (SC)R samples, segments); read as well as written:
// a carried brick (BRICK_CARRY) continues what the bricks in front of it
// left there, as in raycast.comp.
layout(set = 0, binding = 4, rgba32f) uniform image2D u_out;
layout(set = 0, binding = 5) uniform utexture3D u_attr;
// The per-pixel mode's error of each pixel (gray levels): (a priori bound,
// a posteriori estimate); the bound is carried from brick to brick as u_out.
layout(set = 0, binding = 6, rg32f) uniform image2D u_error;
// (transmittance, depth, brick entry): see cpu::adaptive::Crossing and
// brick::Brick.
layout(set = 0, binding = 7, rgba32f) uniform image2D u_aux;
// A bricked render in the per-pixel mode: each pixel's quadrature budget
// left and allocation weight (BRICK_WEIGHT sums the weight of the ray's
// segments brick by brick, as weight_ahead does along the whole chord;
// BRICK_CARRY then spends both as the whole render does).
layout(set = 0, binding = 8, rg32f) uniform image2D u_budget;
#if CAST_COLOUR == 1
// (green intensity, blue intensity), as in raycast.comp.
layout(set = 0, binding = 9, rg32f) uniform image2D u_colour;
#endif
#include "filter.glsl"
#include "transfer.glsl"
#include "composite.glsl"
#include "estimate.glsl"
#include "camera.glsl"
#include "grid.glsl"
#include "clip.glsl"
#include "sample.glsl"
#include "sample_scr.glsl"
#include "attributes.glsl"
#include "subdivision.glsl"

// The samples of the variant: one component's (tau, sigma), or a colour
// table's (tau red, green, blue, sigma).
#if CAST_COLOUR == 1
#define RSC_SAMPLE sample_rsc_rgb
#define SCR_LOAD scr_load_rgb
#define SCR_SAMPLE sample_scr_rgb
#define TS_TAU(s) (s).xyz
#define ACC_I vec3(acc.x, acc_gb)
#else
#define RSC_SAMPLE sample_rsc
#define SCR_LOAD scr_load
#define SCR_SAMPLE sample_scr
#define TS_TAU(s) (s).x
#define ACC_I acc.x
#endif

// What the caster is specialised for (gpu::passes::pipelines::CastMode,
// specialisation constants 5-7): the per-pixel mode (else the paper's
// E_b), the a posteriori estimate, and bricks or parts (else the whole
// volume, P.brick.mode being BRICK_NONE). A device that runs both sides of
// a uniform branch with lanes masked off (llvmpipe) would otherwise pay,
// at every sample and region, for the bookkeeping of modes the render is
// not in; specialised, the driver drops that code.
layout(constant_id = 5) const bool CAST_PIXEL = false;
layout(constant_id = 6) const bool CAST_ESTIMATE = false;
layout(constant_id = 7) const bool CAST_BRICKS = false;

// A refined render's second-pass pixels (row-major indices), when
// P.dispatch.pixel_list_len > 0 (gpu::passes::raycast::Coverage::list;
// estimate::refine_list makes them).
layout(set = 0, binding = 10) readonly buffer PixelList {
    uint u_list[];
};

// The per-pixel mode's allocation: the weights
// (subdivision::allocation_weight) of the ray's segments at full
// transmittance, summed in a walk of its regions ahead of the ray caster's
// (the same walk, reading only the attribute bytes). It also returns the
// span of the ray's regions that are not (SC)R: the walk's state (cell,
// crossings, t) at the first, f_t < 0 for none, and the end t_end of the
// last. Where every (SC)R region is empty (no NONEMPTY_SCR), the caster
// walks only that span: the regions before and after it are skipped
// anyway, and its walk from the state found here steps through the same
// cells at the same crossings, so segments and samples are bit for bit
// those of the whole walk (cpu::adaptive::march walks and skips them), for
// a cheap walk in place of the caster's heavier one (what it saves against
// walking the whole chord: docs/performance.md, "The adaptive caster").
// mirrors: cpu::adaptive::weight_ahead  (the span is GPU only)
float weight_ahead(vec3 o, vec3 d, float t1, out ivec3 f_cell, out vec3 f_next, out float f_t, out float t_end) {
    ivec3 dims = ivec3(P.volume.dims);
    ivec3 cell;
    vec3 next;
    [[unroll]] for (int a = 0; a < 3; a++) {
        cell[a] = clamp(int(floor(o[a] + 0.5)), 0, dims[a] - 1);
        next[a] = crossing(o[a], d[a], cell[a]);
    }
    float t = 0.0, sum = 0.0;
    f_cell = cell; f_next = next; f_t = -1.0; t_end = 0.0;
    uint guard = P.volume.dims.x + P.volume.dims.y + P.volume.dims.z + 3u;
    for (uint k = 0u; k < guard && t < t1; k++) {
        float tn = min(min(next.x, next.y), min(next.z, t1));
        uint code = texelFetch(u_attr, voxel_texel(cell), 0).r;
        sum += allocation_weight(tn - t, 1.0, code);
        if (code != ATTR_SCR) {
            if (f_t < 0.0) {
                f_cell = cell; f_next = next; f_t = t;
            }
            t_end = tn;
        }
        if (tn >= t1) {
            break;
        }
        bool outside = step_region(o, d, tn, dims, cell, next);
        t = tn;
        if (outside) {
            break;
        }
    }
    return sum;
}

void main() {
    uvec2 px;
    if (P.dispatch.pixel_list_len > 0u) {
        uint li = P.dispatch.pixel_list_start + gl_GlobalInvocationID.x;
        if (li >= P.dispatch.pixel_list_len) {
            return;
        }
        px = uvec2(u_list[li] % P.options.width, u_list[li] / P.options.width);
    } else {
        px = invocation_pixel();
    }
    if (px.x >= P.options.width || px.y >= P.options.height) {
        return;
    }
    vec3 o, d;
    pixel_ray(px, o, d);
    // BRICK_NONE unless the pipeline is specialised for bricks.
    const uint brick_mode = CAST_BRICKS ? P.brick.mode : BRICK_NONE;
    vec2 acc = vec2(0.0, 1.0);
    // Green and blue intensity (CAST_COLOUR = 1).
    vec2 acc_gb = vec2(0.0);
    uint samples = 0u, scr_samples = 0u, segments = 0u;
    // What the bricks in front left: depth (INF: none yet), where their
    // samples began, and whether the ray stopped early there (its residual
    // is then counted).
    float carried_depth = INF;
    bool terminated = false;
    // The driver ended the walk's loops before the walk did (llvmpipe stops
    // every loop of an invocation after 65535 iterations in all): the host
    // refuses such an image rather than return it short.
    bool cut = false;
    // Where a brick's samples begin (0 for a whole render).
    float part_entry = brick_mode != BRICK_NONE ? INF : 0.0;
    if (brick_mode == BRICK_CARRY) {
        vec4 prev = imageLoad(u_out, ivec2(px));
        vec4 aux = imageLoad(u_aux, ivec2(px));
        acc = vec2(prev.x, aux.x);
#if CAST_COLOUR == 1
        acc_gb = imageLoad(u_colour, ivec2(px)).xy;
#endif
        samples = uint(prev.y);
        scr_samples = uint(prev.z);
        segments = uint(prev.w);
        carried_depth = aux.y;
        part_entry = aux.z;
        // aux.w: 1 terminated, + 2 cut short (a brick in front).
        terminated = aux.w == 1.0 || aux.w == 3.0;
        cut = aux.w >= 2.0;
    }
    const bool pixel_mode = CAST_PIXEL;
    // Per-pixel mode: the budget left (the segments' estimates come out of
    // it, and early termination leaves at most what remains), the
    // allocation weight of the segments left, and the estimated error bound
    // so far (segment_error, (SC)R quantisation, termination).
    float budget = P.options.pixel_error;
    float weight = 0.0;
    float err = 0.0;
    // What the bound and the estimate both count as it is: the
    // termination's residual and the (SC)R quantisation.
    float fixed_err = 0.0;
    // The a posteriori estimate (estimate.glsl), for whole renders.
    // (CastMode sets CAST_ESTIMATE only with CAST_PIXEL and without
    // CAST_BRICKS. An expression of specialisation constants alone, as
    // `CAST_PIXEL && !CAST_BRICKS` or `!pixel_mode`, would be an
    // OpSpecConstantOp, which naga, which checks every variant, does not
    // read: each constant is used directly or beside run-time values.)
    const bool estimating = CAST_ESTIMATE;
    Estimate est = estimate_new();
    // A subinterval's a priori bound per unit T h^3 (D / 24), kept in case
    // its run is too short for the estimate.
    float prior_h3 = 0.0;
    const bool weighing = brick_mode == BRICK_WEIGHT;
    if (pixel_mode && (brick_mode == BRICK_CARRY || weighing)) {
        vec2 bw = imageLoad(u_budget, ivec2(px)).xy;
        budget = bw.x;
        weight = bw.y;
        err = weighing ? 0.0 : imageLoad(u_error, ivec2(px)).x;
    }
    // The transmittance at or below which the ray stops: the host's fixed
    // threshold, or in the per-pixel mode the budget left (at most the cap
    // P.render.pixel_ert_cap; 0: never) over the largest emission, formed again
    // whenever the budget changes (one number for every test, as
    // terminates), as cpu::adaptive::Precision::stop_transmittance forms it.
    const bool on_budget = pixel_mode && P.render.pixel_ert_cap > 0.0;
    float stop_t = on_budget ? ert_transmittance(min(budget, P.render.pixel_ert_cap)) : P.render.ert_transmittance;
    // The subinterval where T crossed 1/2: (start, T before, sigma); start
    // < 0 for none.
    vec3 half_at = vec3(-1.0, 0.0, 0.0);
    ivec3 dims = ivec3(P.volume.dims);
    float t0, t1, entry = 0.0;
    if (clip_chord(o, d, t0, t1)) {
        // Walk from the entry point (as cpu::adaptive::march).
        entry = t0;
        o += d * t0;
        t1 -= t0;
        t0 = 0.0;
        // The span of regions the walk takes (weight_ahead; the whole chord
        // unless the per-pixel mode renders whole).
        ivec3 f_cell; vec3 f_next; float f_t = 0.0, t_end = t1;
        if (pixel_mode && (brick_mode == BRICK_NONE || brick_mode == BRICK_PART)) {
            weight = weight_ahead(o, d, t1, f_cell, f_next, f_t, t_end);
        }
        // mirrors: grid::walk (inlined: GLSL has no closures, so the walk's loop
        // is the ray caster's, and each visit integrates its segment in place)
        vec3 p0 = o + d * t0;
        ivec3 cell;
        vec3 next;
        [[unroll]] for (int a = 0; a < 3; a++) {
            cell[a] = clamp(int(floor(p0[a] + 0.5)), 0, dims[a] - 1);
            next[a] = crossing(o[a], d[a], cell[a]);
        }
        // The walk and the sampling are one flat loop: each pass first steps
        // through as many regions as it takes to reach one with a sample
        // left, then takes that region's next samples that lie in one voxel
        // cell (a run, reading the cell's voxels once; see sample.glsl). On
        // SIMD devices neighbouring rays cross region boundaries at different
        // samples; nested loops (regions outside, subintervals inside) would
        // make every lane wait, in every region, for the lane with the most
        // subintervals there, while a pass waits only for the longest run
        // (a few samples). The samples and their order along each ray are
        // those of the nested form (cpu::adaptive::march), so the image is
        // the same.
        // A brick's walk starts where the ray enters the brick's regions
        // and ends where it leaves them (it cannot come back: the brick is
        // convex). The entry is found with the walk's own crossings: the
        // cell on each axis is the one the whole walk is in just after
        // t_start (entered at or before it, left after it), so the
        // segments that follow are the whole walk's, bit for bit.
        // cpu::adaptive::march instead walks the regions before and after
        // and skips them: the same segments.
        float t_start = t0;
        bool miss = false, entered = false;
        if (brick_mode != BRICK_NONE) {
            float te = t0, tx = t1;
            [[unroll]] for (int a = 0; a < 3; a++) {
                int lo = int(P.brick.lo[a]), hi = int(P.brick.hi[a]);
                if (d[a] > 0.0) {
                    miss = miss || cell[a] >= hi;
                    te = cell[a] < lo ? max(te, crossing(o[a], d[a], lo - 1)) : te;
                    tx = min(tx, crossing(o[a], d[a], hi - 1));
                } else if (d[a] < 0.0) {
                    miss = miss || cell[a] < lo;
                    te = cell[a] >= hi ? max(te, crossing(o[a], d[a], hi)) : te;
                    tx = min(tx, crossing(o[a], d[a], lo));
                } else {
                    miss = miss || cell[a] < lo || cell[a] >= hi;
                }
            }
            miss = miss || !(te < tx);
            if (!miss && te > t0) {
                [[unroll]] for (int a = 0; a < 3; a++) {
                    if (d[a] != 0.0) {
                        int s = d[a] > 0.0 ? 1 : -1;
                        int c = clamp(int(floor(o[a] + d[a] * te + 0.5)), 0, dims[a] - 1);
                        for (int k = 0; k < 4 && crossing(o[a], d[a], c - s) > te; k++) {
                            c -= s;
                        }
                        for (int k = 0; k < 4 && crossing(o[a], d[a], c) <= te; k++) {
                            c += s;
                        }
                        cell[a] = c;
                        next[a] = crossing(o[a], d[a], c);
                    }
                }
                t_start = te;
            }
        }
#if !NONEMPTY_SCR
        // Start at the span's first region (none: nothing to sample) and
        // end with its last.
        if (pixel_mode && brick_mode == BRICK_NONE) {
            if (f_t < 0.0) {
                // As the whole walk: a ray whose termination test holds at
                // entry stops there and counts its residual.
                if (acc.y <= stop_t) {
                    fixed_err += acc.y * P.transfer.shade_max;
                    terminated = true;
                }
                miss = true;
            } else {
                cell = f_cell; next = f_next; t_start = f_t; t1 = t_end;
            }
        }
#endif
        float t = t_start, tn = t_start, h = 0.0;
        uint n = 0u, i = 0u;
        // A ray that stopped early in a brick in front has counted its
        // residual there: nothing is left to do (or to count again).
        bool is_scr = false, first = true, done = miss || terminated;
        // Guard: a ray crosses at most nx + ny + nz regions (protects against NaN).
        uint guard = P.volume.dims.x + P.volume.dims.y + P.volume.dims.z + 3u;
        uint visits = 0u;
        while (!done) {
            while (i >= n) {
                // Early ray termination: what could still reach the pixel
                // is at most T times the largest emission (never, for a
                // residual of 0, while T > 0).
                if (acc.y <= stop_t) {
                    fixed_err += acc.y * P.transfer.shade_max;
                    terminated = true;
                    done = true;
                    break;
                }
                if (!first) {
                    // Leave the finished region: mirrors the step of grid::walk.
                    if (tn >= t1 || visits >= guard) {
                        done = true;
                        break;
                    }
                    bool outside = step_region(o, d, tn, dims, cell, next);
                    t = tn;
                    // A brick's walk ends where it leaves the brick.
                    if (outside || !(t < t1) || (entered && !brick_contains_cell(cell))) {
                        done = true;
                        break;
                    }
                }
                first = false;
                tn = min(min(next.x, next.y), min(next.z, t1));
                // mirrors: cpu::adaptive::march (its visit closure)
                uint code = texelFetch(u_attr, voxel_texel(cell), 0).r;
#if !NONEMPTY_SCR
                // A run of (SC)R regions, all empty here (no NONEMPTY_SCR),
                // is stepped through in this loop with the walk's own
                // arithmetic only: visited one by one below, each would pay
                // the allocation and subdivision arithmetic, which llvmpipe
                // executes, masked, at every visit. Their segments would be
                // skipped (no samples, no error, no weight), and T cannot
                // change between them, so the termination test above holds
                // for all of them: the walk is the same. A brick's walk
                // skips such runs once it has entered the brick (its first
                // region is visited below, which sets part_entry as
                // cpu::adaptive::march does) and ends a run where it
                // leaves the brick.
                if (brick_mode == BRICK_NONE || entered) {
                    if (code == ATTR_SCR) {
                        // The estimate's quadratics do not reach across a gap.
                        estimate_end_run(est);
                    }
                    while (code == ATTR_SCR) {
                        visits += 1u;
                        if (tn >= t1 || visits >= guard) {
                            done = true;
                            break;
                        }
                        bool out_skip = step_region(o, d, tn, dims, cell, next);
                        t = tn;
                        if (out_skip || !(t < t1) || (entered && !brick_contains_cell(cell))) {
                            done = true;
                            break;
                        }
                        tn = min(min(next.x, next.y), min(next.z, t1));
                        code = texelFetch(u_attr, voxel_texel(cell), 0).r;
                    }
                    if (done) {
                        break;
                    }
                }
#endif
                is_scr = code == ATTR_SCR;
                // An (SC)R region whose own voxel tau and sigma are 0 has, by
                // the RMF support condition, only zeros around it: every
                // sample would be exactly (0, 0), which composites to
                // nothing. Skip it.
#if NONEMPTY_SCR && CAST_COLOUR == 1
                bool skip = is_scr && texelFetch(u_tau, voxel_texel(cell), 0) == vec4(0.0);
#elif NONEMPTY_SCR
                bool skip = is_scr && texelFetch(u_tau, voxel_texel(cell), 0).r == 0.0 &&
                    texelFetch(u_sigma, voxel_texel(cell), 0).r == 0.0;
#else
                bool skip = is_scr;
#endif
                // Another brick's region (brick::Brick) is neither
                // integrated nor counted.
                bool mine = brick_mode == BRICK_NONE || brick_contains_cell(cell);
                skip = skip || !mine;
                if (mine && brick_mode != BRICK_NONE) {
                    part_entry = min(part_entry, entry + t);
                    entered = true;
                }
                float ts = tn - t;
                if (weighing) {
                    // The first sweep of a bricked per-pixel render: this
                    // brick's share of weight_ahead, in the ray's order.
                    weight += mine ? allocation_weight(ts, 1.0, code) : 0.0;
                    n = 0u;
                } else if (skip) {
                    n = 0u;
                } else if (pixel_mode && is_scr) {
                    // Constant: one subinterval integrates it exactly, up to
                    // the tau/sigma texture quantisation.
                    n = ts > 0.0 ? 1u : 0u;
                    fixed_err += acc.y * ts * P.render.scr_quantum;
                } else if (pixel_mode) {
                    // This segment's share of the budget left: its weight at
                    // the actual transmittance over the weight left (at
                    // full transmittance), at most all of it.
                    float w = allocation_weight(ts, acc.y, code);
                    float c = allocation_scale(budget, weight, w);
                    n = pixel_subintervals(ts, acc.y, code, c);
                    float est = segment_error(ts, n, acc.y, decode_d(code));
                    budget -= est;
                    stop_t = on_budget ? ert_transmittance(min(budget, P.render.pixel_ert_cap)) : stop_t;
                    err += est;
                } else {
                    // The paper's Eq. 12 at the RRL of the render's E_b and bits.
                    n = subintervals(ts, rrl_of(code));
                }
                if (pixel_mode && mine && !weighing) {
                    // The walk ahead's weight of this segment leaves the
                    // weight left.
                    weight -= allocation_weight(ts, 1.0, code);
                }
                h = ts / float(max(n, 1u));
                prior_h3 = is_scr ? 0.0 : h * h * h * decode_d(code) / 24.0;
                if (skip) {
                    // The estimate's quadratics do not reach across a gap.
                    estimate_end_run(est);
                }
                i = 0u;
                visits += 1u;
                // Segments sampled (skipped ones, outside the brick or empty, are not).
                segments += skip ? 0u : 1u;
            }
            if (done) {
                break;
            }
            // The region's next samples that fall in one voxel cell, as one
            // run sharing the cell's voxels (sample.glsl); (SC)R reads the
            // same cell (scr_cell and rsc_cell agree).
            vec3 p = o + d * (t + (float(i) + 0.5) * h);
            ivec3 c = rsc_cell(p);
            rsc_load(c);
#if NONEMPTY_SCR
            SCR_LOAD(c);
#endif
            do {
#if NONEMPTY_SCR
                CAST_TS s = is_scr ? SCR_SAMPLE(p, c) : RSC_SAMPLE(p, c);
#else
                CAST_TS s = RSC_SAMPLE(p, c);
#endif
                float before = acc.y;
                float w = COMPOSITE(s, h);
                if (estimating) {
                    estimate_push(est, Taken(t + (float(i) + 0.5) * h, h, TS_TAU(s), TS_SIGMA(s), w, before, ACC_I,
                                             before * prior_h3));
                }
                if (crosses_half(before, acc.y)) {
                    half_at = vec3(entry + t + float(i) * h, before, TS_SIGMA(s));
                }
                i += 1u;
                samples += 1u;
                scr_samples += is_scr ? 1u : 0u;
                p = o + d * (t + (float(i) + 0.5) * h);
                if (acc.y <= stop_t) {
                    // Terminated inside the segment: the check above ends the ray.
                    i = n;
                }
            } while (i < n && all(equal(rsc_cell(p), c)));
        }
        // Every way out of the walk sets done.
        cut = cut || (!done && cut_shows(acc.y));
    }
    if (pixel_mode && brick_mode != BRICK_NONE) {
        imageStore(u_budget, ivec2(px), vec4(budget, weight, 0.0, 0.0));
    }
    if (weighing) {
        return;
    }
    imageStore(u_out, ivec2(px), vec4(acc.x, float(samples), float(scr_samples), float(segments)));
#if CAST_COLOUR == 1
    imageStore(u_colour, ivec2(px), vec4(acc_gb, 0.0, 0.0));
#endif
    // The estimate, or the bound where that is lower (cpu::adaptive::march).
    estimate_end_run(est);
    float estimate = min(estimate_signed(est, ACC_I) + est.unseen + fixed_err, err + fixed_err);
    imageStore(u_error, ivec2(px), vec4(err + fixed_err, estimating ? estimate : 0.0, 0.0, 0.0));
    float depth = half_at.x >= 0.0 ? half_opacity_depth(half_at.x, half_at.y, half_at.z) : carried_depth;
    imageStore(u_aux, ivec2(px), vec4(acc.y, depth, part_entry, (terminated ? 1.0 : 0.0) + (cut ? 2.0 : 0.0)));
}
