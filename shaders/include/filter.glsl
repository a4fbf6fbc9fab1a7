// Reconstruction filters. Expects the volume's tile image `u_volume_tiles`
// (see load_slice_tiles) declared before inclusion.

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

// The volume image `u_volume_tiles` (RGBA32_UINT, one texel per tile) holds
// the voxels in tiles of 4 x TILE_ROWS voxels of one slice, row-major inside;
// texel (x / 4, y / TILE_ROWS, z).
// mirrors: volume::Volume::to_gpu_tiles (the layout, documented there)
// VOLUME_BITS (8 or 16) is a compile-time variant of every shader (see
// build.rs), so the unpacking below has no run-time branch.
const uint TILE_ROWS = VOLUME_TILE_BYTES / (VOLUME_TILE_X * (VOLUME_BITS / 8u));
// Tile rows that 4 or 5 consecutive voxel rows can touch.
const uint TILE_SPAN = VOLUME_BITS == 8u ? 2u : 3u;
const uint VOXEL_MASK = VOLUME_BITS == 8u ? 255u : 65535u;

// The tiles of slice z that hold columns x0..x1 and rows y0..y1 (x1 - x0 and
// y1 - y0 at most 4): t[2 m + c] is tile column c (0: the one of x0, 1: the
// one of x1, possibly the same) of tile row m above y0's (clamped to y1's).
// A tile is one 16-byte texel fetch: on llvmpipe a fetch is one gather, while
// a storage-buffer load with a per-invocation address loops over the lanes
// per 32-bit word, so fetches of whole tiles are what keeps R(SC) cheap.
void load_slice_tiles(uint z, uint x0, uint x1, uint y0, uint y1, out uvec4 t[2u * TILE_SPAN]) {
    int tx0 = int(x0 / VOLUME_TILE_X), tx1 = int(x1 / VOLUME_TILE_X);
    uint ty0 = y0 / TILE_ROWS, ty1 = y1 / TILE_ROWS;
    [[unroll]] for (uint m = 0u; m < TILE_SPAN; m++) {
        int ty = int(min(ty0 + m, ty1));
        t[2u * m] = texelFetch(u_volume_tiles, ivec3(tx0, ty, int(z)), 0);
        t[2u * m + 1u] = texelFetch(u_volume_tiles, ivec3(tx1, ty, int(z)), 0);
    }
}

// Component k (0..3) of a uvec4, by selection (k differs per invocation).
uint pick_word(uvec4 v, uint k) {
    return k == 0u ? v.x : (k == 1u ? v.y : (k == 2u ? v.z : v.w));
}

// The words of row y in the two tile columns of a slice's tiles (loaded with
// first row y0): (column 0 word 0, word 1, column 1 word 0, word 1); one word
// per tile row at 8 bits (the last two are then unused), two at 16.
uvec4 row_words(in uvec4 t[2u * TILE_SPAN], uint y0, uint y) {
    uint m = y / TILE_ROWS - y0 / TILE_ROWS;
    uvec4 a = t[0], b = t[1];
    [[unroll]] for (uint n = 1u; n < TILE_SPAN; n++) {
        a = m == n ? t[2u * n] : a;
        b = m == n ? t[2u * n + 1u] : b;
    }
    uint k = (y % TILE_ROWS) * (4u / TILE_ROWS);
    return uvec4(pick_word(a, k), pick_word(a, k + 1u), pick_word(b, k), pick_word(b, k + 1u));
}

// The raw value of voxel column x of a row's words (row_words; x0 is the
// first column the tiles were loaded for).
float row_voxel(uvec4 w, uint x0, uint x) {
    uint c = x % VOLUME_TILE_X;
    uint k = (x / VOLUME_TILE_X != x0 / VOLUME_TILE_X ? 2u : 0u) + c * VOLUME_BITS / 32u;
    return float((pick_word(w, k) >> ((c * VOLUME_BITS) & 31u)) & VOXEL_MASK);
}

// The 4^3 voxels around base voxel `b` (samples b - 1 .. b + 2 per axis,
// clamped to the edge), x fastest.
// mirrors: filter::reconstruct (its sample loop)
void load_neighbourhood(ivec3 b, out float v[64]) {
    // Texel coordinates (voxel_texel, one axis at a time).
    ivec3 lo = ivec3(P.volume.vox_lo), hi = ivec3(P.volume.vox_hi);
    uvec4 xs = uvec4(clamp(ivec4(b.x - 1) + ivec4(0, 1, 2, 3), ivec4(lo.x), ivec4(hi.x)) - lo.x);
    uvec4 ys = uvec4(clamp(ivec4(b.y - 1) + ivec4(0, 1, 2, 3), ivec4(lo.y), ivec4(hi.y)) - lo.y);
    uvec4 zs = uvec4(clamp(ivec4(b.z - 1) + ivec4(0, 1, 2, 3), ivec4(lo.z), ivec4(hi.z)) - lo.z);
    [[unroll]] for (int k = 0; k < 4; k++) {
        uvec4 t[2u * TILE_SPAN];
        load_slice_tiles(zs[k], xs.x, xs.w, ys.x, ys.w, t);
        [[unroll]] for (int j = 0; j < 4; j++) {
            uvec4 w = row_words(t, ys.x, ys[j]);
            if (VOLUME_BITS == 8u) {
                // The 4 bytes from column xs.x on, in one word (a funnel
                // shift of the two tile columns' words): voxel i is byte
                // xs[i] - xs.x of it (the clamped columns at an edge repeat
                // a byte; bytes past the loaded tiles are never used).
                uint r = (xs.x % VOLUME_TILE_X) * 8u;
                uint window = (w.x >> r) | ((w.z << 1u) << (31u - r));
                [[unroll]] for (int i = 0; i < 4; i++) {
                    v[i + 4 * (j + 4 * k)] = float((window >> ((xs[i] - xs.x) * 8u)) & 255u);
                }
            } else {
                [[unroll]] for (int i = 0; i < 4; i++) {
                    v[i + 4 * (j + 4 * k)] = row_voxel(w, xs.x, xs[i]);
                }
            }
        }
    }
}

