// Caustic map, step 4: divide by the map's mean (its coarsest mip level). Per-vertex intensities
// (Ernst et al.) conserve the light only approximately (1-3 % off on coarse grids); the flux through
// one tile of wavy water is the flux through flat water, so the mean is pinned to 1.
out float f_light;
uniform sampler2D u_folded;
uniform float u_top_lod;
void main() {
    float mean = textureLod(u_folded, vec2(0.5), u_top_lod).r;
    f_light = texelFetch(u_folded, ivec2(gl_FragCoord.xy), 0).r / max(mean, 1e-6);
}
