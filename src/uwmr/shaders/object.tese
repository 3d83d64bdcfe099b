// Objects in an equirect stereo eye (ODS 1): the tessellation evaluation stage. Each point of the
// (split) triangle is interpolated in world space as the rasteriser would, then drawn where its own
// omni-directional-stereo ray sees it (lib/ods.glsl): at p - e(p) from the cube face's camera, the
// same moved point in every face (no seams), lit and fogged from its own eye (v_eye).
layout(triangles, equal_spacing, ccw) in;
#include "lib/ods.glsl"

uniform mat4 u_view_proj;
uniform vec3 u_cam_pos;

in vec3 tc_world[];
in vec3 tc_normal[];
in vec4 tc_tangent[];
in vec2 tc_uv[];
out vec3 v_world;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;
out vec3 v_eye;
#if VERTEX_COLORS == 1
in vec4 tc_color[];
out vec4 v_color;
#endif

void main() {
    vec3 b = gl_TessCoord;
    v_world = b.x * tc_world[0] + b.y * tc_world[1] + b.z * tc_world[2];
    v_normal = b.x * tc_normal[0] + b.y * tc_normal[1] + b.z * tc_normal[2];
    v_tangent = b.x * tc_tangent[0] + b.y * tc_tangent[1] + b.z * tc_tangent[2];
    v_uv = b.x * tc_uv[0] + b.y * tc_uv[1] + b.z * tc_uv[2];
#if VERTEX_COLORS == 1
    v_color = b.x * tc_color[0] + b.y * tc_color[1] + b.z * tc_color[2];
#endif
    vec3 e = ods_eye(v_world - u_cam_pos);
    v_eye = u_cam_pos + e;
    gl_Position = u_view_proj * vec4(v_world - e, 1.0);
}
