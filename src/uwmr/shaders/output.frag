// Output pass: exposure, optional tone curve, sRGB encoding.
#include "lib/common.glsl"

in vec2 v_ndc;
out vec4 f_color;
uniform sampler2D u_hdr;
uniform float u_exposure;
uniform int u_tonemap;  // 0 none (clip), 1 reinhard, 2 aces (Narkowicz fit)

void main() {
    vec3 c = texture(u_hdr, v_ndc * 0.5 + 0.5).rgb * u_exposure;
    if (u_tonemap == 1) c = c / (1.0 + c);
    else if (u_tonemap == 2) c = clamp((c * (2.51 * c + 0.03)) / (c * (2.43 * c + 0.59) + 0.14), 0.0, 1.0);
    f_color = vec4(linear_to_srgb(c), 1.0);
}
