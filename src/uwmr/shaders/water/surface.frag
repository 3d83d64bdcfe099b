// Water surface pass (paper §3.2, eq. 1): height and normal of the Gerstner waves at every texel of
// a seamlessly tiling texture, plus two scrolling detail normal maps. Mirrors
// uwmr.water.gerstner.height_field (sampling "world", normals "exact"), which the tests compare.
#define MAX_WAVES 16

out vec4 f_out;   // xyz: unit normal (world), w: height above the mean surface (m)

uniform int u_count;
uniform vec2 u_dir[MAX_WAVES];     // unit direction of travel (x, z)
uniform float u_k[MAX_WAVES];      // wavenumber 2 pi / wavelength
uniform float u_amp[MAX_WAVES];
uniform float u_q[MAX_WAVES];
uniform float u_phase[MAX_WAVES];  // phi t mod 2 pi, from float64 on the CPU (precision at large t)
uniform float u_texel;             // tile size / resolution (m)
uniform int u_res, u_band;         // texture size N, cross-fade band B (the 10 % of §3.2)
uniform int u_iterations;          // Newton steps inverting the horizontal displacement
uniform sampler2D u_detail;        // periodic detail slopes (dh/du, dh/dv), unit RMS
uniform vec2 u_detail_off[2];      // scroll offsets of the two maps (map uv)
uniform float u_detail_repeats;    // maps per tile
uniform float u_detail_slope;      // detail_strength x DETAIL_SLOPE

// Height and (unnormalised, exact) normal of the surface point above world position xz. The rest
// position p under xz solves p + H(p) = xz (H: eq. 1's horizontal displacement); Newton steps use
// the Jacobian I - M, M = sum Q w A sin(theta) D D^T, from the same sums as the normal, so each step
// costs one evaluation of the waves (llvmpipe spends its time in sin/cos).
vec4 surface(vec2 xz) {
    vec2 p = xz;
    for (int it = 0; ; ++it) {
        vec2 hor = vec2(0.0);
        float h = 0.0, sa = 0.0, sb = 0.0, sc = 0.0, ex = 0.0, ez = 0.0;
        for (int i = 0; i < u_count; ++i) {
            float th = u_k[i] * dot(u_dir[i], p) + u_phase[i];
            float s = sin(th), c = cos(th);
            vec2 d = u_dir[i];
            float wa = u_k[i] * u_amp[i];
            float qwas = u_q[i] * wa * s;
            hor += u_q[i] * u_amp[i] * d * c;
            h += u_amp[i] * s;
            sa += qwas * d.x * d.x;
            sb += qwas * d.x * d.y;
            sc += qwas * d.y * d.y;
            ex += wa * d.x * c;
            ez += wa * d.y * c;
        }
        if (it == u_iterations) {
            vec3 n = vec3(-ex + sc * ex - sb * ez, (1.0 - sa) * (1.0 - sc) - sb * sb,
                          -ez + sa * ez - sb * ex);
            return vec4(normalize(n), h);
        }
        vec2 f = p + hor - xz;
        float det = (1.0 - sa) * (1.0 - sc) - sb * sb;
        p -= vec2((1.0 - sc) * f.x + sb * f.y, sb * f.x + (1.0 - sa) * f.y) / max(det, 1e-3);
    }
}

void main() {
    ivec2 ij = ivec2(gl_FragCoord.xy);      // i along world x (columns), j along world z (rows)
    vec2 xz = (vec2(ij) + 0.5) * u_texel;
    float tile = float(u_res) * u_texel;
    // §3.2 tiling: texels in the first B columns/rows blend linearly with the samples one tile on.
    vec2 a = vec2(1.0);
    if (ij.x < u_band) a.x = float(ij.x) / float(u_band);
    if (ij.y < u_band) a.y = float(ij.y) / float(u_band);
    vec4 acc = vec4(0.0);
    for (int k = 0; k < 4; ++k) {
        vec2 shift = vec2(k & 1, k >> 1);
        float w = mix(a.x, 1.0 - a.x, shift.x) * mix(a.y, 1.0 - a.y, shift.y);
        if (w > 0.0) acc += w * surface(xz + shift * tile);
    }
    vec3 n = normalize(acc.xyz);
    float h = acc.w;

    if (u_detail_slope > 0.0) {
        vec2 uv = xz / tile * u_detail_repeats;
        vec2 s1 = texture(u_detail, uv + u_detail_off[0]).xy;
        vec2 s2 = texture(u_detail, vec2(uv.y, -uv.x) + u_detail_off[1]).xy;  // the second map turned 90°
        s2 = vec2(-s2.y, s2.x);
        vec2 slope = -n.xz / n.y + u_detail_slope * (s1 + s2);
        n = normalize(vec3(-slope.x, 1.0, -slope.y));
    }
    f_out = vec4(n, h);
}
