// Linear fog towards the video's own colour in each view direction (paper §3.2, eq. 2 and Fig. 5):
// far objects become silhouettes of the water behind them, and a shadow far away fades inside the
// same fog as the object that casts it. The numpy reference is uwmr.analysis.fog.apply_fog.
// Needs lib/common.glsl (dir_to_equirect). Bound by uwmr.render.passes.bind_fog.
uniform sampler2D u_fog;    // 16x8 equirect fog colours (linear), eq. 2
uniform vec2 u_fog_range;   // fog.start, fog.end (m)

// The fog's share at `dist` metres from the camera: 0 before fog.start, 1 beyond fog.end.
float fog_amount(float dist) {
    return clamp((dist - u_fog_range.x) / (u_fog_range.y - u_fog_range.x), 0.0, 1.0);
}

// `color` seen through the fog between the camera and a point `to_point` away from it.
vec3 apply_fog(vec3 color, vec3 to_point) {
    float f = fog_amount(length(to_point));
    vec3 fog = texture(u_fog, dir_to_equirect(normalize(to_point))).rgb;
    return (1.0 - f) * color + f * fog;
}
