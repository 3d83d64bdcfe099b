// Model -> world of an object's vertex: skinned by the pose's palette, undulated by the swim, then
// placed by u_model. Included by the object, shadow and readback vertex shaders (the cube faces and
// both stereo eyes draw through the object pass), so every pass sees the same posed mesh.
#include "lib/swim.glsl"
#include "lib/skinning.glsl"

uniform mat4 u_model;

vec3 object_world_position(Skin skin, vec3 p) {
    return (u_model * vec4(swim_offset(skin_position(skin, p)), 1.0)).xyz;
}
