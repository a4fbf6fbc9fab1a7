// Classification and shading.

// How many iso surfaces (1..MAX_ISO) and lights (0..MAX_LIGHTS) the transfer
// function has: specialization constants, set per pipeline by
// gpu::passes::pipelines from the same Transfer that fills P.transfer.iso / P.shading.lights
// (P.transfer.iso_count and P.shading.light_count hold the same numbers). With constant trip
// counts the loops below unroll and index the parameter block with
// constants; as loops with a run-time bound they cost llvmpipe more than the
// shading itself (docs/performance.md).
layout(constant_id = 0) const uint ISO_COUNT = 1u;
layout(constant_id = 1) const uint LIGHT_COUNT = 1u;
// A transfer table classifies instead of iso surfaces when OPACITY_POINTS
// > 0 (transfer::Table): its point counts, from the same Transfer.
layout(constant_id = 2) const uint OPACITY_POINTS = 0u;
layout(constant_id = 3) const uint GRADIENT_POINTS = 0u;
layout(constant_id = 4) const uint COLOUR_POINTS = 0u;

// Whether a table classifies. (Expressions of specialisation constants
// alone become OpSpecConstantOp, which naga's reflection does not read:
// a comparison in a function of a value loaded at run time does not;
// drivers fold it after specialisation all the same.)
bool table_mode() {
    uint n = OPACITY_POINTS;
    return n > 0u;
}

// mirrors: transfer::levoy_opacity
float levoy_opacity(float f, float grad_len, vec4 iso) {
    if (grad_len == 0.0) {
        return f == iso.x ? iso.y : 0.0;
    }
    float d = abs(iso.x - f) / (iso.z * grad_len);
    return d <= 1.0 ? iso.y * (1.0 - d) : 0.0;
}

// mirrors: transfer::classify
float classify(float f, float grad_len) {
    float clear = 1.0;
    [[unroll]] for (uint n = 0u; n < ISO_COUNT; n++) {
        clear *= 1.0 - levoy_opacity(f, grad_len, P.transfer.iso[n]);
    }
    return 1.0 - clear;
}

// The table's functions at x: before the first point its value, after the
// last the last's, where two points share an x the later one from it on.
// The segment k is the last point at or before x (0 before the second),
// found by a bisection of fixed steps 32, 16, .., 1 (the points are
// sorted; MAX_TABLE_POINTS is 64), written out and branch-free: llvmpipe stops every loop of an
// invocation after 65535 iterations in all (gallivm's loop limiter), so
// a loop per sample here left long rays short, and a scan unrolled over
// 64 colour points took the attribute pass 14 s to compile.
#define TABLE_STEP(N, POINT, x, k, s) k = (k + s < N && x >= POINT(k + s < N ? k + s : k).x) ? k + s : k;
// The segment k of a table function of N points POINT(i) = (x, ...) at
// x: the last point at or before x (0 before the second).
#define TABLE_SEGMENT(N, POINT, x, k)                                   \
    uint k = 0u;                                                        \
    TABLE_STEP(N, POINT, x, k, 32u)                                     \
    TABLE_STEP(N, POINT, x, k, 16u)                                     \
    TABLE_STEP(N, POINT, x, k, 8u)                                      \
    TABLE_STEP(N, POINT, x, k, 4u)                                      \
    TABLE_STEP(N, POINT, x, k, 2u)                                      \
    TABLE_STEP(N, POINT, x, k, 1u)
// The body of a table function of N points POINT(i) = (x, y): the segment,
// then the value (transfer::piecewise).
#define TABLE_PIECEWISE(N, POINT, x)                                    \
    TABLE_SEGMENT(N, POINT, x, k)                                       \
    if (x <= POINT(0u).x) {                                             \
        return POINT(0u).y;                                             \
    }                                                                   \
    if (k + 1u >= N) {                                                  \
        return POINT(k).y;                                              \
    }                                                                   \
    return table_lerp(POINT(k), POINT(k + 1u), x);

#define OPACITY_POINT(i) P.transfer.table_og[i].xy
#define GRADIENT_POINT(i) P.transfer.table_og[i].zw
// P.transfer.table_colour[i] is (value, red, green, blue).
#define COLOUR_RGB_POINT(i) P.transfer.table_colour[i]