// The 5^3 voxels around voxel v (clamped to the edge per axis), x fastest,
// and their range, from 4 (6 at 16 bits) tiles per slice (load_slice_tiles).
// mirrors: filter::region_voxels (with the range of cpu::attributes::attribute_voxel)
void region_voxels(ivec3 v, out float vox[125], out float lo, out float hi) {
    lo = 3.0e38;
    hi = -3.0e38;
    // Texel coordinates (voxel_texel, one axis at a time).
    ivec3 base = ivec3(P.volume.vox_lo), top = ivec3(P.volume.vox_hi);
    uint xs[5], ys[5];
    [[unroll]] for (int i = 0; i < 5; i++) {
        xs[i] = uint(clamp(v.x + i - 2, base.x, top.x) - base.x);
        ys[i] = uint(clamp(v.y + i - 2, base.y, top.y) - base.y);
    }
    [[unroll]] for (int z = 0; z < 5; z++) {
        uvec4 t[2u * TILE_SPAN];
        load_slice_tiles(uint(clamp(v.z + z - 2, base.z, top.z) - base.z), xs[0], xs[4], ys[0], ys[4], t);
        [[unroll]] for (int y = 0; y < 5; y++) {
            uvec4 w = row_words(t, ys[0], ys[y]);
            [[unroll]] for (int x = 0; x < 5; x++) {
                float val = row_voxel(w, xs[0], xs[x]);
                vox[x + 5 * (y + 5 * z)] = val;
                lo = min(lo, val);
                hi = max(hi, val);
            }
        }
    }
}

// mirrors: filter::region_tap (the fraction t of sub-sample i's taps; its
// first tap is at index i >= 2 ? 1 : 0 of the 5 voxels around the centre)
const float REGION_T[4] = float[4](0.625, 0.875, 0.125, 0.375);

// The 4^3 sub-samples of a voxel region from its 5^3 voxels, one axis at a
// time (sample i + 4 (j + 4 k)), four samples per vec4 operation: lane i
// does sample i's arithmetic in the same order.
// mirrors: filter::reconstruct_region
void reconstruct_region(in float vox[125], out float value[64], out vec3 grad[64]) {
    // Weights of tap a for the four sub-samples at once (lane i = sample i).
    vec4 w[4], dw[4];
    [[unroll]] for (int a = 0; a < 4; a++) {
        w[a] = vec4(catmull_rom(REGION_T[0])[a], catmull_rom(REGION_T[1])[a],
                    catmull_rom(REGION_T[2])[a], catmull_rom(REGION_T[3])[a]);
        dw[a] = vec4(c1_2ef(REGION_T[0])[a], c1_2ef(REGION_T[1])[a],
                     c1_2ef(REGION_T[2])[a], c1_2ef(REGION_T[3])[a]);
    }
    // Along x: per row (y, z), value and derivative sums of the four
    // samples (their first taps at column 0, 0, 1, 1).
    vec4 xv[25], xd[25];
    [[unroll]] for (int row = 0; row < 25; row++) {
        vec4 sv = vec4(0.0), sd = vec4(0.0);
        [[unroll]] for (int a = 0; a < 4; a++) {
            float v0 = vox[a + 5 * row], v1 = vox[1 + a + 5 * row];
            vec4 v = vec4(v0, v0, v1, v1);
            sv += w[a] * v;
            sd += dw[a] * v;
        }
        xv[row] = sv;
        xd[row] = sd;
    }
    // Along y: per (j, z), value, d/dy and d/dx of the four x samples.
    vec4 yv[20], yy[20], yx[20];
    [[unroll]] for (int j = 0; j < 4; j++) {
        int b = j >= 2 ? 1 : 0;
        [[unroll]] for (int z = 0; z < 5; z++) {
            vec4 sv = vec4(0.0), sy = vec4(0.0), sx = vec4(0.0);
            [[unroll]] for (int c = 0; c < 4; c++) {
                int row = b + c + 5 * z;
                sv += w[c][j] * xv[row];
                sy += dw[c][j] * xv[row];
                sx += w[c][j] * xd[row];
            }
            yv[5 * j + z] = sv;
            yy[5 * j + z] = sy;
            yx[5 * j + z] = sx;
        }
    }
    // Along z.
    [[unroll]] for (int k = 0; k < 4; k++) {
        int b = k >= 2 ? 1 : 0;
        [[unroll]] for (int j = 0; j < 4; j++) {
            vec4 f = vec4(0.0), gx = vec4(0.0), gy = vec4(0.0), gz = vec4(0.0);
            [[unroll]] for (int c = 0; c < 4; c++) {
                int o = 5 * j + b + c;
                f += w[c][k] * yv[o];
                gx += w[c][k] * yx[o];
                gy += w[c][k] * yy[o];
                gz += dw[c][k] * yv[o];
            }
            [[unroll]] for (int i = 0; i < 4; i++) {
                value[i + 4 * (j + 4 * k)] = f[i];
                grad[i + 4 * (j + 4 * k)] = vec3(gx[i], gy[i], gz[i]);
            }
        }
    }
}

// mirrors: filter::reconstruct (the weighting, given the loaded
// neighbourhood and the fraction t = p - floor(p))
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
