// Linear blend skinning (uwmr.gltf.rig, DESIGN "Style we follow"): the object's matrix palette in
// an RGBA32F texture, one row per matrix and its four columns as four texels (three.js'
// boneTexture); four influences per vertex. Morph targets are blended on the CPU before this.
// SKINNED is a compile-time flag (uwmr.render.shaders.Variants): a static model pays nothing.
#if SKINNED == 1
in vec4 in_joints;            // palette slots, relative to u_joint_offset
in vec4 in_weights;           // sum to 1
uniform sampler2D u_joints;
uniform int u_joint_offset;   // the primitive's first slot (its skin's block, or its node's slot)

mat4 palette_matrix(float j) {
    int row = u_joint_offset + int(j + 0.5);
    return mat4(texelFetch(u_joints, ivec2(0, row), 0), texelFetch(u_joints, ivec2(1, row), 0),
                texelFetch(u_joints, ivec2(2, row), 0), texelFetch(u_joints, ivec2(3, row), 0));
}

mat4 skin_matrix() {
    return in_weights.x * palette_matrix(in_joints.x) + in_weights.y * palette_matrix(in_joints.y)
         + in_weights.z * palette_matrix(in_joints.z) + in_weights.w * palette_matrix(in_joints.w);
}

// Normals go through the cofactor matrix (det · inverse transpose), right under non-uniform scale.
mat3 cofactor(mat3 m) { return mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1])); }
vec3 skin_position(mat4 s, vec3 p) { return (s * vec4(p, 1.0)).xyz; }
vec3 skin_normal(mat4 s, vec3 n) { return cofactor(mat3(s)) * n; }
vec3 skin_tangent(mat4 s, vec3 t) { return mat3(s) * t; }
#else
mat4 skin_matrix() { return mat4(1.0); }
vec3 skin_position(mat4 s, vec3 p) { return p; }
vec3 skin_normal(mat4 s, vec3 n) { return n; }
vec3 skin_tangent(mat4 s, vec3 t) { return t; }
#endif
