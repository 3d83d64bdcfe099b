// Camera matching's grain (issue 19; numpy reference uwmr.analysis.camera_grain): a pure hash of
// the source texel, the frame, the seed, the eye and the mip level (Jarzynski & Olano, "Hash
// functions for GPU rendering", JCGT 2020, pcg4d), three standard normals by Box-Muller.
uvec4 pcg4d(uvec4 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    v ^= v >> 16u;
    v.x += v.y * v.w; v.y += v.z * v.x; v.z += v.x * v.y; v.w += v.y * v.z;
    return v;
}

vec3 grain_normals(ivec2 texel, uint frame, uint key) {
    vec4 u = (vec4(pcg4d(uvec4(uvec2(texel), frame, key))) + 0.5) / 4294967296.0;
    float r0 = sqrt(-2.0 * log(u.x)), r1 = sqrt(-2.0 * log(u.z));
    return vec3(r0 * cos(2.0 * PI * u.y), r0 * sin(2.0 * PI * u.y), r1 * cos(2.0 * PI * u.w));
}
