// Reconstruction filters. Expects the volume's storage buffer `u_volume_words`
// (voxels x fastest, packed 4 per word at 8 bits or 2 per word at 16 bits,
// little endian) declared before inclusion.

// mirrors: filter::catmull_rom
vec4 catmull_rom(float t) {
    float t2 = t * t;
    float t3 = t2 * t;
    return 0.5 * vec4(-t3 + 2.0 * t2 - t, 3.0 * t3 - 5.0 * t2 + 2.0, -3.0 * t3 + 4.0 * t2 + t, t3 - t2);
}

// mirrors: filter::c1_2ef
vec4 c1_2ef(float t) {
    float u = 1.0 - t;
    return vec4(-0.5 * u * u, 1.5 * t * t - 2.0 * t, -1.5 * t * t + t + 0.5, 0.5 * t * t);
}

// VOLUME_BITS (8 or 16) is a compile-time variant of every shader (see
// build.rs), so the unpacking below has no run-time branch.
// The raw value of voxel index `idx` (x + nx (y + ny z)).
float voxel_at(uint idx) {
    if (VOLUME_BITS == 8u) {
        return float((u_volume_words[idx >> 2u] >> ((idx & 3u) * 8u)) & 255u);
    }
    return float((u_volume_words[idx >> 1u] >> ((idx & 1u) * 16u)) & 65535u);
}

// The raw values of four voxels of one x row, indices idx (four consecutive
// x positions clamped to the row: non-decreasing, at most 3 apart). Same values
// as voxel_at on each, with fewer loads: the four lie in at most 2 words at
// 8 bits and 3 at 16 bits, and a storage-buffer load with a different index
// per invocation is the costliest instruction of R(SC) on SIMD devices
// (llvmpipe serialises it per lane), so each word is loaded once.
vec4 voxel_row(uvec4 idx) {
    if (VOLUME_BITS == 8u) {
        uint w0 = idx.x >> 2u;
        uint lo = u_volume_words[w0];
        uint hi = u_volume_words[idx.w >> 2u];
        uvec4 word = mix(uvec4(lo), uvec4(hi), greaterThan(idx >> 2u, uvec4(w0)));
        return vec4((word >> ((idx & 3u) * 8u)) & 255u);
    }
    uint w0 = idx.x >> 1u;
    uint w2 = idx.w >> 1u;
    uint a = u_volume_words[w0];
    uint b = u_volume_words[min(w0 + 1u, w2)];
    uint c = u_volume_words[w2];
    uvec4 k = (idx >> 1u) - uvec4(w0);
    uvec4 word = mix(mix(uvec4(a), uvec4(b), equal(k, uvec4(1u))), uvec4(c), equal(k, uvec4(2u)));
    return vec4((word >> ((idx & 1u) * 16u)) & 65535u);
}

// The 4^3 voxels around base voxel `b` (samples b - 1 .. b + 2 per axis,
// clamped to the edge), x fastest. mirrors: the sample loop of filter::reconstruct
void load_neighbourhood(ivec3 b, out float v[64]) {
    ivec3 hi = ivec3(P.dims.xyz) - 1;
    ivec4 xs = clamp(ivec4(b.x - 1) + ivec4(0, 1, 2, 3), ivec4(0), ivec4(hi.x));
    ivec4 ys = clamp(ivec4(b.y - 1) + ivec4(0, 1, 2, 3), ivec4(0), ivec4(hi.y));
    ivec4 zs = clamp(ivec4(b.z - 1) + ivec4(0, 1, 2, 3), ivec4(0), ivec4(hi.z));
    [[unroll]] for (int k = 0; k < 4; k++) {
        [[unroll]] for (int j = 0; j < 4; j++) {
            uint row = P.dims.x * (uint(ys[j]) + P.dims.y * uint(zs[k]));
            vec4 r = voxel_row(uvec4(row) + uvec4(xs));
            [[unroll]] for (int i = 0; i < 4; i++) {
                v[i + 4 * (j + 4 * k)] = r[i];
            }
        }
    }
}

