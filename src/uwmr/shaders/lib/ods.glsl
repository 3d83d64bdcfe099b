// Omni-directional stereo (ODS; ARCHITECTURE "Stereo 360°"): every direction of an equirect eye is
// seen from its own eye on the circle of diameter camera.ipd around the camera, tangent to it (the
// left eye on the left of the direction of view), the baseline faded to 0 towards the poles
// (camera.ods_fade). The numpy reference is uwmr.render.ods.
// Bound by uwmr.render.ods.bind_ods; u_ods_half = 0 (mono) leaves every point and ray as it was.
uniform float u_ods_half;  // signed half baseline (m): -ipd/2 the left eye, +ipd/2 the right, 0 mono
uniform vec2 u_ods_fade;   // elevations (rad) where the baseline starts to fade and where it is 0

// The share of the baseline kept at elevation `el` (rad): 1 below the fade's start, a smooth step
// down to 0 at its end.
float ods_fade(float el) {
    float t = clamp((abs(el) - u_ods_fade.x) / max(u_ods_fade.y - u_ods_fade.x, 1e-6), 0.0, 1.0);
    return 1.0 - t * t * (3.0 - 2.0 * t);
}

// The eye that sees point p (relative to the camera) in this eye's ODS image: the tangent point of
// p's vertical plane on the (faded) circle. Drawing p - ods_eye(p) from the camera puts p exactly
// where its ODS ray shows it, and at the ray's distance from its eye.
vec3 ods_eye(vec3 p) {
    float r = length(p.xz);
    float h = u_ods_half * ods_fade(atan(p.y, r));
    float rad = min(abs(h), 0.999 * r);  // a point inside the circle: the largest circle it is outside
    if (rad <= 0.0) return vec3(0.0);
    vec2 a = p.xz / r;                   // towards p (x, z)
    vec2 q = vec2(-a.y, a.x);            // the right of a
    float c = rad / r;
    vec2 e = rad * (c * a + sign(h) * sqrt(1.0 - c * c) * q);
    return vec3(e.x, 0.0, e.y);
}

// The eye of the ODS ray in direction d with signed half baseline `half_ipd`: on the circle, at
// right angles to d's horizontal part (on its left for the left eye).
vec3 ods_origin(vec3 d, float half_ipd) {
    float rh = length(d.xz);
    if (half_ipd == 0.0 || rh < 1e-6) return vec3(0.0);
    return (half_ipd * ods_fade(atan(d.y, rh)) / rh) * vec3(-d.z, 0.0, d.x);
}
