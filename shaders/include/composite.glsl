// The one compositing formula. acc = (intensity, transmittance).

// mirrors: integral::composite_subinterval
void composite_subinterval(inout vec2 acc, float tau, float sigma, float h) {
    float x = sigma * h;
    float e = exp(-x);
    float weight;
    if (x < SERIES_THRESHOLD) {
        // (1 - e^-x) / x = 1 - x/2 + x^2/6 - x^3/24 + x^4/120 - ...  (f32 has no expm1)
        weight = h * (1.0 - x * (1.0 / 2.0 - x * (1.0 / 6.0 - x * (1.0 / 24.0 - x * (1.0 / 120.0)))));
    } else {
        weight = (1.0 - e) / sigma;
    }
    acc.x += acc.y * tau * weight;
    acc.y *= e;
}

// mirrors: integral::crosses_half
bool crosses_half(float before, float after) {
    return before > 0.5 && after <= 0.5;
}

// mirrors: integral::half_opacity_depth
float half_opacity_depth(float t_a, float t_before, float sigma) {
    return t_a + log(2.0 * t_before) / sigma;
}

// mirrors: cpu::adaptive::Precision::terminates (one comparison with the
// host's threshold, the same at every place a caster asks)
bool ert_stops(float t) {
    return t <= P.ert_transmittance;
}
