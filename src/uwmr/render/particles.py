"""Floating particulates: a few slowly drifting specks that fade in and out (paper §3.2).

The paper (Thompson et al., §3.2 "Particulates") adds "a few slowly moving particles" that "fade in
and out over time", "rendered using additive blending and are lit using IBL"; ARCHITECTURE pipeline
item 8 adds that they are depth-tested, so they pass in front of and behind the objects.

Model
-----
Particle ``i`` lives through endless cycles of ``lifetime`` seconds, shifted by a per-particle phase
offset so that they do not all blink together::

    s     = t / lifetime + offset_i          offset_i = U(seed, i, 0, KEY_PHASE) in [0, 1)
    cycle = floor(s),  age = s - cycle       (age in [0, 1): 0 at birth, 1 at death)
    spawn = camera + R * (2 U(seed, i, cycle, KEY_X..Z) - 1)     uniform in a box of half-size R
    v     = speed * normalize(cos a, VERTICAL_DRIFT * (2 U_rise - 1), sin a),  a = 2 pi U_heading
    pos   = spawn + v * age * lifetime
    alpha = sin(pi age)^2                    (0 at birth and death, 1 at mid-life, C1-smooth)

``U`` is an integer hash of ``(seed, i, cycle, key)`` mapped to ``[0, 1)``; a particle is reborn at
a fresh random place each cycle, at alpha 0, so the jump is invisible. Everything is a function of
``(seed, i, t)`` only (ARCHITECTURE: time is injected), and the hash (``lowbias32``, Chris Wellons'
"hash prospector") is written identically here in ``np.uint32`` arithmetic (which wraps) and in
``shaders/particles.vert`` in GLSL ``uint``, so the GPU reproduces :func:`particle_state`.

Every particle drifts at exactly ``speed``; it stays within ``R + speed * lifetime`` of the camera
on each axis. The camera sits at the world origin and only turns (ARCHITECTURE), so the box is fixed in
the world and the particles do not swim along with a turning head.

Lighting
--------
A particle is a tiny isotropic scatterer: its colour is the SH9 L0 term ``u_sh[0]`` (the
irradiance averaged over all orientations, so the mean light of the whole water column) times
``ALBEDO / pi`` times ``lighting.ambient_intensity``. L0 rather than ``sh_irradiance(n)`` with ``n``
towards the camera: a speck has no facing, and the L1/L2 terms would make particles change colour
as the viewer turns. The sun is not added (the paper lights them by IBL only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from ..gl import shaders
from ..gl.utils import set_uniform
from .ods import bind_ods
from .passes import CAMERA

#: Half-size R of the box around the camera that particles are spawned in, in metres. 4 m keeps
#: them within the few metres where specks are visible in murky water; the far ones are sub-pixel.
BOX_HALF_SIZE = 4.0
#: Diffuse albedo of a particle (pale sediment / plankton).
ALBEDO = 0.6
#: Largest vertical velocity component relative to the horizontal one: drift is mostly sideways.
VERTICAL_DRIFT = 0.3
#: Sprite size limits in pixels. Below MIN the sprite is drawn at MIN with its brightness scaled by
#: the covered area: a 1-px sprite samples its soft falloff at one arbitrary sub-pixel offset, so a
#: drifting speck would twinkle. MAX bounds the fill cost of a speck right in front of the lens.
MIN_SPRITE_PX = 2.0
MAX_SPRITE_PX = 64.0

#: Auto mode (issue 26): the shell particles are placed in (near, far radius, m), the fade's steepness
#: (alpha = min(1, FADE sin(pi age))^2: full brightness over most of a life, so the footage's
#: contrast is what shows) and the latitude a drifting particle stops at (deg).
AUTO_RADII = (1.0, BOX_HALF_SIZE)
AUTO_FADE = 4.0
AUTO_MAX_LATITUDE = 89.0
#: FWHM of the sprite profile (1 - r^2)^2 over its side: (1 - r^2)^2 = 1/2 at r^2 = 1 - 1/sqrt(2).
SPRITE_FWHM = math.sqrt(1.0 - 1.0 / math.sqrt(2.0))


@dataclass
class AutoParticles:
    """The virtual particles of ``particles.mode = auto`` (:mod:`uwmr.render.particle_match`).

    ``count`` particles spread uniformly over directions (uniform in volume between the radii
    :data:`AUTO_RADII`), each drawn ``angle`` radians across (its size in metres is ``angle`` times
    its distance, so every one subtends the same angle), moving at ``drift`` [right, up] rad/s
    along the sphere (right along its latitude circle) times ``1 + spread sqrt(3) (2U - 1)``, and
    adding ``color`` (linear RGB) at its centre at full fade."""

    count: int
    angle: float
    drift: tuple
    spread: float
    color: tuple


#: Hash keys: which random number of a particle (the same values are in particles.vert).
KEY_PHASE, KEY_X, KEY_Y, KEY_Z, KEY_HEADING, KEY_RISE = range(6)

_U32 = np.uint32


def lowbias32(x) -> np.ndarray:
    """The ``lowbias32`` integer hash on ``uint32`` (wraps mod 2**32 like GLSL ``uint``).

    Parameters
    ----------
    x : array_like
        Values, converted to ``numpy.uint32`` (negative integers wrap).

    Returns
    -------
    numpy.ndarray
        ``uint32`` hashes, the shape of ``x``.
    """
    x = np.atleast_1d(np.asarray(x)).astype(_U32)
    x = x ^ (x >> _U32(16))
    x = x * _U32(0x7FEB352D)
    x = x ^ (x >> _U32(15))
    x = x * _U32(0x846CA68B)
    return x ^ (x >> _U32(16))


def particle_hash(seed: int, index, cycle, key: int) -> np.ndarray:
    """The hash of one random number of particle ``index`` in its life ``cycle``.

    ``h = lowbias32(lowbias32(lowbias32(lowbias32(seed) + index) + cycle) + key)``, all ``uint32``.
    """
    h = lowbias32(_U32(seed & 0xFFFFFFFF))
    h = lowbias32(h + np.asarray(index).astype(_U32))
    h = lowbias32(h + np.asarray(cycle).astype(np.int64).astype(_U32))  # negative cycles wrap
    return lowbias32(h + _U32(key))


def hash_to_unit(h) -> np.ndarray:
    """A hash's top 24 bits as a float in ``[0, 1)``: exact in float32 and float64 alike."""
    return (np.asarray(h, _U32) >> _U32(8)).astype(np.float64) * (1.0 / 16777216.0)


