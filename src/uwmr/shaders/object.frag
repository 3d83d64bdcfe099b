// Objects with glTF metallic-roughness materials, lit by the IBL of the frame and the detected sun
// (MR360, paper §3.1), or by a constant ambient in the naive mode (the paper's study baseline).
#include "lib/common.glsl"
#include "lib/lighting.glsl"
#include "lib/caustics.glsl"
#include "lib/fog.glsl"

in vec3 v_world;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv;
#if VERTEX_COLORS == 1
in vec4 v_color;   // glTF COLOR_0 (linear), multiplies the base colour
#endif
out vec4 f_color;

uniform vec3 u_cam_pos;
#if ODS == 1
in vec3 v_eye;     // the ODS eye of this point (an equirect stereo eye)
#define EYE_POS v_eye
#else
#define EYE_POS u_cam_pos
#endif
uniform vec4 u_base_color;
uniform float u_metallic, u_roughness;
uniform sampler2D u_base_tex, u_mr_tex, u_normal_tex;
uniform int u_has_base_tex, u_has_mr_tex, u_has_normal_tex;
uniform int u_alpha_mask;
uniform float u_alpha_cutoff;
uniform vec3 u_emissive;            // glTF emissiveFactor (linear), light the surface gives off
uniform sampler2D u_emissive_tex;   // sRGB, multiplies u_emissive (EMISSIVE_TEX)
// Compile-time flags (uwmr.gl.shaders.Variants): NAIVE, CAUSTICS_ON, FOG_ON, SHADOWS_ON,
// EMISSIVE_TEX, SKINNED, VERTEX_COLORS and ODS (the vertex stage).
uniform float u_naive_ambient;
uniform sampler2D u_specular;   // radiance of the frame (linear, with mips) for glossy reflections
uniform float u_specular_lods;
uniform float u_caustic_intensity;  // caustics.intensity: 0 none, 1 the map as rendered

float ggx_d(float ndh, float a) {
    float a2 = a * a;
    float d = ndh * ndh * (a2 - 1.0) + 1.0;
    return a2 / (PI * d * d);
}

float smith_g(float ndv, float ndl, float a) {
    float k = a * 0.5;
    return (ndv / (ndv * (1.0 - k) + k)) * (ndl / (ndl * (1.0 - k) + k));
}

void main() {
    vec4 base = u_base_color;
    if (u_has_base_tex == 1) {
        vec4 t = texture(u_base_tex, v_uv);  // sRGB texture: decoded to linear by the sampler
        base *= t;
    }
#if VERTEX_COLORS == 1
    base *= v_color;
#endif
    // Alpha is tested at the full-resolution level: averaged mips would erode a MASK texture's
    // UV islands (the demo fish's cutoff is 1.0) and punch holes in distant objects.
    if (u_alpha_mask == 1) {
        float a = u_base_color.a * (u_has_base_tex == 1 ? textureLod(u_base_tex, v_uv, 0.0).a : 1.0);
#if VERTEX_COLORS == 1
        a *= v_color.a;
#endif
        if (a < u_alpha_cutoff) discard;
    }

    float rough = u_roughness, metal = u_metallic;
    if (u_has_mr_tex == 1) {
        vec4 mr = texture(u_mr_tex, v_uv);
        rough *= mr.g;
        metal *= mr.b;
    }
    rough = clamp(rough, 0.03, 1.0);

    vec3 n = normalize(v_normal);
    vec3 v = normalize(EYE_POS - v_world);
    if (!gl_FrontFacing) n = -n;  // double-sided materials show their back faces lit correctly
    if (u_has_normal_tex == 1) {
        vec3 t = normalize(v_tangent.xyz - n * dot(n, v_tangent.xyz));
        vec3 b = cross(n, t) * v_tangent.w * (gl_FrontFacing ? 1.0 : -1.0);
        vec3 tn = texture(u_normal_tex, v_uv).xyz * 2.0 - 1.0;
        n = normalize(mat3(t, b, n) * tn);
    }

    vec3 emissive = u_emissive;
#if EMISSIVE_TEX == 1
    emissive *= texture(u_emissive_tex, v_uv).rgb;
#endif

#if NAIVE == 1
    f_color = vec4(base.rgb * u_naive_ambient + emissive, 1.0);
    return;
#endif

    float ndv = max(dot(n, v), 1e-4);
    vec3 f0 = mix(vec3(0.04), base.rgb, metal);
    // Fresnel with roughness (Fdez-Aguera / Unity's approximation) weights specular against diffuse,
    // so a uniform environment of radiance c shows as c on any white dielectric.
    vec3 f = f0 + (max(vec3(1.0 - rough), f0) - f0) * pow(1.0 - ndv, 5.0);
    vec3 kd = (1.0 - f) * (1.0 - metal);

    vec3 diffuse = kd * base.rgb * sh_irradiance(n) / PI * u_ambient;
    vec3 r = reflect(-v, n);
    vec3 spec_env = textureLod(u_specular, dir_to_equirect(r), rough * u_specular_lods).rgb;
    vec3 color = diffuse + f * spec_env * u_ambient;

    float ndl = dot(n, u_sun_dir);
    if (ndl > 0.0 && any(greaterThan(u_sun_irradiance, vec3(0.0)))) {
        float vis = sun_visibility(v_world, 0.004);
        vec3 h = normalize(u_sun_dir + v);
        float a = rough * rough;
        vec3 fs = f0 + (1.0 - f0) * pow(1.0 - max(dot(h, v), 0.0), 5.0);
        vec3 spec = ggx_d(max(dot(n, h), 0.0), a) * smith_g(ndv, ndl, a) * fs / (4.0 * ndv * ndl);
        vec3 brdf = (1.0 - fs) * (1.0 - metal) * base.rgb / PI + spec;
        // Caustics modulate the sun's direct light only (§3.2), so faces turned away from the light
        // (ndl <= 0) and shadowed parts get none.
        float caustic = 1.0;
#if CAUSTICS_ON == 1
        caustic = max(1.0 + u_caustic_intensity * (caustic_at(v_world) - 1.0), 0.0);
#endif
        color += brdf * u_sun_irradiance * ndl * vis * caustic;
    }
    color += emissive;
#if FOG_ON == 1
    color = apply_fog(color, v_world - EYE_POS);  // lib/fog.glsl
#endif
    f_color = vec4(color, 1.0);
}
