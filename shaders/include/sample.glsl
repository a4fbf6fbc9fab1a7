// R(SC) samples. Expects u_volume_tiles (see filter.glsl).
//
// Ray casters take samples in runs: all the consecutive samples of a ray
// that fall in one voxel cell (one base voxel floor(p)) share the cell's 4^3
// neighbourhood, loaded once by rsc_load at the start of the run, and each
// is then reconstructed by sample_rsc from the loaded voxels. The arithmetic of a
// sample is exactly that of filter::reconstruct (cpu::sample::sample_rsc); only the
// number of voxel reads changes. Why runs rather than a per-sample "refetch
// if the cell changed": SIMD devices that execute both sides of a branch
// with lanes masked off (llvmpipe) pay such a refetch at every sample, while
// the loop over a run ends for real once every lane has left its cell.
float g_rsc_vox[64];

// The cell (base voxel) whose neighbourhood a sample at p reads.
ivec3 rsc_cell(vec3 p) {
    return ivec3(floor(p));
}

// Loads the 4^3 neighbourhood of cell c for sample_rsc.
void rsc_load(ivec3 c) {
    load_neighbourhood(c, g_rsc_vox);
}

// mirrors: cpu::sample::sample_rsc (p must lie in cell c = rsc_cell(p), the cell
// last given to rsc_load)
vec2 sample_rsc(vec3 p, ivec3 c) {
    float f;
    vec3 g;
    reconstruct_from(g_rsc_vox, p - vec3(c), f, g);
    return tau_sigma(f, g / P.volume.ratio);
}

// sample_rsc of a colour table's three components: (tau red, green, blue,
// sigma), each as sample_rsc gives it for that component.
// mirrors: cpu::sample::sample_rsc (per component)
vec4 sample_rsc_rgb(vec3 p, ivec3 c) {
    float f;
    vec3 g;
    reconstruct_from(g_rsc_vox, p - vec3(c), f, g);
    return tau_sigma_rgb(f, g / P.volume.ratio);
}