def particle_clock(t: float, lifetime: float) -> tuple:
    """``(whole cycles, fraction)`` of ``t / lifetime``, split in double precision.

    The shader gets the two parts separately so that a long render keeps full float32 precision
    in the particles' age instead of losing it in a large ``t``.
    """
    s = float(t) / float(lifetime)
    base = math.floor(s)
    return int(base), s - base


def particle_state(params, seed: int, t: float, camera_pos=(0.0, 0.0, 0.0), auto=None) -> tuple:
    """Positions and fade of every particle at time ``t`` (the reference for particles.vert).

    Parameters
    ----------
    params : uwmr.scene.ParticlesParams
        ``count``, ``speed`` (m/s) and ``lifetime`` (s) are used; ``enabled`` and ``size`` are not.
    seed : int
        The render's seed (``output.seed``).
    t : float
        Time in seconds.
    camera_pos : array_like
        Centre of the spawn box (the camera, the origin in the pipeline).
    auto : AutoParticles, optional
        Auto mode: ``auto.count`` particles on the sphere drifting in angle (``params.count``,
        ``speed`` and ``current`` unused), faded by ``min(1, AUTO_FADE sin(pi age))^2``.

    Returns
    -------
    positions : numpy.ndarray
        ``(count, 3)`` ``float64`` world positions, metres.
    alpha : numpy.ndarray
        ``(count,)`` ``float64`` fade in ``[0, 1]``: 0 at birth and death.
    """
    n = int(params.count if auto is None else auto.count)
    index = np.arange(n, dtype=np.int64)
    base, phase = particle_clock(t, params.lifetime)
    s = phase + hash_to_unit(particle_hash(seed, index, 0, KEY_PHASE))
    whole = np.floor(s)
    age = s - whole
    cycle = base + whole.astype(np.int64)

    def u(key):
        return hash_to_unit(particle_hash(seed, index, cycle, key))

    if auto is not None:
        return _auto_state(params, auto, age, u, camera_pos)
    spawn = BOX_HALF_SIZE * (2.0 * np.stack([u(KEY_X), u(KEY_Y), u(KEY_Z)], axis=-1) - 1.0)
    heading = 2.0 * np.pi * u(KEY_HEADING)
    direction = np.stack([np.cos(heading), VERTICAL_DRIFT * (2.0 * u(KEY_RISE) - 1.0),
                          np.sin(heading)], axis=-1)
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    velocity = params.speed * direction
    velocity = velocity + np.asarray(params.current, float)
    positions = np.asarray(camera_pos, float) + spawn + velocity * (age * params.lifetime)[:, None]
    alpha = np.sin(np.pi * age) ** 2
    return positions, alpha


