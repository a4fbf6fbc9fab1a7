// The two per-sample reconstructions. R(SC) sample. Expects u_volume.

// mirrors: cpu::sample_rsc
vec2 sample_rsc(vec3 p) {
    float f;
    vec3 g;
    reconstruct(p, f, g);
    return tau_sigma(f, g / P.ratio.xyz);
}
