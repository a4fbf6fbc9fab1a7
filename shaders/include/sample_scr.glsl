// (SC)R sample. Expects u_tau, u_sigma (texture3D) and u_linear (sampler).

// mirrors: cpu::VoxelTauSigma::sample_scr (hardware trilinear, clamp to edge)
vec2 sample_scr(vec3 p) {
    vec3 uv = (p + 0.5) / vec3(P.dims.xyz);
    float tau = texture(sampler3D(u_tau, u_linear), uv).r;
    float sigma = texture(sampler3D(u_sigma, u_linear), uv).r;
    return vec2(tau * P.march.z, sigma * P.march.w);
}
