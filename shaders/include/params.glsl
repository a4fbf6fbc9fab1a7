// The one uniform block of every shader.
// mirrors: params::Params (same members, same order; layout checked by tests/shaders.rs)
layout(set = 0, binding = 0, std140) uniform ParamsBlock {
    vec4 cam_eye;
    vec4 cam_forward;
    vec4 cam_right;
    vec4 cam_up;
    uvec4 dims;
    vec4 ratio;
    vec4 centre;
    uvec4 image;
    vec4 march;
    vec4 shading;
    vec4 view;
    uvec4 counts;
    vec4 attr;
    uvec4 tile;
    vec4 iso[MAX_ISO];
    vec4 lights[MAX_LIGHTS];
    vec4 halfway[MAX_LIGHTS];
} P;
