// Particulates (paper §3.2): a soft round speck, added to the image ("additive blending").
in vec2 v_corner;
flat in vec3 v_color;
out vec4 frag;

void main() {
    float r2 = dot(v_corner, v_corner);
    if (r2 >= 1.0) discard;
    float f = (1.0 - r2) * (1.0 - r2);  // particles.sprite_falloff
    frag = vec4(v_color * f, 0.0);       // alpha 0: the blend adds light, leaves coverage alone
}
