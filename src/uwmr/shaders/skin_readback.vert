// The posed world positions of a primitive, captured by transform feedback (tests and picking):
// the same object_world_position as the object and shadow passes.
#include "lib/common.glsl"
#include "lib/object_vertex.glsl"
in vec3 in_pos;
out vec3 out_position;
void main() {
    out_position = object_world_position(skin_matrix(), in_pos);
}
