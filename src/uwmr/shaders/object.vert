// Objects: model -> world, with the swim undulation; outputs world position and tangent frame.
#include "lib/common.glsl"
#include "lib/swim.glsl"

in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_tangent;

uniform mat4 u_model;
uniform mat3 u_normal_matrix;
uniform mat4 u_view_proj;

out vec3 v_world;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;

void main() {
    vec4 w = u_model * vec4(swim_offset(in_pos), 1.0);
    v_world = w.xyz;
    v_normal = normalize(u_normal_matrix * in_normal);
    v_tangent = vec4(normalize(u_normal_matrix * in_tangent.xyz), in_tangent.w);
    v_uv = in_uv;
    gl_Position = u_view_proj * w;
}
