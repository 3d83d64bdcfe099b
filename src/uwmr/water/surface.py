"""The GPU water pass: the Gerstner surface (eq. 1) rendered every frame to a height + normal
texture that tiles seamlessly (paper §3.2; the numpy reference is :func:`.gerstner.height_field`)."""

from __future__ import annotations

import math

import numpy as np

from ..render import shaders
from ..render.gl_utils import LINEAR, set_uniform
from .detail import DETAIL_SLOPE, detail_offsets, detail_repeats, detail_slopes
from .gerstner import make_waves

__all__ = ["WaterPass", "TILE_FRACTION", "tile_band", "rest_iterations"]

#: Share of the computed span the texture keeps (§3.2: "only use 90 % of the pixels").
TILE_FRACTION = 0.9
MAX_WAVES = 16


def tile_band(resolution: int) -> int:
    """Texels of the cross-fade band for a texture of ``resolution`` (as ``height_field``)."""
    return min(int(round(resolution * (1.0 / TILE_FRACTION - 1.0))), resolution - 1)


def rest_iterations(waves) -> int:
    """Newton steps that find the rest position under each texel (the world-sampled surface).

    Newton converges quadratically from the texel's own position while the surface is far from
    folding (``b = sum Q w A`` well below 1; 0.4 with the default waves): two steps leave an error
    of about 1e-6 m. Closer to folding it needs more. Sine waves (Q = 0) need none.
    """
    b = sum(w.steepness * w.wavenumber * w.amplitude for w in waves)
    if b <= 0.0:
        return 0
    return 2 if b < 0.5 else 3 if b < 0.8 else 6


class WaterPass:
    """Renders the water surface of ``scene.water`` at time ``t`` into :attr:`tex`.

    :attr:`tex` is ``resolution``² RGBA32F, repeating: xyz the unit normal, w the height (m) above
    the mean surface; texel ``[j, i]`` lies above world ``x = (i + .5) L / N``, ``z = (j + .5) L / N``.
    """

    #: Run once per frame by the render schedule (uwmr.render.passes.FRAME), before any camera.
    name, stage = "water", "frame"

    def __init__(self, ctx, resolution: int):
        self.ctx = ctx
        self.prog = shaders.program(ctx, "fullscreen.vert", "water/surface.frag")
        self.vao = ctx.vertex_array(self.prog, [])
        slopes = detail_slopes(128)
        self.detail = ctx.texture((128, 128), 2, slopes.tobytes(), dtype="f4")
        self.detail.filter = (LINEAR, LINEAR)
        self.detail.repeat_x = self.detail.repeat_y = True
        self._waves_key = None
        self.resolution = 0
        self.resize(resolution)

    def resize(self, resolution: int) -> None:
        if resolution == self.resolution:
            return
        if self.resolution:
            self.fbo.release()
            self.tex.release()
        self.resolution = resolution
        self.tex = self.ctx.texture((resolution, resolution), 4, dtype="f4")
        self.tex.filter = (LINEAR, LINEAR)
        self.tex.repeat_x = self.tex.repeat_y = True
        self.fbo = self.ctx.framebuffer([self.tex])

    def waves(self, water):
        key = (water.seed, water.amplitude, water.wavelength, water.steepness, water.speed,
               water.direction, water.alignment)
        if key != self._waves_key:
            self._waves = make_waves(water)
            self._waves_key = key
        return self._waves

    def enabled(self, frame) -> bool:
        """Drawn when the frame needs the water and it is due (``caustics.update_every``)."""
        return frame.effects.water and frame.water_due

    def render(self, frame, targets) -> None:
        """The frame's water (at ``frame.water_t``) into ``targets.water``."""
        targets.water = self.draw(frame.scene.water, frame.water_t)

    def draw(self, water, t: float):
        """Render the surface of ``water`` (a ``WaterParams``) at time ``t``; returns :attr:`tex`."""
        self.resize(water.resolution)
        waves = self.waves(water)[:MAX_WAVES]
        n = len(waves)
        pad = MAX_WAVES - n
        p = self.prog
        set_uniform(p, "u_count", n)
        p["u_dir"].write(np.array([w.direction for w in waves] + [(1.0, 0.0)] * pad, "f4").tobytes())
        for name, values in (("u_k", [w.wavenumber for w in waves]),
                             ("u_amp", [w.amplitude for w in waves]),
                             ("u_q", [w.steepness for w in waves]),
                             ("u_phase", [math.fmod(w.phi * t, 2 * math.pi) for w in waves])):
            if name in p:
                p[name].write(np.array(values + [0.0] * pad, "f4").tobytes())
        res = self.resolution
        set_uniform(p, "u_texel", water.tile_size / res)
        set_uniform(p, "u_res", res)
        set_uniform(p, "u_band", tile_band(res))
        set_uniform(p, "u_iterations", rest_iterations(waves))
        reps = detail_repeats(water.detail_scale)
        set_uniform(p, "u_detail_repeats", float(reps))
        set_uniform(p, "u_detail_slope", water.detail_strength * DETAIL_SLOPE)
        if "u_detail_off" in p:
            off = detail_offsets(water.direction, water.speed, t, water.tile_size, reps)
            p["u_detail_off"].write(off.astype("f4").tobytes())
        self.detail.use(0)
        set_uniform(p, "u_detail", 0)
        self.fbo.use()
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        self.vao.render(vertices=3)
        return self.tex

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """The last render as numpy: height ``(N, N)`` and normals ``(N, N, 3)`` float32, rows = z."""
        n = self.resolution
        data = np.frombuffer(self.fbo.read(components=4, dtype="f4"), np.float32).reshape(n, n, 4)
        return data[..., 3].copy(), data[..., :3].copy()

    def release(self) -> None:
        for o in (self.vao, self.prog, self.fbo, self.tex, self.detail):
            o.release()