// Linear between points a and b at x (the later point where they share x).
float table_lerp(vec2 a, vec2 b, float x) {
    float w = b.x - a.x;
    return a.y + (b.y - a.y) * (w > 0.0 ? (x - a.x) / w : 1.0);
}

// mirrors: transfer::piecewise (the scalar opacity: P.transfer.table_og[i].xy)
float table_opacity(float x) {
    TABLE_PIECEWISE(OPACITY_POINTS, OPACITY_POINT, x)
}

// mirrors: transfer::piecewise (the gradient opacity: P.transfer.table_og[i].zw; 1 with no points)
float table_gradient(float x) {
    uint points = GRADIENT_POINTS;
    if (points == 0u) {
        return 1.0;
    }
    TABLE_PIECEWISE(GRADIENT_POINTS, GRADIENT_POINT, x)
}

// A colour table's colour at x, its three components found on one segment,
// each with table_lerp's arithmetic (1 without colour points).
// mirrors: transfer::Table::colour (components 0, 1, 2)
vec3 table_rgb(float x) {
    uint points = COLOUR_POINTS;
    if (points == 0u) {
        return vec3(1.0);
    }
    TABLE_SEGMENT(COLOUR_POINTS, COLOUR_RGB_POINT, x, k)
    if (x <= P.transfer.table_colour[0].x) {
        return P.transfer.table_colour[0].yzw;
    }
    if (k + 1u >= COLOUR_POINTS) {
        return P.transfer.table_colour[k].yzw;
    }
    vec4 a = P.transfer.table_colour[k], b = P.transfer.table_colour[k + 1u];
    float w = b.x - a.x;
    return a.yzw + (b.yzw - a.yzw) * (w > 0.0 ? (x - a.x) / w : 1.0);
}

// mirrors: transfer::Table::sigma (table_sigma)
float table_sigma(float f, float grad_len) {
    float alpha = clamp(table_opacity(f) * table_gradient(grad_len), 0.0, TABLE_MAX_ALPHA);
    return -log(1.0 - alpha) * P.transfer.table_density;
}

// mirrors: transfer::sigma_of
float sigma_of(float f, float grad_len) {
    return table_mode() ? table_sigma(f, grad_len) : classify(f, grad_len);
}

// mirrors: transfer::phong
float phong(vec3 grad) {
    float len = length(grad);
    float i = P.shading.ambient;
    if (len > 0.0) {
        vec3 n = grad / len;
        [[unroll]] for (uint l = 0u; l < LIGHT_COUNT; l++) {
            vec3 dir = P.shading.lights[l].xyz;
            vec3 h = P.shading.halfway[l].xyz; // transfer::half_vector, computed on the host
            float diff = abs(dot(n, dir));
            float spec = pow(abs(dot(n, h)), P.shading.shininess);
            i += P.shading.lights[l].w * (P.shading.diffuse * diff + P.shading.specular * spec);
        }
    }
    return 255.0 * i;
}

// mirrors: transfer::tau_sigma  (returns (tau, sigma))
vec2 tau_sigma(float f, vec3 grad) {
    float sigma = sigma_of(f, length(grad));
    if (sigma == 0.0) {
        return vec2(0.0);
    }
    if (table_mode()) {
        // A gray table's (Table::colour is 1 without colour points; a
        // colour table's casters take tau_sigma_rgb).
        float shade = P.transfer.table_shade != 0u ? phong(grad) : 255.0;
        return vec2(shade * sigma, sigma);
    }
    return vec2(phong(grad) * sigma, sigma);
}

// tau_sigma of a colour table's three components: (tau red, green, blue,
// sigma), each tau what the CPU reference's tau_sigma gives for that
// component (Transfer::channel).
// mirrors: transfer::tau_sigma (components 0, 1, 2)
vec4 tau_sigma_rgb(float f, vec3 grad) {
    float sigma = sigma_of(f, length(grad));
    if (sigma == 0.0) {
        return vec4(0.0);
    }
    float shade = P.transfer.table_shade != 0u ? phong(grad) : 255.0;
    return vec4(shade * table_rgb(f) * sigma, sigma);
}