def _auto_state(params, auto: AutoParticles, age, u, camera_pos) -> tuple:
    r0, r1 = AUTO_RADII
    lon0 = 2.0 * np.pi * u(KEY_X) - np.pi
    lat0 = np.arcsin(2.0 * u(KEY_Y) - 1.0)
    r = np.cbrt(r0 ** 3 + u(KEY_Z) * (r1 ** 3 - r0 ** 3))
    k = 1.0 + auto.spread * math.sqrt(3.0) * (2.0 * u(KEY_RISE) - 1.0)
    tau = (age - 0.5) * params.lifetime              # the spawn direction is the mid-life one
    lim = math.radians(AUTO_MAX_LATITUDE)
    lat = np.clip(lat0 + auto.drift[1] * k * tau, -lim, lim)
    lon = lon0 + auto.drift[0] * k * tau / np.cos(lat0)
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), -np.cos(lon) * np.cos(lat)], axis=-1)
    alpha = np.minimum(1.0, AUTO_FADE * np.sin(np.pi * age)) ** 2
    return np.asarray(camera_pos, float) + r[:, None] * d, alpha


def sprite_pixels(size: float, depth, tan_half_y: float, height: int) -> tuple:
    """Drawn sprite size in pixels and its brightness factor (the reference for particles.vert).

    Parameters
    ----------
    size : float
        Particle diameter, metres.
    depth : array_like
        Distance along the view axis (clip ``w``), metres.
    tan_half_y : float
        Tangent of half the vertical field of view.
    height : int
        Viewport height, pixels.

    Returns
    -------
    drawn : numpy.ndarray
        Side of the drawn square in pixels, in ``[MIN_SPRITE_PX, MAX_SPRITE_PX]``.
    coverage : numpy.ndarray
        ``(projected / drawn)**2`` for sprites smaller than ``MIN_SPRITE_PX`` (their light spread
        over the bigger square), else 1.
    """
    px = size * height / (2.0 * tan_half_y * np.asarray(depth, float))
    drawn = np.clip(px, MIN_SPRITE_PX, MAX_SPRITE_PX)
    return drawn, np.minimum(1.0, (px / drawn) ** 2)


def sprite_falloff(r2) -> np.ndarray:
    """Soft round profile ``(1 - r^2)^2`` of a sprite, ``r`` from its centre (1 at the edge)."""
    r2 = np.asarray(r2, float)
    return np.where(r2 < 1.0, (1.0 - np.minimum(r2, 1.0)) ** 2, 0.0)


