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
