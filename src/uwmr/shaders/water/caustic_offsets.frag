// Caustic map, step 1 (paper §3.2, [39]): refract one light ray per grid point at the water surface
// and record where it reaches the receiver plane relative to the flat-water ray (uwmr.water.caustics
// .caustic_offsets is the numpy reference).
out vec2 f_offset;
uniform sampler2D u_water;   // xyz normal, w height (repeating)
uniform int u_grid;
uniform vec3 u_light;        // towards the light, under water
uniform vec3 u_air;          // direction of travel of the light in air
uniform float u_focus;       // receiver depth below the surface (m)
uniform float u_max_offset;  // m: rays may leave the tile by the map's margin at most
uniform float u_eta;

void main() {
    vec2 k = floor(gl_FragCoord.xy);               // grid point k at world k * tile / grid
    vec4 w = texture(u_water, k / float(u_grid));
    vec3 t = refract(u_air, normalize(w.xyz), u_eta);
    vec3 t0 = -u_light;
    vec2 off = t.xz * ((u_focus + w.w) / max(-t.y, 1e-3)) - t0.xz * (u_focus / -t0.y);
    f_offset = clamp(off, -u_max_offset, u_max_offset);
}
