"""The caustic map (paper §3.2, caustic triangles [39], Ernst et al. [5], Shah et al. [31]).

A ``grid``² grid of light rays starts at the water surface, each refracted by the surface normal
(η = 1/1.33) and followed down to a receiver plane ``caustics.focus_depth`` below the surface. The
grid's cells become triangles whose vertices carry the intensity *area before / area after*
(per vertex, from the neighbouring rays, as Ernst et al., so the map is smooth rather than
blocky per triangle); drawn with additive blending into a repeating map, they give the light
gathered at each point relative to flat water: flat water gives 1 everywhere and the mean stays
≈ 1 (light is moved, not created; the map is divided by its mean, as per-vertex intensities
conserve the light only to 1-3 %).

**One mapping from world to caustic uv**, shared by the map, the objects and the god rays
(ARCHITECTURE items 4, 6, 9): the map's coordinate of a point is where the *unrefracted* ray through it
enters the surface, i.e. the point moved along the light direction ``l`` (towards the light) up to
the surface plane ``y = water.depth``, divided by ``water.tile_size``::

    uv(P) = (P.xz + l.xz (depth - P.y) / l.y) / tile_size

The map stores the light at the receiver relative to that flat-water ray, so a ray from surface
point ``x`` lands at map coordinate ``x + offset(x)`` with
``offset = t.xz (D + h) / -t.y - t0.xz D / -t0.y`` (``t``: refracted direction through the wavy
normal, ``t0 = -l``: the direction through flat water, ``h``: the surface height there).

**Light direction.** The detected sun is seen *under water*, so it is already the refracted
direction through flat water. The direction in air is found by inverting Snell's law; a sun lower
than the critical angle (48.6° from the zenith under water) has no direction in air, so the light
of the caustics is limited to :data:`MAX_ZENITH` from the zenith (ARCHITECTURE: "the light travels
downward along the detected sun direction").
"""

from __future__ import annotations

import math

import numpy as np

from ..gl import shaders
from ..gl.utils import LINEAR, LINEAR_MIPMAP_LINEAR, set_uniform

__all__ = ["ETA", "MAX_ZENITH", "MAX_INTENSITY", "refract", "caustic_light", "caustic_uv",
           "caustic_offsets", "vertex_intensity", "CausticPass"]

#: Relative index of refraction air -> water (§3.2).
ETA = 1.0 / 1.33
#: Largest zenith angle of the caustics' light under water (just inside the critical angle).
MAX_ZENITH = math.degrees(math.asin(ETA)) - 0.6
#: Cap on one vertex's intensity: at a focus the area ratio diverges.
MAX_INTENSITY = 40.0
#: Share of the tile on each side that rays may leave the tile by and still be wrapped back.
MARGIN = 0.125


def refract(incident, normal, eta: float):
    """GLSL's ``refract``: unit ``incident`` through unit ``normal`` (facing it); 0 on total reflection."""
    i = np.asarray(incident, np.float64)
    n = np.asarray(normal, np.float64)
    d = np.sum(n * i, axis=-1, keepdims=True)
    k = 1.0 - eta * eta * (1.0 - d * d)
    t = eta * i - (eta * d + np.sqrt(np.maximum(k, 0.0))) * n
    return np.where(k < 0.0, 0.0, t)


def caustic_light(sun_dir) -> tuple[np.ndarray, np.ndarray]:
    """The caustics' light: (direction towards it under water, direction of travel in air).

    ``sun_dir`` points towards the detected sun (under water). It is tilted up to at most
    :data:`MAX_ZENITH` from the zenith; a sun at or below the horizon gives light from straight up.
    """
    s = np.asarray(sun_dir, np.float64)
    n = np.linalg.norm(s)
    if n < 1e-9 or s[1] / n <= 1e-6:
        s = np.array([0.0, 1.0, 0.0])
    else:
        s = s / n
    zen = math.acos(min(1.0, s[1]))
    if zen > math.radians(MAX_ZENITH):
        h = math.hypot(s[0], s[2])
        z = math.radians(MAX_ZENITH)
        s = np.array([s[0] / h * math.sin(z), math.cos(z), s[2] / h * math.sin(z)])
    air = refract(s, np.array([0.0, -1.0, 0.0]), 1.0 / ETA)  # reverse the path: water -> air
    return s, -air / np.linalg.norm(air)


def caustic_uv(points, light, water_depth: float, tile_size: float) -> np.ndarray:
    """World points ``(..., 3)`` -> caustic map uv ``(..., 2)`` (not wrapped; the map repeats)."""
    p = np.asarray(points, np.float64)
    l = np.asarray(light, np.float64)
    s = (water_depth - p[..., 1:2]) / l[1]
    return (p[..., [0, 2]] + l[[0, 2]] * s) / tile_size


