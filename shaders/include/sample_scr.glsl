// (SC)R samples. sample_scr expects u_tau and u_sigma (texture3D of
// normalised voxel tau/sigma); sample_scr_cell (when SCR_CELLS is defined)
// expects u_scr_cells, the cell-gathered R8 tau/sigma of scr_cells.comp.

// mirrors: filter::linear
vec2 linear_weights(float t) {
    return vec2(1.0 - t, t);
}

#ifndef SCR_CELLS

// mirrors: cpu::VoxelTauSigma::sample_scr (filter::trilinear on both
// textures, clamp to edge). Done with texelFetch and f32 weights rather
// than the sampler's filtering, whose weight precision varies by device
// (llvmpipe uses 8-bit fixed point), so every device matches the reference.
// The 2^3 voxel tau/sigma of the last cell, refetched only when the cell changes.
ivec3 g_scr_base = ivec3(-2147483647);
vec2 g_scr_vox[8];

vec2 sample_scr(vec3 p) {
    vec3 b = floor(p);
    vec3 t = p - b;
    ivec3 i0 = ivec3(b);
    if (any(notEqual(i0, g_scr_base))) {
        g_scr_base = i0;
        ivec3 hi = ivec3(P.dims.xyz) - 1;
        [[unroll]] for (int k = 0; k < 2; k++) {
            [[unroll]] for (int j = 0; j < 2; j++) {
                [[unroll]] for (int i = 0; i < 2; i++) {
                    ivec3 c = clamp(i0 + ivec3(i, j, k), ivec3(0), hi);
                    g_scr_vox[i + 2 * (j + 2 * k)] = vec2(texelFetch(u_tau, c, 0).r, texelFetch(u_sigma, c, 0).r);
                }
            }
        }
    }
    vec2 wx = linear_weights(t.x), wy = linear_weights(t.y), wz = linear_weights(t.z);
    vec2 ts = vec2(0.0);
    [[unroll]] for (int k = 0; k < 2; k++) {
        [[unroll]] for (int j = 0; j < 2; j++) {
            [[unroll]] for (int i = 0; i < 2; i++) {
                ts += (wx[i] * wy[j] * wz[k]) * g_scr_vox[i + 2 * (j + 2 * k)];
            }
        }
    }
    return vec2(ts.x * P.march.z, ts.y * P.march.w);
}

#else
// The corners of the last cell (tau at z, tau at z + 1, sigma at z, sigma at
// z + 1; component i + 2 j is corner (i, j)), refetched only when the cell changes.
ivec3 g_cell_base = ivec3(-2147483647);
vec4 g_cell[4];

// mirrors: cpu::VoxelTauSigma::sample_scr, the same trilinear interpolation
// with clamp to edge, written as interpolation at p clamped to the voxel
// centres (identical: past the last centre both corners of an axis clamp to
// it), so that every sample reads one cell of u_scr_cells (one texel, layout
// in cpu::scr_cells::gather) instead of 8 texels of each of two textures.
vec2 sample_scr_cell(vec3 p) {
    vec3 q = clamp(p, vec3(0.0), vec3(P.dims.xyz) - 1.0);
    vec3 b = floor(q);
    vec3 t = q - b;
    ivec3 i0 = ivec3(b);
    if (any(notEqual(i0, g_cell_base))) {
        g_cell_base = i0;
        uvec4 w = texelFetch(u_scr_cells, i0, 0);
        [[unroll]] for (int k = 0; k < 4; k++) {
            g_cell[k] = unpackUnorm4x8(w[k]);
        }
    }
    vec2 wx = linear_weights(t.x), wy = linear_weights(t.y), wz = linear_weights(t.z);
    vec4 wxy = vec4(wx.x * wy.x, wx.y * wy.x, wx.x * wy.y, wx.y * wy.y);
    float tau = wz.x * dot(wxy, g_cell[0]) + wz.y * dot(wxy, g_cell[1]);
    float sigma = wz.x * dot(wxy, g_cell[2]) + wz.y * dot(wxy, g_cell[3]);
    return vec2(tau * P.march.z, sigma * P.march.w);
}
#endif
