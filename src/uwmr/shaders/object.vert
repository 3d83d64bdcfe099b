// Objects: model -> world (skinned, undulated); outputs world position and tangent frame.
#include "lib/common.glsl"
#include "lib/object_vertex.glsl"
// ODS 1 (an equirect stereo eye): each vertex drawn where its own omni-directional-stereo ray sees
// it (lib/ods.glsl); with TESS 1 (an object near the vertical axis) the world position goes on to
// object.tesc / object.tese instead, which split long edges and move every point of the pieces.
#if ODS == 1 && TESS != 1
#include "lib/ods.glsl"
uniform vec3 u_cam_pos;
out vec3 v_eye;    // the ODS eye that sees this vertex
#endif

in vec3 in_pos;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_tangent;
#if VERTEX_COLORS == 1
in vec4 in_color;
out vec4 v_color;
#endif

uniform mat3 u_normal_matrix;
uniform mat4 u_view_proj;

out vec3 v_world;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv;

void main() {
    Skin skin = skin_matrix();
    vec4 w = vec4(object_world_position(skin, in_pos), 1.0);
    v_world = w.xyz;
    v_normal = normalize(u_normal_matrix * skin_normal(skin, in_normal));
    v_tangent = vec4(normalize(u_normal_matrix * skin_tangent(skin, in_tangent.xyz)), in_tangent.w);
    v_uv = in_uv;
#if VERTEX_COLORS == 1
    v_color = in_color;
#endif
#if TESS == 1
    gl_Position = w;  // projected in object.tese
#elif ODS == 1
    // The same moved vertex in every cube face (no seams).
    vec3 e = ods_eye(w.xyz - u_cam_pos);
    v_eye = u_cam_pos + e;
    gl_Position = u_view_proj * vec4(w.xyz - e, 1.0);
#else
    gl_Position = u_view_proj * w;
#endif
}
