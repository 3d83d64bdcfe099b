// Camera matching, pass 1 of 2: the object layer blurred along x (a Gaussian of the footage's blur at
// the output's scale; uwmr.analysis.camera_grain.blur_layer), within one eye's rectangle.
#include "lib/common.glsl"
#ifdef EQUIRECT
#include "lib/equirect.glsl"
#else
#include "lib/depth.glsl"
#endif
#include "lib/camera_match_common.glsl"

out vec4 f_color;
uniform sampler2D u_layer;  // premultiplied linear colour, coverage

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec4 rect = eye_rect(p);
    float sigma = blur_sigma(source_jacobian(source_texel(gl_FragCoord.xy, rect)), 0);
    int r = blur_radius(sigma);
    vec4 acc = vec4(0.0);
    float wsum = 0.0;
    for (int i = -r; i <= r; ++i) {
        int x = p.x - rect.x + i;
        x = u_wrap_x == 1 ? (x + 4 * rect.z) % rect.z : clamp(x, 0, rect.z - 1);  // no negative %
        float w = blur_weight(i, sigma);
        acc += w * texelFetch(u_layer, ivec2(rect.x + x, p.y), 0);
        wsum += w;
    }
    f_color = acc / wsum;
}
