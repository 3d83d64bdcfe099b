in float v_intensity;
out float f_light;
uniform float u_max_intensity;
// Clamped: llvmpipe's interpolation of very thin triangles can land outside the vertex range.
void main() { f_light = clamp(v_intensity, 0.0, u_max_intensity); }
