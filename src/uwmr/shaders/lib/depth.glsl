// View rays and distances from the perspective depth buffer, shared by the god-ray march and its
// depth-aware upsampling.
uniform vec3 u_cam_right, u_cam_up, u_cam_fwd;
uniform vec2 u_tan_half;        // half the frustum's extent in tangents: tan(fov/2) * aspect, tan(fov/2)
uniform vec2 u_tan_center;      // its centre in tangents: 0 for a symmetric frustum (Camera.tan_center)
uniform vec2 u_near_far;

vec3 view_dir(vec2 ndc) {
    return normalize(u_cam_fwd + (ndc.x * u_tan_half.x + u_tan_center.x) * u_cam_right
                     + (ndc.y * u_tan_half.y + u_tan_center.y) * u_cam_up);
}

// Distance from the camera along direction d to the surface at depth-buffer value z (1e30 if none).
float ray_distance(float z, vec3 d) {
    if (z >= 1.0) return 1e30;
    float n = u_near_far.x, f = u_near_far.y;
    float z_eye = 2.0 * n * f / (f + n - (2.0 * z - 1.0) * (f - n));
    return z_eye / max(dot(d, u_cam_fwd), 1e-4);
}
