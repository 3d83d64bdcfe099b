// Objects in an equirect stereo eye (ODS 1): the tessellation control stage. Each edge is split by
// the azimuth it spans around the camera's vertical axis (the omni-directional-stereo eye turns with
// a point's azimuth, so a long edge would bend between its ends), at most MAX_AZIMUTH a piece;
// small triangles stay whole (level 1: exactly the triangle as drawn without tessellation).
layout(vertices = 3) out;

uniform vec3 u_cam_pos;
const float MAX_AZIMUTH = 0.14;  // rad (8°): ≤ 0.01° of bending at 0.5 m (benchmarks/ods_edge_error.py)
const float MAX_LEVEL = 32.0;

in vec3 v_world[];
in vec3 v_normal[];
in vec4 v_tangent[];
in vec2 v_uv[];
out vec3 tc_world[];
out vec3 tc_normal[];
out vec4 tc_tangent[];
out vec2 tc_uv[];
#if VERTEX_COLORS == 1
in vec4 v_color[];
out vec4 tc_color[];
#endif

float edge_level(vec3 a, vec3 b) {
    vec2 p = a.xz - u_cam_pos.xz, q = b.xz - u_cam_pos.xz;
    float lp = length(p), lq = length(q);
    if (lp < 1e-6 || lq < 1e-6) return MAX_LEVEL;  // through the axis: the eye turns fastest there
    float span = acos(clamp(dot(p, q) / (lp * lq), -1.0, 1.0));
    return clamp(ceil(span / MAX_AZIMUTH), 1.0, MAX_LEVEL);
}

void main() {
    tc_world[gl_InvocationID] = v_world[gl_InvocationID];
    tc_normal[gl_InvocationID] = v_normal[gl_InvocationID];
    tc_tangent[gl_InvocationID] = v_tangent[gl_InvocationID];
    tc_uv[gl_InvocationID] = v_uv[gl_InvocationID];
#if VERTEX_COLORS == 1
    tc_color[gl_InvocationID] = v_color[gl_InvocationID];
#endif
    if (gl_InvocationID == 0) {
        float e0 = edge_level(v_world[1], v_world[2]);
        float e1 = edge_level(v_world[2], v_world[0]);
        float e2 = edge_level(v_world[0], v_world[1]);
        gl_TessLevelOuter[0] = e0;
        gl_TessLevelOuter[1] = e1;
        gl_TessLevelOuter[2] = e2;
        gl_TessLevelInner[0] = max(e0, max(e1, e2));
    }
}
