// Ray / box and voxel-region crossings.

// "No crossing": larger than any ray parameter. A finite stand-in for
// infinity (naga rejects infinite constants); mirrors f64::INFINITY in grid.rs.
const float INF = 3.0e38;

// mirrors: grid::ray_slab
bool ray_slab(vec3 o, vec3 d, vec3 lo, vec3 hi, out float t0, out float t1) {
    t0 = 0.0;
    t1 = INF;
    [[unroll]] for (int a = 0; a < 3; a++) {
        if (d[a] == 0.0) {
            if (o[a] < lo[a] || o[a] > hi[a]) {
                return false;
            }
        } else {
            float ta = (lo[a] - o[a]) / d[a];
            float tb = (hi[a] - o[a]) / d[a];
            t0 = max(t0, min(ta, tb));
            t1 = min(t1, max(ta, tb));
        }
    }
    return t1 > t0;
}

// mirrors: grid::crossing
float crossing(float o, float d, int c) {
    if (d > 0.0) {
        return (float(c) + 0.5 - o) / d;
    } else if (d < 0.0) {
        return (float(c) - 0.5 - o) / d;
    }
    return INF;
}
