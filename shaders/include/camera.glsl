// Pixel rays.

// The pixel of this invocation. Ray-casting dispatches and workgroups are
// one-dimensional (RAYCAST_GROUP^2 invocations per workgroup):
// workgroup g covers the RAYCAST_GROUP^2 block (g * P.dispatch.block_stride) mod N of the
// tile (N = gl_NumWorkGroups.x blocks, P.dispatch.tile_blocks_x of them per row, the stride
// P.dispatch.block_stride coprime to N, so every block is covered once). Why: some drivers
// hand each of their T threads one contiguous run of N / T workgroups
// (llvmpipe's compute thread pool does), and a tile's work is rarely spread
// evenly between its top and bottom halves; the stride (near N times the
// golden ratio, see gpu::passes::raycast::block_stride) spreads every contiguous run
// over the whole tile. On GPUs, which schedule workgroups dynamically, the
// order is immaterial.
uvec2 invocation_pixel() {
    // N <= (MAX_TILE / RAYCAST_GROUP)^2 = 16384 (gpu::passes::raycast) keeps
    // g * stride below 2^28, far from overflowing 32 bits.
    uint block = (gl_WorkGroupID.x * P.dispatch.block_stride) % gl_NumWorkGroups.x;
    uvec2 b = uvec2(block % P.dispatch.tile_blocks_x, block / P.dispatch.tile_blocks_x);
    // Inside the block, each run of 8 consecutive invocations (one SIMD
    // vector on 256-bit CPUs, a quarter of a 32-wide GPU subgroup) covers a
    // 4 x 2 pixel patch rather than 8 pixels of a row: neighbouring rays are
    // closer, so lanes diverge less (adaptive caster on the jaw: -5 %).
    uint l = gl_LocalInvocationID.x;
    uint run = l / 8u, lane = l % 8u;
    uint per_row = RAYCAST_GROUP / 4u;
    uvec2 local = uvec2((run % per_row) * 4u + lane % 4u, (run / per_row) * 2u + lane / 4u);
    return b * uvec2(RAYCAST_GROUP) + local + P.dispatch.tile_origin;
}

// mirrors: camera::screen
vec2 screen(uvec2 px) {
    float w = float(P.options.width), h = float(P.options.height);
    return vec2(((float(px.x) + 0.5) / w * 2.0 - 1.0) * (w / h), 1.0 - (float(px.y) + 0.5) / h * 2.0);
}

// mirrors: camera::pixel_ray (camera::Camera::ray then grid::Grid::index_ray)
void pixel_ray(uvec2 px, out vec3 o, out vec3 d) {
    vec2 s = screen(px);
    vec3 offset = P.camera.right * s.x + P.camera.up * s.y;
    vec3 ou, du;
    if (P.camera.perspective == 0u) {
        ou = P.camera.eye + offset * P.camera.view_scale;
        du = P.camera.forward;
    } else {
        ou = P.camera.eye;
        du = normalize(P.camera.forward + offset * P.camera.view_scale);
    }
    o = ou / P.volume.ratio + P.volume.centre;
    d = du / P.volume.ratio;
}
