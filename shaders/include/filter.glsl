// Reconstruction filters. Expects `u_volume` (texture3D, UNORM) declared before inclusion.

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

// mirrors: volume::Volume::get (clamp to edge, raw units)
float voxel_value(ivec3 c) {
    c = clamp(c, ivec3(0), ivec3(P.dims.xyz) - 1);
    return texelFetch(u_volume, c, 0).r * P.ratio.w;
}

// mirrors: filter::reconstruct
void reconstruct(vec3 p, out float value, out vec3 grad) {
    vec3 b = floor(p);
    vec3 t = p - b;
    ivec3 i0 = ivec3(b) - 1;
    vec4 wx = catmull_rom(t.x), wy = catmull_rom(t.y), wz = catmull_rom(t.z);
    vec4 dx = c1_2ef(t.x), dy = c1_2ef(t.y), dz = c1_2ef(t.z);
    value = 0.0;
    grad = vec3(0.0);
    [[unroll]] for (int k = 0; k < 4; k++) {
        [[unroll]] for (int j = 0; j < 4; j++) {
            float sv = 0.0, sd = 0.0;
            [[unroll]] for (int i = 0; i < 4; i++) {
                float v = voxel_value(i0 + ivec3(i, j, k));
                sv += wx[i] * v;
                sd += dx[i] * v;
            }
            value += wy[j] * wz[k] * sv;
            grad.x += wy[j] * wz[k] * sd;
            grad.y += dy[j] * wz[k] * sv;
            grad.z += wy[j] * dz[k] * sv;
        }
    }
}
