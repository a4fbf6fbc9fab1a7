// Clipping: the part of a ray's chord a caster integrates over (the
// volume box cut by the clip box, then by the kept half-spaces).

// mirrors: clip::clip_chord
bool clip_chord(vec3 o, vec3 d, out float t0, out float t1) {
    // A clip box beside the volume leaves lo > hi on some axis.
    t0 = 0.0;
    t1 = 0.0;
    if (any(greaterThan(P.clip.lo, P.clip.hi)) ||
        !ray_slab(o, d, P.clip.lo, P.clip.hi, t0, t1)) {
        return false;
    }
    for (uint k = 0u; k < P.clip.plane_count; k++) {
        vec3 n = P.clip.planes[k].xyz;
        float nd = dot(n, d);
        float s = dot(n, o) - P.clip.planes[k].w;
        if (nd == 0.0) {
            if (s < 0.0) {
                return false;
            }
        } else {
            float t = -s / nd;
            if (nd > 0.0) {
                t0 = max(t0, t);
            } else {
                t1 = min(t1, t);
            }
        }
    }
    return t1 > t0;
}

// The constant-step casters' subintervals of a chord of length len
// (raycast.comp, project.comp).
// mirrors: cpu::raycast::chord_subintervals
uint chord_subintervals(float len, float step) {
    return uint(clamp(ceil(len / step), 1.0, float(MAX_RAY_SAMPLES)));
}

// mirrors: brick::sample_range
void sample_range(float o, float d, float h, uint n, vec2 faces, out uint k0, out uint k1) {
    if (d == 0.0) {
        bool inside = o >= faces.x && o < faces.y;
        k0 = 0u;
        k1 = inside ? n : 0u;
        return;
    }
    float a = (faces.x - o) / (d * h) - 0.5;
    float b = (faces.y - o) / (d * h) - 0.5;
    float fk0, fk1;
    if (d > 0.0) {
        fk0 = ceil(a);
        fk1 = ceil(b);
    } else {
        fk0 = floor(b) + 1.0;
        fk1 = floor(a) + 1.0;
    }
    k0 = uint(clamp(fk0, 0.0, float(n)));
    k1 = max(uint(clamp(fk1, 0.0, float(n))), k0);
}

// mirrors: brick::Brick::sample_range (the parameter block's brick)
void brick_sample_range(vec3 o, vec3 d, float h, uint n, out uint k0, out uint k1) {
    k0 = 0u;
    k1 = n;
    [[unroll]] for (int a = 0; a < 3; a++) {
        uint a0, a1;
        sample_range(o[a], d[a], h, n, vec2(P.brick.face_lo[a], P.brick.face_hi[a]), a0, a1);
        k0 = max(k0, a0);
        k1 = min(k1, a1);
    }
    k1 = max(k1, k0);
}

// mirrors: brick::Brick::contains_cell (the parameter block's brick)
bool brick_contains_cell(ivec3 cell) {
    return all(greaterThanEqual(cell, ivec3(P.brick.lo))) && all(lessThan(cell, ivec3(P.brick.hi)));
}
