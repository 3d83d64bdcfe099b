// Body undulation of a swimming object (the paper's fish "swam with a semi-random motion", §5.2):
// a travelling sine wave across the body, growing towards the tail, in model space.
uniform int u_swim;            // 1 when the object's animation is "swim"
uniform vec3 u_swim_fwd;       // model-space head direction (unit)
uniform vec3 u_swim_side;      // model-space lateral direction (unit)
uniform vec2 u_swim_body;      // (coordinate of the head along u_swim_fwd, body length)
uniform float u_swim_phase;    // advances with time and speed
uniform float u_swim_amp;      // amplitude relative to body length

vec3 swim_offset(vec3 p) {
    if (u_swim == 0) return p;
    float s = clamp((u_swim_body.x - dot(p, u_swim_fwd)) / u_swim_body.y, 0.0, 1.0); // 0 head, 1 tail
    float a = u_swim_amp * u_swim_body.y * (0.15 + 0.85 * s * s);
    return p + u_swim_side * a * sin(2.0 * PI * (0.9 * s) - u_swim_phase);
}
