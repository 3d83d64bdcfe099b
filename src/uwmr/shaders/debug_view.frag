// The viewer's debug views: a texture of the pipeline mapped to a displayable 8-bit image.
#include "lib/common.glsl"

in vec2 v_ndc;
out vec4 f_color;
uniform sampler2D u_src;
uniform int u_mode;      // 0 normals, 1 height, 2 caustics, 3 linear colour, 4 linear HDR, 5 the frame,
                         // 6 the levelled frame with the world's horizon and the four cardinal azimuths
uniform float u_scale;   // height: metres to half the grey range
uniform vec2 u_sun_uv;   // mode 5: where the detected sun is (u, v from the top); x < 0 for none

void main() {
    vec2 uv = v_ndc * 0.5 + 0.5;
    // Row 0 of the target is shown at the top by the panel, as row 0 of an equirect image is its top.
    vec2 suv = uv;
    vec3 c;
    if (u_mode == 0) c = texture(u_src, uv).xyz * 0.5 + 0.5;
    else if (u_mode == 1) c = vec3(0.5 + 0.5 * texture(u_src, uv).w / u_scale);
    else if (u_mode == 2) c = vec3(sqrt(clamp(texture(u_src, uv).r / 4.0, 0.0, 1.0)));
    else if (u_mode == 3) c = linear_to_srgb(texture(u_src, suv).rgb);
    else if (u_mode == 4) { vec3 h = texture(u_src, suv).rgb; c = linear_to_srgb(h / (1.0 + h)); }
    else if (u_mode == 6) {
        c = linear_to_srgb(texture(u_src, suv).rgb);
        float h = abs(suv.y - 0.5) * 128.0, v = abs(fract(suv.x * 4.0 + 0.5) - 0.5) * 64.0;
        if (h < 0.6) c = vec3(1.0, 0.2, 0.8);                              // the horizon
        else if (v < 0.5 && h < 8.0) c = mix(c, vec3(1.0, 0.2, 0.8), 0.7);  // ticks at 0, ±90, 180°
    }
    else {
        c = linear_to_srgb(texture(u_src, suv).rgb);
        if (u_sun_uv.x >= 0.0) {
            vec2 d = (suv - u_sun_uv) * vec2(textureSize(u_src, 0)) / float(textureSize(u_src, 0).y) * 8.0;
            d.x -= round(d.x / 16.0) * 16.0;  // the marker wraps around the seam
            float r = length(d);
            if (abs(r - 0.5) < 0.06) c = vec3(1.0, 0.85, 0.1);  // a ring around the sun
        }
    }
    f_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
