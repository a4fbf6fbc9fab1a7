// Pixel rays.

// mirrors: camera::screen
vec2 screen(uvec2 px) {
    float w = float(P.image.x), h = float(P.image.y);
    return vec2(((float(px.x) + 0.5) / w * 2.0 - 1.0) * (w / h), 1.0 - (float(px.y) + 0.5) / h * 2.0);
}

// mirrors: cpu::pixel_ray (camera::Camera::ray then grid::Grid::index_ray)
void pixel_ray(uvec2 px, out vec3 o, out vec3 d) {
    vec2 s = screen(px);
    vec3 offset = P.cam_right.xyz * s.x + P.cam_up.xyz * s.y;
    vec3 ou, du;
    if (P.cam_eye.w == 0.0) {
        ou = P.cam_eye.xyz + offset * P.cam_forward.w;
        du = P.cam_forward.xyz;
    } else {
        ou = P.cam_eye.xyz;
        du = normalize(P.cam_forward.xyz + offset * P.cam_forward.w);
    }
    o = ou / P.ratio.xyz + P.centre.xyz;
    d = du / P.ratio.xyz;
}
