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

// One step of the region walk (grid::walk's step): leave every axis whose
// crossing is the segment's end tn. True when the walk left the volume.
bool step_region(vec3 o, vec3 d, float tn, ivec3 dims, inout ivec3 cell, inout vec3 next) {
    bool outside = false;
    [[unroll]] for (int a = 0; a < 3; a++) {
        if (next[a] == tn) {
            cell[a] += d[a] > 0.0 ? 1 : -1;
            outside = outside || cell[a] < 0 || cell[a] >= dims[a];
            next[a] = crossing(o[a], d[a], cell[a]);
        }
    }
    return outside;
}

// mirrors: grid::RegionWalk::leave_block (the walk's state in cell, next
// and t; the block of side^3 regions holding cell, clipped to the volume)
bool leave_block(vec3 o, vec3 d, int side, float t1, ivec3 dims, inout ivec3 cell, inout vec3 next, inout float t) {
    float out_t = t1;
    [[unroll]] for (int a = 0; a < 3; a++) {
        int base = (cell[a] / side) * side;
        int last = d[a] > 0.0 ? min(base + side - 1, dims[a] - 1) : base;
        out_t = min(out_t, crossing(o[a], d[a], last));
    }
    if (out_t >= t1) {
        t = t1;
        return true;
    }
    bool outside = false;
    [[unroll]] for (int a = 0; a < 3; a++) {
        // At most side steps per axis: the block's crossings.
        for (int s = 0; s <= side && next[a] <= out_t; s++) {
            cell[a] += d[a] > 0.0 ? 1 : -1;
            outside = outside || cell[a] < 0 || cell[a] >= dims[a];
            next[a] = crossing(o[a], d[a], cell[a]);
        }
    }
    t = out_t;
    return outside;
}
