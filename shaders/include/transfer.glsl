// Classification and shading.

// How many iso surfaces (1..MAX_ISO) and lights (0..MAX_LIGHTS) the transfer
// function has: specialization constants, set per pipeline by
// gpu::pipelines from the same Transfer that fills P.iso / P.lights
// (P.iso_count and P.light_count hold the same numbers). With constant trip
// counts the loops below unroll and index the parameter block with
// constants; as loops with a run-time bound they cost llvmpipe more than the
// shading itself (docs/performance.md).
layout(constant_id = 0) const uint ISO_COUNT = 1u;
layout(constant_id = 1) const uint LIGHT_COUNT = 1u;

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
        clear *= 1.0 - levoy_opacity(f, grad_len, P.iso[n]);
    }
    return 1.0 - clear;
}

// mirrors: transfer::phong
float phong(vec3 grad) {
    float len = length(grad);
    float i = P.ambient;
    if (len > 0.0) {
        vec3 n = grad / len;
        [[unroll]] for (uint l = 0u; l < LIGHT_COUNT; l++) {
            vec3 dir = P.lights[l].xyz;
            vec3 h = P.halfway[l].xyz; // transfer::half_vector, computed on the host
            float diff = abs(dot(n, dir));
            float spec = pow(abs(dot(n, h)), P.shininess);
            i += P.lights[l].w * (P.diffuse * diff + P.specular * spec);
        }
    }
    return 255.0 * i;
}

// mirrors: transfer::tau_sigma  (returns (tau, sigma))
vec2 tau_sigma(float f, vec3 grad) {
    float sigma = classify(f, length(grad));
    if (sigma == 0.0) {
        return vec2(0.0);
    }
    return vec2(phong(grad) * sigma, sigma);
}
