// (SC)R samples, taken in runs per cell as R(SC)'s (see sample.glsl):
// scr_cell / scr_load / sample_scr expect u_tau and u_sigma (texture3D of
// normalised voxel tau/sigma); scr_cells_cell / scr_cells_load /
// sample_scr_cell (when SCR_CELLS is defined) expect u_scr_cells, the
// cell-gathered R8 tau/sigma of scr_cells.comp.

// Trilinear interpolation in polynomial form, set up once per run:
// f(t) = z0(t) + t_z z1(t), with z0 = a + b t_x + t_y (c + e t_x) the
// bilinear interpolation of the cell's z = 0 corners and z1 that of the
// z-differences. The same function as filter::trilinear (its weights
// multiplied out), in 6 multiply-adds per sample instead of 8 weights.
// (a, b, c, e) of the bilinear interpolation of corners v00 .. v11 (v_ij at
// x = i, y = j).
vec4 bilinear_coefficients(float v00, float v10, float v01, float v11) {
    return vec4(v00, v10 - v00, v01 - v00, (v11 - v10) - (v01 - v00));
}

float bilinear_poly(vec4 k, vec2 t) {
    return k.x + t.x * k.y + t.y * (k.z + t.x * k.w);
}

// Coefficients of the cell with corners lo (z = 0) and hi (z = 1), each
// (v00, v10, v01, v11), scaled by s: [0] for z0, [1] for z1.
void trilinear_coefficients(vec4 lo, vec4 hi, float s, out vec4 k[2]) {
    lo *= s;
    hi = hi * s - lo;
    k[0] = bilinear_coefficients(lo.x, lo.y, lo.z, lo.w);
    k[1] = bilinear_coefficients(hi.x, hi.y, hi.z, hi.w);
}

// mirrors: filter::trilinear (in the polynomial form above)
float trilinear(in vec4 k[2], vec3 t) {
    return bilinear_poly(k[0], t.xy) + t.z * bilinear_poly(k[1], t.xy);
}

#ifndef SCR_CELLS

// The run's cell in polynomial form (trilinear_coefficients): tau, sigma.
// Loaded per run of samples in one cell, as rsc_load (sample.glsl).
vec4 g_scr_tau[2], g_scr_sigma[2];

// The cell whose 2^3 voxels a sample at p reads.
ivec3 scr_cell(vec3 p) {
    return ivec3(floor(p));
}

// Loads the 2^3 voxel tau/sigma of cell c (clamped to the edge) for sample_scr.
void scr_load(ivec3 c) {
    vec4 tau[2], sigma[2];
    [[unroll]] for (int k = 0; k < 2; k++) {
        [[unroll]] for (int n = 0; n < 4; n++) {
            ivec3 v = voxel_texel(c + ivec3(n & 1, n >> 1, k));
            tau[k][n] = texelFetch(u_tau, v, 0).r;
            sigma[k][n] = texelFetch(u_sigma, v, 0).r;
        }
    }
    trilinear_coefficients(tau[0], tau[1], P.transfer.tau_scale, g_scr_tau);
    trilinear_coefficients(sigma[0], sigma[1], P.transfer.sigma_scale, g_scr_sigma);
}

// mirrors: cpu::sample_scr::VoxelTauSigma::sample_scr (filter::trilinear on both
// textures, clamp to edge). Done with texelFetch and f32 arithmetic rather
// than the sampler's filtering, whose weight precision varies by device
// (llvmpipe uses 8-bit fixed point), so every device matches the reference.
// p must lie in cell c = scr_cell(p), the cell last given to scr_load.
vec2 sample_scr(vec3 p, ivec3 c) {
    vec3 t = p - vec3(c);
    return vec2(trilinear(g_scr_tau, t), trilinear(g_scr_sigma, t));
}

// A colour table's RGBA voxel tau/sigma (u_tau bound whole): the green
// and blue tau of the run's cell, beside red in g_scr_tau and sigma in
// g_scr_sigma.
vec4 g_scr_green[2], g_scr_blue[2];

// scr_load of all four components of u_tau (red, green, blue tau; sigma).
void scr_load_rgb(ivec3 c) {
    vec4 tau[2], green[2], blue[2], sigma[2];
    [[unroll]] for (int k = 0; k < 2; k++) {
        [[unroll]] for (int n = 0; n < 4; n++) {
            vec4 v = texelFetch(u_tau, voxel_texel(c + ivec3(n & 1, n >> 1, k)), 0);
            tau[k][n] = v.r;
            green[k][n] = v.g;
            blue[k][n] = v.b;
            sigma[k][n] = v.a;
        }
    }
    trilinear_coefficients(tau[0], tau[1], P.transfer.tau_scale, g_scr_tau);
    trilinear_coefficients(green[0], green[1], P.transfer.tau_scale, g_scr_green);
    trilinear_coefficients(blue[0], blue[1], P.transfer.tau_scale, g_scr_blue);
    trilinear_coefficients(sigma[0], sigma[1], P.transfer.sigma_scale, g_scr_sigma);
}

// sample_scr of the three components: (tau red, green, blue, sigma).
// mirrors: cpu::attributes::AttributeVolume::sample_scr (per component)
vec4 sample_scr_rgb(vec3 p, ivec3 c) {
    vec3 t = p - vec3(c);
    return vec4(trilinear(g_scr_tau, t), trilinear(g_scr_green, t), trilinear(g_scr_blue, t),
                trilinear(g_scr_sigma, t));
}

#else
// The run's cell in polynomial form (trilinear_coefficients): tau, sigma.
// Loaded per run of samples in one cell, as rsc_load (sample.glsl).
vec4 g_cell_tau[2], g_cell_sigma[2];

// The cell a sample at p reads: interpolation is done at p clamped to the
// voxel centres (identical to clamp-to-edge trilinear: past the last centre
// both corners of an axis clamp to it), so every cell is a whole texel of
// u_scr_cells (layout in cpu::scr_cells::gather).
ivec3 scr_cells_cell(vec3 p) {
    return ivec3(floor(clamp(p, vec3(0.0), vec3(P.volume.dims) - 1.0)));
}

// Loads cell c's texel (one fetch instead of 8 texels of each of two textures).
void scr_cells_load(ivec3 c) {
    // Words: tau at z, tau at z + 1, sigma at z, sigma at z + 1; byte i + 2 j
    // of a word is corner (i, j).
    uvec4 w = texelFetch(u_scr_cells, voxel_texel(c), 0);
    trilinear_coefficients(unpackUnorm4x8(w.x), unpackUnorm4x8(w.y), P.transfer.tau_scale, g_cell_tau);
    trilinear_coefficients(unpackUnorm4x8(w.z), unpackUnorm4x8(w.w), P.transfer.sigma_scale, g_cell_sigma);
}

// mirrors: cpu::sample_scr::VoxelTauSigma::sample_scr (from the cell-gathered texel; p
// must lie in cell c = scr_cells_cell(p), the cell last given to
// scr_cells_load)
vec2 sample_scr_cell(vec3 p, ivec3 c) {
    vec3 t = clamp(p, vec3(0.0), vec3(P.volume.dims) - 1.0) - vec3(c);
    return vec2(trilinear(g_cell_tau, t), trilinear(g_cell_sigma, t));
}
#endif
