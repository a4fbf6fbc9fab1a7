// How many subintervals a voxel segment takes, from its region's attribute
// byte and the render's precision (the paper's RRL and Eq. 12, the per-pixel
// allocation). Needs attributes.glsl (decode_d) and params.glsl.

// mirrors: subdivision::subintervals  (Eq. 12)
uint subintervals(float t_s, uint rrl) {
    if (t_s <= 0.0) {
        return 0u;
    }
    float x = sqrt(t_s * t_s * t_s * ldexp(1.0, int(rrl)));
    float n = ceil(x - SUBINTERVAL_SLACK);
    // The outer min keeps the cap even if n were NaN (float-to-uint of NaN
    // is undefined), so no segment can loop for billions of samples.
    return min(uint(clamp(n, 1.0, float(MAX_SEGMENT_SUBINTERVALS))), MAX_SEGMENT_SUBINTERVALS);
}

// mirrors: subdivision::allocation_weight
float allocation_weight(float t_s, float t, uint code) {
    if (code == ATTR_SCR || t_s <= 0.0) {
        return 0.0;
    }
    return t_s * pow(t * decode_d(code), 1.0 / 3.0);
}

// mirrors: subdivision::allocation_scale  (3e38, grid.glsl's INF, for no weight left)
float allocation_scale(float budget, float weight, float own) {
    float w = max(weight, own);
    if (w <= 0.0) {
        return 3.0e38;
    }
    return sqrt(24.0 * max(budget, 0.0) / w);
}

// mirrors: subdivision::pixel_subintervals
uint pixel_subintervals(float t_s, float t, uint code, float c) {
    if (t_s <= 0.0) {
        return 0u;
    }
    if (code == ATTR_D_SATURATED || !(c > 0.0)) {
        return MAX_SEGMENT_SUBINTERVALS;
    }
    float n = ceil(t_s * pow(t * decode_d(code), 1.0 / 3.0) / c);
    // The outer min keeps the cap for NaN, as in subintervals.
    return min(uint(clamp(n, 1.0, float(MAX_SEGMENT_SUBINTERVALS))), MAX_SEGMENT_SUBINTERVALS);
}

// mirrors: subdivision::segment_error
float segment_error(float t_s, uint n, float t, float d) {
    if (n == 0u) {
        return 0.0;
    }
    float h = t_s / float(n);
    return t * t_s * h * h * d / 24.0;
}

// The RRL of attribute byte `code` for the render's E_b and bits: the
// host-made table (subdivision::rrl_table), four bytes per word.
// mirrors: cpu::adaptive::Precision::rrl_of
uint rrl_of(uint code) {
    uvec4 w = P.render.rrl_table[code >> 4u];
    uint word = w[(code >> 2u) & 3u];
    return (word >> ((code & 3u) * 8u)) & 255u;
}
