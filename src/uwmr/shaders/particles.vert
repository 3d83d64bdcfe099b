// Particulates (paper §3.2): "a few slowly moving particles" that "fade in and out over time".
// One camera-facing square (two triangles, 6 vertices) per particle, from gl_VertexID alone.
// Position, fade and hash are uwmr.render.particles.particle_state line for line: keep them equal.
#include "lib/common.glsl"
#include "lib/lighting.glsl"
#if ODS == 1
#include "lib/ods.glsl"
#endif

uniform mat4 u_view_proj;
uniform vec3 u_cam_pos;      // centre of the spawn box (the camera, the origin)
uniform uint u_seed;         // output.seed
uniform int u_cycle_base;    // floor(t / lifetime), split off in double precision on the CPU
uniform float u_phase;       // fract(t / lifetime)
uniform float u_lifetime;    // s
uniform float u_speed;       // m/s
uniform float u_size;        // particle diameter, m
uniform float u_box;         // spawn box half-size R, m
uniform float u_vertical;    // largest vertical / horizontal drift ratio
uniform float u_tan_half_y;  // tan(fov_y / 2)
uniform vec2 u_viewport;     // pixels
uniform vec2 u_sprite_px;    // drawn sprite side limits (min, max), pixels
uniform float u_albedo;
uniform vec3 u_current;      // manual: a common drift added to every particle's, m/s
uniform vec3 u_tint;         // manual: particles.color x particles.brightness
// Auto mode (issue 26, particles.AutoParticles): on a shell of radii u_radii, drifting in angle.
uniform int u_auto;
uniform vec2 u_drift;        // [right, up] rad/s
uniform float u_spread;      // relative speed spread
uniform vec3 u_color;        // linear RGB added at a particle's centre at full fade
uniform vec2 u_radii;        // m
uniform float u_fade;        // alpha = min(1, u_fade sin(pi age))^2
uniform float u_max_lat;     // rad

out vec2 v_corner;           // [-1, 1]^2 across the sprite
flat out vec3 v_color;       // linear radiance x fade x coverage

// Hash keys, as KEY_* in particles.py.
const uint KEY_PHASE = 0u, KEY_X = 1u, KEY_Y = 2u, KEY_Z = 3u, KEY_HEADING = 4u, KEY_RISE = 5u;

// lowbias32 (C. Wellons, "hash prospector"); uint arithmetic wraps mod 2^32 as np.uint32 does.
uint lowbias32(uint x) {
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return x;
}

uint particle_hash(uint i, uint cycle, uint key) {
    return lowbias32(lowbias32(lowbias32(lowbias32(u_seed) + i) + cycle) + key);
}

// Top 24 bits: exactly representable in float32, so CPU and GPU agree bit for bit.
float unit_float(uint h) { return float(h >> 8) * (1.0 / 16777216.0); }

const vec2 CORNERS[6] = vec2[6](vec2(-1.0, -1.0), vec2(1.0, -1.0), vec2(-1.0, 1.0),
                                vec2(-1.0, 1.0), vec2(1.0, -1.0), vec2(1.0, 1.0));

void main() {
    uint i = uint(gl_VertexID / 6);
    v_corner = CORNERS[gl_VertexID % 6];

    // Life cycle: each particle is offset by its own phase so they fade at different times.
    float s = u_phase + unit_float(particle_hash(i, 0u, KEY_PHASE));
    float whole = floor(s);
    float age = s - whole;
    uint cycle = uint(u_cycle_base + int(whole));  // bit pattern kept for negative cycles

    vec3 pos;
    float alpha;
    float size = u_size;
    if (u_auto != 0) {
        // particles._auto_state: uniform directions, uniform in volume, the same angle each.
        float lon0 = 2.0 * PI * unit_float(particle_hash(i, cycle, KEY_X)) - PI;
        float lat0 = asin(2.0 * unit_float(particle_hash(i, cycle, KEY_Y)) - 1.0);
        float r03 = u_radii.x * u_radii.x * u_radii.x, r13 = u_radii.y * u_radii.y * u_radii.y;
        float r = pow(r03 + unit_float(particle_hash(i, cycle, KEY_Z)) * (r13 - r03), 1.0 / 3.0);
        float k = 1.0 + u_spread * sqrt(3.0) * (2.0 * unit_float(particle_hash(i, cycle, KEY_RISE)) - 1.0);
        float tau = (age - 0.5) * u_lifetime;
        float lat = clamp(lat0 + u_drift.y * k * tau, -u_max_lat, u_max_lat);
        float lon = lon0 + u_drift.x * k * tau / cos(lat0);
        pos = u_cam_pos + r * vec3(sin(lon) * cos(lat), sin(lat), -cos(lon) * cos(lat));
        float f = min(1.0, u_fade * sin(PI * age));
        alpha = f * f;
        size = u_size * r;  // u_size is the sprite's angle (rad): every particle subtends it
    } else {
        // Reborn each cycle somewhere in the box around the camera, drifting slowly, mostly sideways.
        vec3 spawn = u_box * (2.0 * vec3(unit_float(particle_hash(i, cycle, KEY_X)),
                                         unit_float(particle_hash(i, cycle, KEY_Y)),
                                         unit_float(particle_hash(i, cycle, KEY_Z))) - 1.0);
        float heading = 2.0 * PI * unit_float(particle_hash(i, cycle, KEY_HEADING));
        float rise = u_vertical * (2.0 * unit_float(particle_hash(i, cycle, KEY_RISE)) - 1.0);
        vec3 velocity = u_speed * normalize(vec3(cos(heading), rise, sin(heading))) + u_current;
        pos = u_cam_pos + spawn + velocity * (age * u_lifetime);
        float s_fade = sin(PI * age);
        alpha = s_fade * s_fade;  // 0 at birth and death: the rebirth jump is invisible
    }

#if ODS == 1
    pos -= ods_eye(pos - u_cam_pos);  // an equirect stereo eye: where its own ODS ray sees it
#endif
    vec4 clip = u_view_proj * vec4(pos, 1.0);
    if (alpha <= 0.0 || clip.w <= 0.0) {
        gl_Position = vec4(2.0, 2.0, 2.0, 1.0);  // all six corners equal: nothing is rasterised
        v_color = vec3(0.0);
        return;
    }

    // Diameter in metres projected at the particle's depth; a sub-MIN sprite keeps its light.
    float px = size * u_viewport.y / (2.0 * u_tan_half_y * clip.w);
    float drawn = clamp(px, u_sprite_px.x, u_sprite_px.y);
    float coverage = min(1.0, (px / drawn) * (px / drawn));

    // Lit by IBL only (paper §3.2): an isotropic speck sees the sphere-averaged irradiance, the L0
    // term u_sh[0]; Lambertian radiance = albedo / pi x E, scaled by lighting.ambient_intensity.
    vec3 radiance = u_auto != 0 ? u_color : u_albedo / PI * max(u_sh[0], vec3(0.0)) * u_ambient * u_tint;
    v_color = radiance * (alpha * coverage);

    // Half a sprite side in NDC is drawn / viewport (a pixel spans 2 / viewport); x w for clip.
    clip.xy += v_corner * (drawn / u_viewport) * clip.w;
    gl_Position = clip;
}
