"""Camera matching on the GPU (issue 19): the object layer gets the footage's blur and grain.

:class:`CameraMatch` keeps the estimate of the footage (auto mode: :func:`uwmr.analysis.camera_match.
estimate_camera`, once per ``camera_match.refresh`` seconds of video, from the first frame a slot
renders) and :class:`CameraMatchPass` applies it: ``camera_match_blur.frag`` blurs the premultiplied
layer along x, ``camera_match.frag`` along y, adds the grain and writes the result for blending over
the background (numpy reference: :mod:`uwmr.analysis.camera_grain`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.camera_match import NLF_BINS, CameraEstimate, estimate_camera
from ..scene import STEREO_CODES
from . import shaders
from .gl_utils import NEAREST, set_uniform
from .passes import EYE, bind_view
from .units import Unit

#: The equirect view's objects come bilinearly from cube faces of about one output pixel per texel.
CUBE_RESAMPLE_VARIANCE = 1.0 / 6.0


def manual_estimate(noise: float, blur: float) -> CameraEstimate:
    """The estimate of manual mode: a constant σ in every channel, uncorrelated, one blur."""
    levels = (np.arange(NLF_BINS) + 0.5) * 256.0 / NLF_BINS
    return CameraEstimate(levels=levels.tolist(), sigma=[[noise] * 3] * NLF_BINS,
                          sigma_luma=[noise * float(np.linalg.norm([0.299, 0.587, 0.114]))] * NLF_BINS,
                          correlation=np.eye(3).tolist(), blur=blur, blur_top=blur, blur_bottom=blur)


def cholesky(corr) -> np.ndarray:
    """The correlation's Cholesky factor (made positive definite first: estimated values may not be)."""
    c = np.asarray(corr, float)
    w, v = np.linalg.eigh(0.5 * (c + c.T))
    c = (v * np.maximum(w, 1e-3)) @ v.T
    d = np.sqrt(np.diag(c))
    return np.linalg.cholesky(c / np.outer(d, d))


@dataclass
class MatchSettings:
    """One view's camera-matching numbers (what the passes' uniforms get)."""

    blur_src: float           # the footage's blur σ times the strength, source px
    own: float                # the objects' own resampling variance, output px²
    levels: np.ndarray        # (8,) code values
    sigma: np.ndarray         # (8, 3) code values
    chol: np.ndarray          # (3, 3)
    strength: float
    frame: int
    seed: int
    src_size: tuple           # the uploaded frame's (w, h)
    mipmapped: bool


class CameraMatch:
    """The footage's estimate for the renderer: auto (re-estimated per slot), manual or off."""

    def __init__(self):
        self.estimate: CameraEstimate | None = None
        self.slot = None
        self.seconds = 0.0  # time the last estimate took (for the bench and the panel)

    def active(self, scene) -> bool:
        cm = scene.camera_match
        return cm.mode != "off" and cm.strength > 0

    def slot_of(self, scene, t: float) -> int:
        """The refresh slot of scene time ``t``: slots of ``refresh`` seconds from ``video.start``."""
        return int(math.floor((t - scene.video.start) / scene.camera_match.refresh + 1e-6))

    def update(self, scene, t: float, image) -> CameraEstimate | None:
        """The estimate for the frame at ``t`` (``image``: the eye's frame as uploaded)."""
        cm = scene.camera_match
        if cm.mode == "manual":
            return manual_estimate(cm.noise, cm.blur)
        if cm.mode == "off":
            return None
        slot = self.slot_of(scene, t)
        if self.estimate is None or slot != self.slot:
            self.set_from(image, slot)
        return self.estimate

    def set_from(self, image, slot: int) -> None:
        """Estimate from ``image`` for ``slot`` (a chunk of a split render gives the slot's first frame)."""
        import time
        t0 = time.perf_counter()
        self.estimate = estimate_camera(image)
        self.seconds = time.perf_counter() - t0
        self.slot = slot

    @staticmethod
    def settings(scene, est: CameraEstimate, mipmapped: bool, own: float,
                 frame: int, src_size) -> MatchSettings:
        """The numbers of one view (``own``: the objects' own resampling variance, output px²); the
        shaders scale the blur by the view's magnification of the source at each pixel."""
        cm = scene.camera_match
        blur = est.blur if np.isfinite(est.blur) else 0.0
        sigma = np.nan_to_num(est.nlf_table(), nan=0.0)
        return MatchSettings(cm.strength * blur, own, np.asarray(est.levels, float), sigma, cholesky(est.correlation),
                             cm.strength, int(frame), int(scene.output.seed), tuple(src_size), mipmapped)