class ParticlePass:
    """Additive, IBL-lit, depth-tested particle sprites over the objects (paper §3.2).

    Each particle is a camera-facing square of two triangles built from ``gl_VertexID`` alone (no
    vertex buffer); its position, fade and colour are computed in ``particles.vert`` from the same
    hash as :func:`particle_state`. Quads, not point sprites: llvmpipe (like the GL spec) clips a
    point by its centre, so a large sprite vanished whole at the screen edge, and drivers cap point
    sizes differently. Points were faster on llvmpipe (3000 at 1280x720: 0.8 ms against 1.5 ms),
    which is negligible at these counts.
    """

    #: Uniforms the program must keep; a missing one is a shader bug, not a silent no-op.
    UNIFORMS = ("u_view_proj", "u_cam_pos", "u_seed", "u_cycle_base", "u_phase", "u_lifetime",
                "u_speed", "u_size", "u_box", "u_vertical", "u_tan_half_y", "u_viewport",
                "u_sprite_px", "u_albedo", "u_sh", "u_ambient", "u_auto", "u_drift", "u_spread",
                "u_color", "u_radii", "u_fade", "u_max_lat", "u_current", "u_tint")

    name, stage = "particles", CAMERA

    def __init__(self, ctx):
        self.ctx = ctx
        # ODS 1: an equirect stereo eye's variant (each sprite where its own ODS ray sees it).
        self.variants = shaders.Variants(ctx, "particles.vert", "particles.frag")
        for ods in (False, True):
            prog = self.variants.get(ODS=ods)
            missing = [u for u in self.UNIFORMS + (("u_ods_half", "u_ods_fade") if ods else ())
                       if u not in prog]
            if missing:
                raise RuntimeError(f"particles shader lost uniforms {missing} (unused or misspelt)")

    def _bind(self, frame, prog, ods=None) -> None:
        p = frame.scene.particles
        cycle_base, phase = particle_clock(frame.t, p.lifetime)
        width, height = self.ctx.viewport[2:]
        set_uniform(prog, "u_view_proj", frame.camera.view_proj())
        set_uniform(prog, "u_cam_pos", (0.0, 0.0, 0.0))  # the camera is at the origin (ARCHITECTURE)
        prog["u_seed"].value = int(frame.scene.output.seed) & 0xFFFFFFFF
        prog["u_cycle_base"].value = cycle_base
        set_uniform(prog, "u_phase", float(phase))
        set_uniform(prog, "u_lifetime", float(p.lifetime))
        set_uniform(prog, "u_speed", float(p.speed))
        set_uniform(prog, "u_size", float(p.size))
        set_uniform(prog, "u_box", BOX_HALF_SIZE)
        set_uniform(prog, "u_vertical", VERTICAL_DRIFT)
        set_uniform(prog, "u_tan_half_y", float(frame.camera.tan_half()[1]))
        set_uniform(prog, "u_viewport", (float(width), float(height)))
        set_uniform(prog, "u_sprite_px", (MIN_SPRITE_PX, MAX_SPRITE_PX))
        set_uniform(prog, "u_albedo", ALBEDO)
        set_uniform(prog, "u_ambient", float(frame.ambient))
        auto = getattr(frame, "particle_auto", None)
        prog["u_auto"].value = int(auto is not None)
        set_uniform(prog, "u_current", tuple(float(v) for v in p.current))
        set_uniform(prog, "u_tint", tuple(float(c) * float(p.brightness) for c in p.color))
        set_uniform(prog, "u_radii", AUTO_RADII)
        set_uniform(prog, "u_fade", AUTO_FADE)
        set_uniform(prog, "u_max_lat", math.radians(AUTO_MAX_LATITUDE))
        if auto is not None:
            set_uniform(prog, "u_size", float(auto.angle))
            set_uniform(prog, "u_drift", tuple(float(v) for v in auto.drift))
            set_uniform(prog, "u_spread", float(auto.spread))
            set_uniform(prog, "u_color", tuple(float(c) for c in auto.color))
        else:
            set_uniform(prog, "u_drift", (0.0, 0.0))
            set_uniform(prog, "u_spread", 0.0)
            set_uniform(prog, "u_color", (0.0, 0.0, 0.0))
        # Only u_sh[0] is read, so the linker may shrink the array: write as many rows as it kept.
        sh = prog["u_sh"]
        rows = np.asarray(frame.sh9, np.float32).reshape(9, 3)[: sh.array_length]
        sh.write(np.ascontiguousarray(rows).tobytes())
        if ods is not None:
            bind_ods(prog, ods)

    def resize(self, size) -> None:
        pass

    def enabled(self, frame) -> bool:
        return frame.effects.particles

    def render(self, frame, targets) -> None:
        """Add the particles to the bound framebuffer (the camera's colour and depth)."""
        self.draw(frame)

    def draw(self, frame, count: int | None = None, *, first: int = 0) -> None:
        """Add the particles to the bound framebuffer (colour + the objects' depth).

        Parameters
        ----------
        frame : Frame
            Reads ``t``, ``camera`` (``view_proj()``, ``tan_half()``), ``sh9``, ``ambient``,
            ``scene.particles`` and ``scene.output.seed``; the sprite scale uses the current
            viewport.
        count : int, optional
            Particles to draw; default ``scene.particles.count``, or none when
            ``scene.particles.enabled`` is off. Which lighting modes show particles is the caller's
            choice.
        first : int
            Index of the first particle drawn (tests draw them one at a time).
        """
        p = frame.scene.particles
        auto = getattr(frame, "particle_auto", None)
        total = p.count if auto is None else auto.count
        n = (total if p.enabled else 0) if count is None else int(count)
        if n <= 0:
            return
        ctx, fbo = self.ctx, self.ctx.fbo
        ods = getattr(frame, "ods", None)  # an equirect stereo eye's (a test's frame may have none)
        prog = self.variants.get(ODS=ods is not None)
        self._bind(frame, prog, ods)
        ctx.enable(ctx.DEPTH_TEST | ctx.BLEND)
        ctx.depth_func = "<"
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        fbo.depth_mask = False  # test against the objects, but a speck hides nothing behind it
        try:
            self.variants.fullscreen(prog).render(moderngl.TRIANGLES, vertices=6 * n, first=6 * int(first))
        finally:
            fbo.depth_mask = True
            ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
            ctx.disable(ctx.BLEND)

    def release(self) -> None:
        self.variants.release()
