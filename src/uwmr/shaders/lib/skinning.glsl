// Linear blend skinning (uwmr.model.rig, ARCHITECTURE "Style we follow"): the object's matrix palette in
// an RGBA32F texture, one row per matrix holding its top three rows as three texels (PlayCanvas
// packs a 4x3 matrix the same way; the bottom row of an affine matrix is 0 0 0 1); four
// influences per vertex, those of weight 0 skipped. Morph targets are blended on the CPU before.
// SKINNED is a compile-time flag (uwmr.gl.shaders.Variants): a static model pays nothing.
#if SKINNED == 1
in vec4 in_joints;            // palette slots, relative to u_joint_offset
in vec4 in_weights;           // sum to 1
uniform sampler2D u_joints;
uniform int u_joint_offset;   // the primitive's first slot (its skin's block, or its node's slot)

// The blended matrix as its three rows (the transpose of a mat4x3's columns).
struct Skin { vec4 r0, r1, r2; };

void add_joint(inout Skin s, float j, float w) {
    int row = u_joint_offset + int(j + 0.5);
    s.r0 += w * texelFetch(u_joints, ivec2(0, row), 0);
    s.r1 += w * texelFetch(u_joints, ivec2(1, row), 0);
    s.r2 += w * texelFetch(u_joints, ivec2(2, row), 0);
}

Skin skin_matrix() {
    Skin s = Skin(vec4(0.0), vec4(0.0), vec4(0.0));
    add_joint(s, in_joints.x, in_weights.x);
    // Most vertices of a fish have one or two influences: the others are not fetched.
    if (in_weights.y > 0.0) add_joint(s, in_joints.y, in_weights.y);
    if (in_weights.z > 0.0) add_joint(s, in_joints.z, in_weights.z);
    if (in_weights.w > 0.0) add_joint(s, in_joints.w, in_weights.w);
    return s;
}

vec3 skin_position(Skin s, vec3 p) {
    vec4 h = vec4(p, 1.0);
    return vec3(dot(s.r0, h), dot(s.r1, h), dot(s.r2, h));
}
mat3 skin_linear(Skin s) { return transpose(mat3(s.r0.xyz, s.r1.xyz, s.r2.xyz)); }
// Normals go through the cofactor matrix (det · inverse transpose), right under non-uniform scale.
mat3 cofactor(mat3 m) { return mat3(cross(m[1], m[2]), cross(m[2], m[0]), cross(m[0], m[1])); }
vec3 skin_normal(Skin s, vec3 n) { return cofactor(skin_linear(s)) * n; }
vec3 skin_tangent(Skin s, vec3 t) { return skin_linear(s) * t; }
#else
struct Skin { float unused; };
Skin skin_matrix() { return Skin(0.0); }
vec3 skin_position(Skin s, vec3 p) { return p; }
vec3 skin_normal(Skin s, vec3 n) { return n; }
vec3 skin_tangent(Skin s, vec3 t) { return t; }
#endif
