// The virtual layers (objects, particles) of an equirect frame, rendered into six cube faces laid out
// 3x2 in one atlas, each face with a margin; looked up by direction from the eye.
uniform sampler2D u_layers;        // premultiplied colour, alpha = coverage
uniform sampler2D u_layers_depth;  // the faces' depth buffers
uniform vec3 u_face_r[6], u_face_u[6], u_face_f[6];
uniform float u_face_tan;          // tan(half the face's field of view): a little over 1 (the margin)
uniform vec2 u_face_near_far;

// Atlas uv of direction d; cos_f is dot(d, the face's forward) (to turn depth into distance).
vec2 layer_uv(vec3 d, out float cos_f) {
    int face = 0;
    float best = -2.0;
    for (int i = 0; i < 6; ++i) {
        float c = dot(d, u_face_f[i]);
        if (c > best) { best = c; face = i; }
    }
    cos_f = best;
    vec2 ndc = vec2(dot(d, u_face_r[face]), dot(d, u_face_u[face])) / (best * u_face_tan);
    vec2 tile = vec2(face % 3, face / 3);
    return (tile + ndc * 0.5 + 0.5) / vec2(3.0, 2.0);
}

// Distance along d to the virtual surface in the layers (1e30 where there is none).
float layer_distance(vec2 uv, float cos_f) {
    float z = texture(u_layers_depth, uv).r;
    if (z >= 1.0) return 1e30;
    float n = u_face_near_far.x, f = u_face_near_far.y;
    return 2.0 * n * f / (f + n - (2.0 * z - 1.0) * (f - n)) / max(cos_f, 1e-4);
}
