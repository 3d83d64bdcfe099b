// Analysis input: the video frame as a small linear-light equirectangular image (area-averaged
// through the mip chain), from which the IBL and the sun are computed on the CPU.
#include "lib/common.glsl"

in vec2 v_ndc;
out vec4 f_color;
uniform sampler2D u_video;
uniform float u_lod;
uniform int u_taps;         // > 0: no mip chain; a u_taps² grid of bilinear taps at level 0 instead
uniform vec2 u_footprint;   // uv size of one output pixel in the source
uniform vec4 u_src_region;  // the eye's part of a stereo-packed frame: offset.xy, scale.zw (uv)

void main() {
    vec2 uv = u_src_region.xy + (v_ndc * 0.5 + 0.5) * u_src_region.zw;
    // No flip: the target's first row read back (ndc y = -1) is the image's top row (v = 0).
    if (u_taps > 0) {
        // Without mips: a u_taps² grid of bilinear taps (each averaging 2x2 texels) tiles this
        // output pixel's footprint, exactly when the footprint is 2 * u_taps texels wide.
        // Each tap weighs its solid angle (cos latitude): near a pole the rows of one footprint
        // differ in area many times over, and a sun there would count as much as its row's width.
        vec3 c = vec3(0.0);
        float wsum = 0.0;
        for (int j = 0; j < u_taps; ++j)
            for (int i = 0; i < u_taps; ++i) {
                vec2 o = (vec2(i, j) + 0.5) / float(u_taps) - 0.5;
                vec2 t = uv + o * u_footprint;
                float wt = cos(PI * (0.5 - (t.y - u_src_region.y) / u_src_region.w));
                c += wt * textureLod(u_video, t, 0.0).rgb;  // sRGB samples as linear
                wsum += wt;
            }
        f_color = vec4(c / max(wsum, 1e-20), 1.0);
        return;
    }
    // Four taps at half a texel of the chosen level average across its 2x2 footprint.
    vec2 off = 0.25 / vec2(textureSize(u_video, int(u_lod)));
    vec3 c = vec3(0.0);
    for (int i = 0; i < 4; ++i) {
        vec2 o = vec2((i & 1) == 0 ? -off.x : off.x, (i & 2) == 0 ? -off.y : off.y);
        c += textureLod(u_video, uv + o, u_lod).rgb;  // an sRGB texture samples as linear
    }
    f_color = vec4(c * 0.25, 1.0);
}
