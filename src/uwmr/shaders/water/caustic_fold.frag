// Caustic map, step 3: fold the light that left the tile back onto the opposite side, so the map
// repeats (the triangles were drawn into a target one margin larger on every side).
out float f_light;
uniform sampler2D u_big;
uniform int u_res, u_margin;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) + u_margin;
    int big = u_res + 2 * u_margin;
    float sum = 0.0;
    for (int b = -1; b <= 1; ++b)
        for (int a = -1; a <= 1; ++a) {
            ivec2 q = p + ivec2(a, b) * u_res;
            if (all(greaterThanEqual(q, ivec2(0))) && all(lessThan(q, ivec2(big))))
                sum += texelFetch(u_big, q, 0).r;
        }
    f_light = sum;
}