def caustic_offsets(normals, heights, light, air, focus_depth: float, max_offset: float) -> np.ndarray:
    """Map offset ``(..., 2)`` (m) of the refracted ray from each surface point (see module doc)."""
    t = refract(air, normals, ETA)
    t0 = -np.asarray(light, np.float64)
    d = float(focus_depth)
    off = t[..., [0, 2]] * ((d + np.asarray(heights)[..., None]) / -t[..., 1:2]) \
        - t0[[0, 2]] * (d / -t0[1])
    return np.clip(off, -max_offset, max_offset)


def _tri_area(a, b, c):
    u, v = b - a, c - a
    return 0.5 * np.abs(u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0])


def vertex_intensity(offsets, spacing: float) -> np.ndarray:
    """Per-vertex intensity *area before / area after* of a periodic ``(G, G, 2)`` offset grid.

    Rows follow z, columns x; vertex ``[j, i]`` lands at ``(i, j) spacing + offset``. The area
    after is the sum of the *unsigned* areas of the eight mesh triangles in the four cells around
    the vertex (unsigned per triangle, so cells folded past a focus add up instead of cancelling);
    before, ``(2 spacing)²``. Capped at :data:`MAX_INTENSITY`. The caustic mesh shader computes
    the same.
    """
    o = np.asarray(offsets, np.float64)
    g = o.shape[0]
    jj, ii = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")

    def pos(di, dj):
        q = np.roll(np.roll(o, -dj, axis=0), -di, axis=1).copy()
        q[..., 0] += (ii + di) * spacing
        q[..., 1] += (jj + dj) * spacing
        return q

    p = {(di, dj): pos(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)}
    after = np.zeros(o.shape[:2])
    for cj in (-1, 0):
        for ci in (-1, 0):
            a, b = p[(ci, cj)], p[(ci + 1, cj)]
            c, d = p[(ci + 1, cj + 1)], p[(ci, cj + 1)]
            after += _tri_area(a, b, c) + _tri_area(a, c, d)
    before = 4.0 * spacing * spacing
    return before / np.maximum(after, before / MAX_INTENSITY)


