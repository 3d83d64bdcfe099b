// Shadow map: object depth seen from the sun (the same posed mesh as the lit pass).
#include "lib/common.glsl"
#include "lib/object_vertex.glsl"
in vec3 in_pos;
in vec2 in_uv;
uniform mat4 u_light_vp;
out vec2 v_uv;
void main() {
    v_uv = in_uv;
    gl_Position = u_light_vp * vec4(object_world_position(skin_matrix(), in_pos), 1.0);
}
