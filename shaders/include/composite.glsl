// The one compositing formula. acc = (intensity, transmittance).

// The weight (1 - e^(-sigma h)) / sigma of a subinterval's emission, and
// its transmittance e^(-sigma h) in `e`.
// mirrors: composite::composite_subinterval (its weight)
float subinterval_weight(float sigma, float h, out float e) {
    float x = sigma * h;
    e = exp(-x);
    if (x < SERIES_THRESHOLD) {
        // (1 - e^-x) / x = 1 - x/2 + x^2/6 - x^3/24 + x^4/120 - ...  (f32 has no expm1)
        return h * (1.0 - x * (1.0 / 2.0 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (1.0 / 120.0)))));
    }
    return (1.0 - e) / sigma;
}

// Returns the weight (the estimate's Taken.w reuses it).
// mirrors: composite::composite_subinterval
float composite_subinterval(inout vec2 acc, float tau, float sigma, float h) {
    float e;
    float weight = subinterval_weight(sigma, h, e);
    acc.x += acc.y * tau * weight;
    acc.y *= e;
    return weight;
}

// composite_subinterval of a colour table's three components at once
// (acc: red intensity and transmittance; gb: green and blue intensity):
// per component composite_subinterval's arithmetic, with one weight and
// transmittance for the three (they share sigma).
// mirrors: composite::composite_subinterval (per component)
float composite_subinterval_rgb(inout vec2 acc, inout vec2 gb, vec3 tau, float sigma, float h) {
    float e;
    float weight = subinterval_weight(sigma, h, e);
    acc.x += acc.y * tau.x * weight;
    gb += acc.y * tau.yz * weight;
    acc.y *= e;
    return weight;
}

// The casters' sample type and compositing: (tau, sigma), or with
// CAST_COLOUR = 1 a colour table's (tau red, green, blue, sigma) composited
// into acc and acc_gb.
#ifndef CAST_COLOUR
#define CAST_COLOUR 0
#endif
#if CAST_COLOUR == 1
#define CAST_TS vec4
#define TS_SIGMA(s) (s).w
#define COMPOSITE(s, h) composite_subinterval_rgb(acc, acc_gb, (s).xyz, (s).w, h)
#else
#define CAST_TS vec2
#define TS_SIGMA(s) (s).y
#define COMPOSITE(s, h) composite_subinterval(acc, (s).x, (s).y, h)
#endif

// mirrors: composite::crosses_half
bool crosses_half(float before, float after) {
    return before > 0.5 && after <= 0.5;
}

// mirrors: composite::half_opacity_depth
float half_opacity_depth(float t_a, float t_before, float sigma) {
    return t_a + log(2.0 * t_before) / sigma;
}

// mirrors: composite::ert_transmittance (for a residual in gray levels;
// 3e38 is the shaders' infinity)
float ert_transmittance(float residual) {
    return residual <= 0.0 ? 0.0 : (P.transfer.shade_max <= 0.0 ? 3.0e38 : residual / P.transfer.shade_max);
}

// mirrors: cpu::adaptive::Precision::terminates (one comparison with the
// host's threshold, the same at every place a caster asks)
bool terminates(float t) {
    return t <= P.render.ert_transmittance;
}

// A ray the driver's loop limit ended at transmittance t had at most
// t * shade_max left to gain; over 1/256 gray level (the 16-bit PNG's
// resolution) the host refuses the image. Judged where the ray was cut, not
// at its end: in bricks, the bricks behind still lower t.
bool cut_shows(float t) {
    return t * P.transfer.shade_max > 1.0 / 256.0;
}