class CausticPass:
    """Renders the repeating caustic map (:attr:`tex`, ``resolution``², one float channel)."""

    #: Run once per frame by the render schedule (uwmr.render.passes.FRAME), after the water.
    name, stage = "caustics", "frame"

    def __init__(self, ctx, resolution: int, grid: int):
        self.ctx = ctx
        self.offset_prog = shaders.program(ctx, "fullscreen.vert", "water/caustic_offsets.frag")
        self.offset_vao = ctx.vertex_array(self.offset_prog, [])
        self.mesh_prog = shaders.program(ctx, "water/caustic_mesh.vert", "water/caustic_mesh.frag")
        self.fold_prog = shaders.program(ctx, "fullscreen.vert", "water/caustic_fold.frag")
        self.fold_vao = ctx.vertex_array(self.fold_prog, [])
        self.norm_prog = shaders.program(ctx, "fullscreen.vert", "water/caustic_normalize.frag")
        self.norm_vao = ctx.vertex_array(self.norm_prog, [])
        self.resolution = self.grid = 0
        self.resize(resolution, grid)

    def resize(self, resolution: int, grid: int) -> None:
        ctx = self.ctx
        if grid != self.grid:
            if self.grid:
                for o in (self.mesh_vao, self.cells, self.indices, self.offset_fbo, self.offset_tex):
                    o.release()
            self.grid = grid
            k = np.arange(grid + 1, dtype=np.int32)
            ii, jj = np.meshgrid(k, k, indexing="xy")
            self.cells = ctx.buffer(np.stack([ii, jj], -1).astype("i4").tobytes())
            v = (jj[:-1, :-1] * (grid + 1) + ii[:-1, :-1]).ravel()
            quads = np.stack([v, v + 1, v + grid + 2, v, v + grid + 2, v + grid + 1], -1)
            self.indices = ctx.buffer(quads.astype("i4").tobytes())
            self.mesh_vao = ctx.vertex_array(self.mesh_prog, [(self.cells, "2i", "in_cell")],
                                             index_buffer=self.indices, index_element_size=4)
            self.offset_tex = ctx.texture((grid, grid), 2, dtype="f4")
            self.offset_fbo = ctx.framebuffer([self.offset_tex])
        if resolution != self.resolution:
            if self.resolution:
                for o in (self.big_fbo, self.big_tex, self.fold_fbo, self.fold_tex, self.fbo, self.tex):
                    o.release()
            self.resolution = resolution
            self.margin = int(math.ceil(resolution * MARGIN))
            big = resolution + 2 * self.margin
            self.big_tex = ctx.texture((big, big), 1, dtype="f4")
            self.big_fbo = ctx.framebuffer([self.big_tex])
            self.fold_tex = ctx.texture((resolution, resolution), 1, dtype="f4")
            self.fold_fbo = ctx.framebuffer([self.fold_tex])
            self.tex = ctx.texture((resolution, resolution), 1, dtype="f4")
            self.tex.repeat_x = self.tex.repeat_y = True
            self.fbo = ctx.framebuffer([self.tex])

    def enabled(self, frame) -> bool:
        return frame.effects.water

    def render(self, frame, targets) -> None:
        """Redraw the map from ``targets.water`` when the water is due; the frame's caustics and god
        rays read it with the light direction it was made with (``frame.caustic_light``)."""
        if frame.water_due:
            self.draw(targets.water, frame.scene.water, frame.scene.caustics, frame.sun_dir)
        frame.caustic_light = self.light

    def draw(self, water_tex, water, caustics, sun_dir, normalize: bool = True):
        """Render the map for the water texture, ``water``/``caustics`` params and the sun; -> tex.

        ``normalize=False`` leaves the raw sum of the caustic triangles (to measure how well the
        per-vertex intensities conserve the light).
        """
        ctx = self.ctx
        self.resize(caustics.resolution, caustics.grid)
        light, air = caustic_light(sun_dir)
        L, G, R, M = water.tile_size, self.grid, self.resolution, self.margin
        ctx.disable(ctx.DEPTH_TEST | ctx.CULL_FACE | ctx.BLEND)

        p = self.offset_prog
        water_tex.use(0)
        set_uniform(p, "u_water", 0)
        set_uniform(p, "u_grid", G)
        set_uniform(p, "u_light", light)
        set_uniform(p, "u_air", air)
        set_uniform(p, "u_focus", caustics.focus_depth)
        set_uniform(p, "u_max_offset", 0.95 * M / R * L)
        set_uniform(p, "u_eta", ETA)
        self.offset_fbo.use()
        self.offset_vao.render(vertices=3)

        p = self.mesh_prog
        self.offset_tex.use(0)
        set_uniform(p, "u_offsets", 0)
        set_uniform(p, "u_grid", G)
        set_uniform(p, "u_spacing", L / G)
        set_uniform(p, "u_tile", L)
        set_uniform(p, "u_margin", M / R)
        set_uniform(p, "u_max_intensity", MAX_INTENSITY)
        self.big_fbo.use()
        self.big_fbo.clear(0.0, 0.0, 0.0, 0.0)
        ctx.enable(ctx.BLEND)
        ctx.blend_func = ctx.ONE, ctx.ONE
        self.mesh_vao.render()
        ctx.blend_func = ctx.SRC_ALPHA, ctx.ONE_MINUS_SRC_ALPHA
        ctx.disable(ctx.BLEND)

        p = self.fold_prog
        self.big_tex.use(0)
        set_uniform(p, "u_big", 0)
        set_uniform(p, "u_res", R)
        set_uniform(p, "u_margin", M)
        self.fold_fbo.use() if normalize else self.fbo.use()
        self.fold_vao.render(vertices=3)
        if normalize:
            self.fold_tex.build_mipmaps()
            p = self.norm_prog
            self.fold_tex.use(0)
            set_uniform(p, "u_folded", 0)
            set_uniform(p, "u_top_lod", float(math.floor(math.log2(R))))
            self.fbo.use()
            self.norm_vao.render(vertices=3)
        self.tex.build_mipmaps()
        self.tex.filter = (LINEAR_MIPMAP_LINEAR, LINEAR)
        self.light = light
        return self.tex

    def read(self) -> np.ndarray:
        """The last map as ``(R, R)`` float32; rows follow world z, columns x."""
        R = self.resolution
        return np.frombuffer(self.fbo.read(components=1, dtype="f4"), np.float32).reshape(R, R).copy()

    def read_offsets(self) -> np.ndarray:
        G = self.grid
        return np.frombuffer(self.offset_fbo.read(components=2, dtype="f4"), np.float32).reshape(G, G, 2).copy()

    def release(self) -> None:
        for o in (self.offset_vao, self.offset_prog, self.offset_fbo, self.offset_tex, self.mesh_vao,
                  self.cells, self.indices, self.mesh_prog, self.fold_vao, self.fold_prog,
                  self.norm_vao, self.norm_prog, self.big_fbo, self.big_tex, self.fold_fbo,
                  self.fold_tex, self.fbo, self.tex):
            o.release()