// mirrors: filter::region_tap (fraction t of sub-sample i's taps; its first
// tap is at index i >= 2 ? 1 : 0 of the 5 voxels around the centre)
const float REGION_T[4] = float[4](0.625, 0.875, 0.125, 0.375);

// mirrors: filter::reconstruct_region (the 4^3 sub-samples of a voxel region
// from its 5^3 voxels, one axis at a time; sample i + 4 (j + 4 k))
void reconstruct_region(in float vox[125], out float value[64], out vec3 grad[64]) {
    vec4 w[4], dw[4];
    [[unroll]] for (int i = 0; i < 4; i++) {
        w[i] = catmull_rom(REGION_T[i]);
        dw[i] = c1_2ef(REGION_T[i]);
    }
    // Along x: per sample i and row (y, z), value and derivative sums.
    float xv[100], xd[100];
    [[unroll]] for (int i = 0; i < 4; i++) {
        int b = i >= 2 ? 1 : 0;
        [[unroll]] for (int row = 0; row < 25; row++) {
            float sv = 0.0, sd = 0.0;
            [[unroll]] for (int a = 0; a < 4; a++) {
                float v = vox[b + a + 5 * row];
                sv += w[i][a] * v;
                sd += dw[i][a] * v;
            }
            xv[25 * i + row] = sv;
            xd[25 * i + row] = sd;
        }
    }
    // Along y: per (i, j) and slice z: value, d/dy, d/dx.
    float yv[80], yy[80], yx[80];
    [[unroll]] for (int i = 0; i < 4; i++) {
        [[unroll]] for (int j = 0; j < 4; j++) {
            int b = j >= 2 ? 1 : 0;
            [[unroll]] for (int z = 0; z < 5; z++) {
                float sv = 0.0, sy = 0.0, sx = 0.0;
                [[unroll]] for (int c = 0; c < 4; c++) {
                    int row = 25 * i + b + c + 5 * z;
                    sv += w[j][c] * xv[row];
                    sy += dw[j][c] * xv[row];
                    sx += w[j][c] * xd[row];
                }
                int o = 5 * (i + 4 * j) + z;
                yv[o] = sv;
                yy[o] = sy;
                yx[o] = sx;
            }
        }
    }
    // Along z.
    [[unroll]] for (int k = 0; k < 4; k++) {
        int b = k >= 2 ? 1 : 0;
        [[unroll]] for (int j = 0; j < 4; j++) {
            [[unroll]] for (int i = 0; i < 4; i++) {
                float f = 0.0;
                vec3 g = vec3(0.0);
                [[unroll]] for (int c = 0; c < 4; c++) {
                    int o = 5 * (i + 4 * j) + b + c;
                    f += w[k][c] * yv[o];
                    g.x += w[k][c] * yx[o];
                    g.y += w[k][c] * yy[o];
                    g.z += dw[k][c] * yv[o];
                }
                value[i + 4 * (j + 4 * k)] = f;
                grad[i + 4 * (j + 4 * k)] = g;
            }
        }
    }
}

// mirrors: filter::reconstruct (the weighting, given the loaded neighbourhood
// and the fraction t = p - floor(p))
void reconstruct_from(in float v[64], vec3 t, out float value, out vec3 grad) {
    vec4 wx = catmull_rom(t.x), wy = catmull_rom(t.y), wz = catmull_rom(t.z);
    vec4 dx = c1_2ef(t.x), dy = c1_2ef(t.y), dz = c1_2ef(t.z);
    value = 0.0;
    grad = vec3(0.0);
    [[unroll]] for (int k = 0; k < 4; k++) {
        [[unroll]] for (int j = 0; j < 4; j++) {
            float sv = 0.0, sd = 0.0;
            [[unroll]] for (int i = 0; i < 4; i++) {
                float x = v[i + 4 * (j + 4 * k)];
                sv += wx[i] * x;
                sd += dx[i] * x;
            }
            value += wy[j] * wz[k] * sv;
            grad.x += wy[j] * wz[k] * sd;
            grad.y += dy[j] * wz[k] * sv;
            grad.z += wy[j] * dz[k] * sv;
        }
    }
}
