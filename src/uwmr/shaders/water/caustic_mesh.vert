// Caustic map, step 2: the caustic triangles. Vertex k of the (grid+1)^2 mesh lands at its grid
// position plus its ray's offset and carries area-before / area-after from its neighbours' rays
// (per vertex, Ernst et al. [5]); drawn additively, the map is 1 where the water is flat.
in ivec2 in_cell;
out float v_intensity;
uniform sampler2D u_offsets;
uniform int u_grid;
uniform float u_spacing;        // m between grid points
uniform float u_tile;           // m
uniform float u_margin;         // share of the tile around it that the target covers on each side
uniform float u_max_intensity;

vec2 offset_at(ivec2 k) { return texelFetch(u_offsets, (k + u_grid) % u_grid, 0).xy; }

vec2 pos_at(ivec2 k) { return vec2(k) * u_spacing + offset_at(k); }

float tri_area(vec2 a, vec2 b, vec2 c) { vec2 u = b - a, v = c - a; return 0.5 * abs(u.x * v.y - u.y * v.x); }

void main() {
    ivec2 k = in_cell;
    // Area after: the unsigned areas of the 8 triangles of the 4 cells around the vertex. Unsigned
    // per triangle, so cells folded past the focus do not cancel their neighbours (a central
    // difference would, and put a false peak where the light is not concentrated).
    vec2 p[9];
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i) p[j * 3 + i] = pos_at(k + ivec2(i - 1, j - 1));
    float after = 0.0;
    for (int j = 0; j < 2; ++j)
        for (int i = 0; i < 2; ++i) {
            int c = j * 3 + i;  // cell corners c, c+1, c+4, c+3 (the mesh's diagonal c -> c+4)
            after += tri_area(p[c], p[c + 1], p[c + 4]) + tri_area(p[c], p[c + 4], p[c + 3]);
        }
    float before = 4.0 * u_spacing * u_spacing;
    v_intensity = before / max(after, before / u_max_intensity);
    vec2 pos = p[4] / u_tile;                                    // caustic uv, may leave [0, 1]
    gl_Position = vec4((pos + u_margin) / (1.0 + 2.0 * u_margin) * 2.0 - 1.0, 0.0, 1.0);
}
