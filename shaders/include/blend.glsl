// Value projections (MIP, MinIP, average): the running state of a ray,
// acc = (gray level so far, 1 once a sample was taken, ray parameter of
// the extreme sample), for the blend the including shader's
// specialization constants PROJECT_MINIP and PROJECT_AVERAGE select (MIP
// where neither is set; bool constants, which naga reads).

// mirrors: blend::gray_scale (VOXEL_MASK is 2^bits - 1, filter.glsl)
float gray_scale() {
    return 255.0 / float(VOXEL_MASK);
}

// mirrors: blend::project_sample
void project_sample(inout vec3 acc, float v, float inv_n, float t) {
    bool better = PROJECT_MINIP ? v < acc.x : v > acc.x;
    if (PROJECT_AVERAGE) {
        acc.x += v * inv_n;
    } else if (acc.y == 0.0 || better) {
        acc.x = v;
        acc.z = t;
    }
    acc.y = 1.0;
}

// mirrors: blend::error_constant (an `if` on the constant: a select of two
// constants would be an OpSpecConstantOp, which naga does not read)
float error_constant() {
    float k = 8.0;
    if (PROJECT_AVERAGE) {
        k = 24.0;
    }
    return k;
}

// mirrors: blend::projection_subintervals
uint projection_subintervals(float len, float m2, float e_raw, float k) {
    if (m2 <= 0.0) {
        return 1u;
    }
    float h = sqrt(k * e_raw / m2);
    return uint(clamp(ceil(len / h), 1.0, float(MAX_SEGMENT_SUBINTERVALS)));
}
