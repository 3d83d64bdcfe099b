// Camera matching, pass 2 of 2 (issue 19; numpy reference uwmr.analysis.camera_grain): the x-blurred
// object layer blurred along y, the footage's grain added where the objects are (weighted by their
// coverage), written premultiplied for blending over the background (ONE, ONE_MINUS_SRC_ALPHA), so
// the background keeps the pixels as filmed.
#include "lib/common.glsl"
#include "lib/grain.glsl"
#ifdef EQUIRECT
#include "lib/equirect.glsl"
#else
#include "lib/depth.glsl"
#endif
#include "lib/camera_match_common.glsl"

out vec4 f_color;
uniform sampler2D u_layer;   // pass 1's result
uniform float u_levels[8];   // noise level function: bin centres (code values)
uniform vec3 u_sigma[8];     // σ of R, G, B there (code values)
uniform mat3 u_chol;         // Cholesky factor of the channels' noise correlation
uniform float u_strength;
uniform uint u_frame;
uniform uint u_key;          // seed * 64 + eye * 16 (+ mip level)
uniform int u_eye;           // the eye of a perspective stereo view (its own target)

vec3 nlf(vec3 code) {
    vec3 s;
    for (int c = 0; c < 3; ++c) {
        float v = clamp(code[c], u_levels[0], u_levels[7]);
        int k = 0;
        for (int i = 0; i < 7; ++i) if (v > u_levels[i + 1]) k = i + 1;
        k = min(k, 6);
        float t = clamp((v - u_levels[k]) / (u_levels[k + 1] - u_levels[k]), 0.0, 1.0);
        s[c] = mix(u_sigma[k][c], u_sigma[k + 1][c], t);
    }
    return s;
}

vec3 srgb_slope(vec3 lin) {
    lin = max(lin, vec3(1e-4));
    return mix(vec3(12.92), 1.055 / 2.4 * pow(lin, vec3(1.0 / 2.4 - 1.0)), step(vec3(0.0031308), lin));
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec4 rect = eye_rect(p);
    vec2 src = source_texel(gl_FragCoord.xy, rect);
    mat2 D = source_jacobian(src);
    float sigma_y = blur_sigma(D, 1);
    int r = blur_radius(sigma_y);
    vec4 b = vec4(0.0);
    float wsum = 0.0;
    for (int i = -r; i <= r; ++i) {
        int y = clamp(p.y - rect.y + i, 0, rect.w - 1);
        float w = blur_weight(i, sigma_y);
        b += w * texelFetch(u_layer, ivec2(p.x, rect.y + y), 0);
        wsum += w;
    }
    b /= wsum;
    // Nothing virtual here: the background stays as filmed (and the grain costs nothing). Particles
    // add light with no coverage: they are blurred like the objects, and get no grain.
    if (b.a <= 0.0 && max(b.r, max(b.g, b.b)) <= 0.0) discard;
#ifdef EQUIRECT
    int eye = eye_of(p);
#else
    int eye = u_eye;
#endif
    float footprint = max(length(D[0]), length(D[1]));
    int lev = u_mipmapped == 1 ? clamp(int(floor(log2(max(footprint, 1.0)) + 0.5)), 0, 12) : 0;
    float s = float(1 << lev);
    ivec2 wl = max(ivec2(u_src_size) >> lev, ivec2(1));
    vec2 q = src / s - 0.5;
    ivec2 i0 = ivec2(floor(q));
    vec2 f = q - vec2(i0);
    uint key = u_key + uint(eye) * 16u + uint(lev);
    vec3 g = vec3(0.0);
    for (int k = 0; k < 4; ++k) {
        ivec2 o = ivec2(k & 1, k >> 1);
        ivec2 t = ivec2((i0.x + o.x + 4 * wl.x) % wl.x, clamp(i0.y + o.y, 0, wl.y - 1));  // no negative %
        float w = (o.x == 1 ? f.x : 1.0 - f.x) * (o.y == 1 ? f.y : 1.0 - f.y);
        g += w * grain_normals(t, u_frame, key);
    }
    g /= s;
    vec3 color = b.rgb / max(b.a, 1e-6);
    vec3 sigma = u_strength * nlf(clamp(linear_to_srgb(color), 0.0, 1.0) * 255.0) / 255.0 / srgb_slope(color);
    vec3 n = sigma * (u_chol * g);
    f_color = vec4(b.rgb + b.a * n, b.a);
}
