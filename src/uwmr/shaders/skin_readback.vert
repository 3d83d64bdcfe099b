// The posed world positions and normals of a primitive, captured by transform feedback (tests and
// picking): the same object_world_position and normal transform as the object pass (object.vert).
#include "lib/common.glsl"
#include "lib/object_vertex.glsl"
in vec3 in_pos;
in vec3 in_normal;
uniform mat3 u_normal_matrix;
out vec3 out_position;
out vec3 out_normal;
void main() {
    Skin skin = skin_matrix();
    out_position = object_world_position(skin, in_pos);
    out_normal = normalize(u_normal_matrix * skin_normal(skin, in_normal));
}
