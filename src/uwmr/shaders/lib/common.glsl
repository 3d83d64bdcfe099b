// Shared constants and conversions. Conventions from docs/ARCHITECTURE.md: +Y up, -Z is the centre of the
// equirectangular frame, +X to its right; u = 0.5 + phi / 2pi, v = 0.5 - theta / pi (v from the top).
const float PI = 3.14159265358979;

vec3 srgb_to_linear(vec3 c) {
    return mix(c / 12.92, pow((c + 0.055) / 1.055, vec3(2.4)), step(vec3(0.04045), c));
}

vec3 linear_to_srgb(vec3 c) {
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}

vec2 dir_to_equirect(vec3 d) {
    float phi = atan(d.x, -d.z);
    float theta = asin(clamp(d.y, -1.0, 1.0));
    return vec2(0.5 + phi / (2.0 * PI), 0.5 - theta / PI);
}

float luminance(vec3 c) { return dot(c, vec3(0.3, 0.59, 0.11)); }
