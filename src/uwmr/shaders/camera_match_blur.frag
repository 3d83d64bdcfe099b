// Camera matching, pass 1 of 2: the object layer blurred along x (a Gaussian of the footage's blur at
// the output's scale; uwmr.analysis.camera_grain.blur_layer), within one eye's rectangle.
#include "lib/camera_match_common.glsl"

out vec4 f_color;
uniform sampler2D u_layer;  // premultiplied linear colour, coverage

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec4 rect = eye_rect(p);
    vec4 acc = vec4(0.0);
    for (int i = -u_radius; i <= u_radius; ++i) {
        int x = p.x - rect.x + i;
        x = u_wrap_x == 1 ? (x + 4 * rect.z) % rect.z : clamp(x, 0, rect.z - 1);  // % of a negative is undefined in GLSL
        acc += u_taps[i + u_radius] * texelFetch(u_layer, ivec2(rect.x + x, p.y), 0);
    }
    f_color = acc;
}
