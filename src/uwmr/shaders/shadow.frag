// Alpha-masked texels cast no shadow.
in vec2 v_uv;
uniform sampler2D u_base_tex;
uniform int u_alpha_mask;
uniform float u_alpha_cutoff;
uniform float u_base_alpha;
void main() {
    if (u_alpha_mask == 1 && textureLod(u_base_tex, v_uv, 0.0).a * u_base_alpha < u_alpha_cutoff) discard;
}