class CameraMatchPass:
    """The schedule's ``camera_match`` pass (eye stage): blur the eye's object layer
    (``targets.layer``) along x into its own buffer, then along y with the grain, blended over
    ``targets.match_fbo`` (the background keeps its pixels)."""

    name, stage = "camera_match", EYE

    def __init__(self, ctx):
        self.ctx = ctx
        self.progs = {}
        self.size = None

    def _programs(self, equirect: bool):
        if equirect not in self.progs:
            d = {"EQUIRECT": 1} if equirect else None
            blur = shaders.program(self.ctx, "fullscreen.vert", "camera_match_blur.frag", d)
            comp = shaders.program(self.ctx, "fullscreen.vert", "camera_match.frag", d)
            self.progs[equirect] = (blur, comp, self.ctx.vertex_array(blur, []), self.ctx.vertex_array(comp, []))
        return self.progs[equirect]

    def resize(self, size) -> None:
        """The x-blurred copy of the layer, ``size`` (w, h)."""
        size = tuple(int(v) for v in size)
        if self.size == size:
            return
        self._release_targets()
        self.size = size
        self.tmp = self.ctx.texture(size, 4, dtype="f2")
        self.tmp.filter = (NEAREST, NEAREST)
        self.tmp_fbo = self.ctx.framebuffer([self.tmp])

    def enabled(self, frame) -> bool:
        return frame.camera_match is not None

    def render(self, frame, targets) -> None:
        equirect = frame.projection == "equirect"
        own = CUBE_RESAMPLE_VARIANCE if equirect else 0.0
        s = CameraMatch.settings(frame.scene, frame.camera_match, frame.video_mipmapped, own,
                                 frame.grain_frame, frame.video_tex.size)
        vp = targets.eye_viewport if equirect else None
        camera = None if equirect else targets.eye_cameras[0]
        self.apply(s, targets.layer, targets.match_fbo, equirect=equirect,
                   layout=STEREO_CODES[frame.stereo] if equirect else 0, wrap_x=equirect,
                   region=frame.src_region, eye=targets.eye_index, camera=camera, viewport=vp)

    def _common(self, p, s: MatchSettings, layout: int, wrap_x: bool, region, camera, size) -> None:
        # The blur's σ is computed per pixel from the view's magnification of the source.
        set_uniform(p, "u_blur_src", float(s.blur_src))
        set_uniform(p, "u_own", float(s.own))
        set_uniform(p, "u_mipmapped", int(s.mipmapped))
        set_uniform(p, "u_src_region", tuple(float(v) for v in region))
        set_uniform(p, "u_src_size", tuple(float(v) for v in s.src_size))
        if camera is not None:
            bind_view(p, camera)
        set_uniform(p, "u_wrap_x", int(wrap_x))
        set_uniform(p, "u_layout", layout)
        if "u_size" in p:
            p["u_size"].value = tuple(int(v) for v in size)

    def apply(self, s: MatchSettings, layer, target_fbo, *, equirect: bool = True, layout: int = 0,
              wrap_x: bool = False, region=(0.0, 0.0, 1.0, 1.0), eye: int = 0, camera=None,
              viewport=None) -> None:
        """Blur ``layer`` (premultiplied colour, coverage), add the grain and blend it over
        ``target_fbo``'s colour (within ``viewport``: one eye of an equirect surface)."""
        ctx = self.ctx
        self.resize(layer.size)
        blur, comp, blur_vao, comp_vao = self._programs(equirect)
        vp = tuple(viewport) if viewport is not None else (0, 0) + tuple(layer.size)
        ctx.disable(ctx.DEPTH_TEST | ctx.BLEND)
        self.tmp_fbo.use()
        self.tmp_fbo.viewport = vp
        layer.use(Unit.LAYERS)
        set_uniform(blur, "u_layer", Unit.LAYERS)
        self._common(blur, s, layout, wrap_x, region, camera, layer.size)
        blur_vao.render(vertices=3)

        target_fbo.use()
        target_fbo.viewport = vp
        self.tmp.use(Unit.LAYERS)
        set_uniform(comp, "u_layer", Unit.LAYERS)
        self._common(comp, s, layout, wrap_x, region, camera, layer.size)
        comp["u_levels"].write(np.asarray(s.levels, np.float32).tobytes())
        comp["u_sigma"].write(np.asarray(s.sigma, np.float32).tobytes())
        set_uniform(comp, "u_chol", s.chol)
        set_uniform(comp, "u_strength", float(s.strength))
        comp["u_frame"].value = int(s.frame) & 0xFFFFFFFF
        comp["u_key"].value = (int(s.seed) * 64) & 0xFFFFFFFF
        set_uniform(comp, "u_eye", int(eye))
        ctx.enable(ctx.BLEND)
        ctx.blend_func = (ctx.ONE, ctx.ONE_MINUS_SRC_ALPHA)
        comp_vao.render(vertices=3)
        ctx.blend_func = ctx.DEFAULT_BLENDING
        ctx.disable(ctx.BLEND)
        target_fbo.viewport = (0, 0) + tuple(target_fbo.size)

    def _release_targets(self) -> None:
        if self.size is not None:
            self.tmp_fbo.release()
            self.tmp.release()
        self.size = None

    def release(self) -> None:
        self._release_targets()
        for progs in self.progs.values():
            for o in progs[::-1]:
                o.release()
        self.progs.clear()
