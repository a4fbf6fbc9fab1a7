// R(SC) sample. Expects u_volume_tiles (see filter.glsl).
//
// Consecutive samples along a ray mostly fall in the same voxel cell, so the
// 4^3 neighbourhood of the last sample is kept (per invocation) and fetched
// again only when the base voxel changes: the arithmetic is exactly that of
// filter::reconstruct, with 64 voxel reads per cell instead of per sample.
ivec3 g_rsc_base = ivec3(-2147483647);
float g_rsc_vox[64];

// mirrors: cpu::sample_rsc
vec2 sample_rsc(vec3 p) {
    vec3 b = floor(p);
    ivec3 ib = ivec3(b);
    if (any(notEqual(ib, g_rsc_base))) {
        g_rsc_base = ib;
        load_neighbourhood(ib, g_rsc_vox);
    }
    float f;
    vec3 g;
    reconstruct_from(g_rsc_vox, p - b, f, g);
    return tau_sigma(f, g / P.ratio.xyz);
}
