// Voxel-attribute math of the proposed method.

// mirrors: attributes::sample_offset
float sample_offset(int i) {
    return (2.0 * float(i) - 3.0) / 8.0;
}

// mirrors: attributes::haar_coefficients  (d[block * 7 + code - 1]; the same
// stages: (sum, difference) of each pair along x, then y, then z)
void haar_coefficients(in vec2 c[64], out vec2 d[56]) {
    [[unroll]] for (int block = 0; block < 8; block++) {
        int bx = block & 1, by = (block >> 1) & 1, bz = block >> 2;
        vec2 s[8];
        [[unroll]] for (int k = 0; k < 8; k++) {
            s[k] = c[(2 * bx + (k & 1)) + 4 * ((2 * by + ((k >> 1) & 1)) + 4 * (2 * bz + (k >> 2)))];
        }
        [[unroll]] for (int q = 0; q < 12; q++) {
            int axis = q >> 2, p = q & 3, step = 1 << axis;
            int k = ((p >> axis) << (axis + 1)) | (p & (step - 1));
            vec2 lo = s[k], hi = s[k + step];
            s[k] = lo + hi;
            s[k + step] = hi - lo;
        }
        [[unroll]] for (int code = 1; code < 8; code++) {
            d[block * 7 + code - 1] = s[code] / 8.0;
        }
    }
}

// mirrors: attributes::Derivatives
struct Derivatives {
    vec3 first;
    vec3 second;
    vec3 mixed;
};

// mirrors: attributes::haar_derivatives
void haar_derivatives(in vec2 d[56], vec3 delta, out Derivatives dt, out Derivatives ds) {
    [[unroll]] for (int a = 0; a < 3; a++) {
        int code = 1 << a;
        vec2 sum = vec2(0.0), diff = vec2(0.0);
        [[unroll]] for (int block = 0; block < 8; block++) {
            vec2 v = d[block * 7 + code - 1];
            sum += v;
            diff += ((block >> a) & 1) == 1 ? v : -v;
        }
        vec2 first = sum / (4.0 * delta[a]);
        vec2 second = diff / (4.0 * delta[a] * delta[a]);
        dt.first[a] = first.x; ds.first[a] = first.y;
        dt.second[a] = second.x; ds.second[a] = second.y;
    }
    ivec2 pairs[3] = ivec2[3](ivec2(0, 1), ivec2(1, 2), ivec2(2, 0));
    [[unroll]] for (int m = 0; m < 3; m++) {
        int a = pairs[m].x, b = pairs[m].y;
        int code = (1 << a) | (1 << b);
        vec2 sum = vec2(0.0);
        [[unroll]] for (int block = 0; block < 8; block++) {
            sum += d[block * 7 + code - 1];
        }
        vec2 mixed = sum / (2.0 * delta[a] * delta[b]);
        dt.mixed[m] = mixed.x; ds.mixed[m] = mixed.y;
    }
}

// mirrors: attributes::is_constant
bool is_constant(in vec2 d[56], float tolerance) {
    uint big = 0u;
    [[unroll]] for (int i = 0; i < 56; i++) {
        big += any(greaterThan(abs(d[i]), vec2(tolerance))) ? 1u : 0u;
    }
    return big == 0u;
}

float abs_sum(vec3 v) {
    return abs(v.x) + abs(v.y) + abs(v.z);
}

// mirrors: attributes::error_measure  (Eq. 6)
float error_measure(float tau, float sigma, Derivatives dt, Derivatives ds) {
    return abs_sum(dt.second) + abs_sum(dt.mixed) + 2.0 * abs_sum(dt.first) * abs(sigma)
        + abs(tau) * (sigma * sigma + abs_sum(ds.first));
}

// mirrors: attributes::gradient_norm
float gradient_norm(vec3 g) {
    return length(g);
}

// mirrors: attributes::hessian_norm
float hessian_norm(vec3 second, vec3 mixed) {
    vec3 a = abs(second), m = abs(mixed);
    float rows = max(max(a.x + m.x + m.z, a.y + m.x + m.y), a.z + m.y + m.z);
    float frobenius = sqrt(dot(a, a) + 2.0 * dot(m, m));
    return min(rows, frobenius);
}

// mirrors: attributes::pixel_error_measure
float pixel_error_measure(float tau, float sigma, Derivatives dt, Derivatives ds, float shade_max) {
    vec3 cross_terms = tau * ds.first - sigma * dt.first;
    return hessian_norm(dt.second, dt.mixed) + 2.0 * gradient_norm(cross_terms)
        + shade_max * hessian_norm(ds.second, ds.mixed);
}

// mirrors: attributes::encode_d  (the bits split d = f 2^e exactly, f in
// [1, 2); values below 2^ATTR_D_MIN_EXP, subnormals among them, take the
// first code before that)
uint encode_d(float d) {
    if (d <= 0.0) {
        return ATTR_D_ZERO;
    }
    if (isnan(d) || isinf(d)) {
        return ATTR_D_SATURATED;
    }
    if (d < ldexp(1.0, ATTR_D_MIN_EXP)) {
        return ATTR_D_FIRST;
    }
    uint bits = floatBitsToUint(d);
    int e = int((bits >> 23u) & 255u) - 127;
    float f = uintBitsToFloat((bits & 0x007fffffu) | 0x3f800000u);
    int m = int(ceil(8.0 * (f - 1.0)));
    if (m == 8) {
        m = 0;
        e += 1;
    }
    if (e < ATTR_D_MIN_EXP) {
        return ATTR_D_FIRST;
    }
    return uint(min(int(ATTR_D_FIRST) + 8 * (e - ATTR_D_MIN_EXP) + m, int(ATTR_D_SATURATED)));
}

// mirrors: attributes::decode_d
float decode_d(uint code) {
    if (code < ATTR_D_FIRST) {
        return 0.0;
    }
    uint k = code - ATTR_D_FIRST;
    return ldexp(1.0 + float(k % 8u) / 8.0, int(k / 8u) + ATTR_D_MIN_EXP);
}

// mirrors: attributes::far_from_surfaces
bool far_from_surfaces(float lo, float hi) {
    float range = hi - lo;
    [[unroll]] for (uint n = 0u; n < ISO_COUNT; n++) {
        vec4 s = P.transfer.iso[n];
        float m = (FAR_VALUE_MARGIN + FAR_GRADIENT_MARGIN * s.z) * range;
        if (s.x >= lo - m && s.x <= hi + m) {
            return false;
        }
    }
    return true;
}

// mirrors: transfer::Table::clear_over (table_clear_over)
bool table_clear_over(float lo, float hi) {
    if (table_opacity(lo) != 0.0 || table_opacity(hi) != 0.0) {
        return false;
    }
    [[unroll]] for (uint i = 0u; i < OPACITY_POINTS; i++) {
        vec2 q = P.transfer.table_og[i].xy;
        if (q.y != 0.0 && q.x >= lo && q.x <= hi) {
            return false;
        }
    }
    return true;
}

// mirrors: transfer::Transfer::transparent_over
bool transparent_over(float lo, float hi) {
    if (table_mode()) {
        float m = FAR_VALUE_MARGIN * (hi - lo);
        return table_clear_over(lo - m, hi + m);
    }
    return far_from_surfaces(lo, hi);
}

// mirrors: attributes::pack_attribute
uint pack_attribute(bool scr, float d) {
    return scr ? ATTR_SCR : encode_d(d);
}
