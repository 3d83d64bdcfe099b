// Shadow map: object depth seen from the sun (same undulation as the lit pass).
#include "lib/common.glsl"
#include "lib/swim.glsl"
in vec3 in_pos;
in vec2 in_uv;
uniform mat4 u_model;
uniform mat4 u_light_vp;
out vec2 v_uv;
void main() {
    v_uv = in_uv;
    gl_Position = u_light_vp * (u_model * vec4(swim_offset(in_pos), 1.0));
}
