"""Equirectangular (360°) output, mono or stereo (issue 5; DESIGN item 10).

The virtual layers (objects, particles) are rendered into the six faces of a cube around the eye,
laid out 3×2 in one atlas; the composite pass then runs once per output pixel in equirect space:
the background is the source frame's own pixel in that direction (no resampling of the video when
the output has the source's size), darkened by the ground shadows, with the cube layers over it.
God rays are marched per equirect direction and upsampled against the layers' distances.

Stereo (omni-directional stereo, approximated per face): each of the four side faces is rendered
from an eye moved ``camera.ipd / 2`` along that face's right vector (left eye to the left); the top
and bottom faces from the centre, where ODS has no disparity. A stereo source (video.layout
top-bottom or left-right) gives each eye its own half as the background.
"""

from __future__ import annotations

import math

import numpy as np

from ..scene import STEREO_CODES
from .camera import Camera
from .camera_match import CUBE_RESAMPLE_VARIANCE, CameraMatchPass
from .gl_utils import LINEAR, NEAREST, set_uniform
from .godrays import GodrayPass
from .passes import BackgroundPass, OutputPass

#: (yaw, pitch) of the cube faces, in atlas order (column = i % 3, row = i // 3).
FACES = ((0.0, 0.0), (90.0, 0.0), (180.0, 0.0), (-90.0, 0.0), (0.0, 90.0), (0.0, -90.0))
#: Texels of margin on each side of a face, so bilinear lookups near its edge stay on it.
MARGIN = 2


def face_size(width: int) -> int:
    """Cube face resolution for an equirect eye ``width`` px wide: 90° per face, as at the equator."""
    return int(min(2048, max(16, round(width / 4))))


def eye_offsets(stereo: str, ipd: float) -> list:
    """Per eye, the eye's sideways offset (m) along each face's right vector (0 for top/bottom)."""
    if stereo == "mono":
        return [0.0]
    return [-ipd / 2.0, ipd / 2.0]


def eye_viewports(stereo: str, width: int, height: int) -> list:
    """GL viewports (x, y, w, h; y up) of the eyes in the whole output: the left eye is on top or left."""
    if stereo == "top-bottom":
        return [(0, height // 2, width, height // 2), (0, 0, width, height // 2)]
    if stereo == "left-right":
        return [(0, 0, width // 2, height), (width // 2, 0, width // 2, height)]
    return [(0, 0, width, height)]


class CubeLayers:
    """The atlas of six faces (colour with coverage + depth) for one eye at a time."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.size = 0

    def resize(self, size: int) -> None:
        if size == self.size:
            return
        if self.size:
            for o in (self.fbo, self.color, self.depth):
                o.release()
        self.size = size
        tile = size + 2 * MARGIN
        self.color = self.ctx.texture((3 * tile, 2 * tile), 4, dtype="f2")
        self.color.filter = (LINEAR, LINEAR)
        self.depth = self.ctx.depth_texture((3 * tile, 2 * tile))
        self.depth.compare_func = ""
        self.depth.filter = (NEAREST, NEAREST)
        self.fbo = self.ctx.framebuffer([self.color], self.depth)

    @property
    def tan_half(self) -> float:
        return (self.size + 2 * MARGIN) / self.size

    def cameras(self, eye_offset: float, near: float, far: float) -> list:
        fov = 2.0 * math.degrees(math.atan(self.tan_half))
        cams = []
        for i, (yaw, pitch) in enumerate(FACES):
            c = Camera(yaw, pitch, fov, 1.0, near, far)
            if i < 4 and eye_offset:
                c.position = tuple(np.asarray(c.right) * eye_offset)
            cams.append(c)
        return cams

    def viewport(self, i: int) -> tuple:
        tile = self.size + 2 * MARGIN
        return ((i % 3) * tile, (i // 3) * tile, tile, tile)

    def bind(self, prog, cams, color_unit: int, depth_unit: int) -> None:
        self.color.use(color_unit)
        self.depth.use(depth_unit)
        set_uniform(prog, "u_layers", color_unit)
        set_uniform(prog, "u_layers_depth", depth_unit)
        for name, vecs in (("u_face_r", [c.right for c in cams]), ("u_face_u", [c.up for c in cams]),
                           ("u_face_f", [c.forward for c in cams])):
            if name in prog:
                prog[name].write(np.asarray(vecs, "f4").tobytes())
        set_uniform(prog, "u_face_tan", self.tan_half)
        set_uniform(prog, "u_face_near_far", (cams[0].near, cams[0].far))

    def release(self) -> None:
        if self.size:
            for o in (self.fbo, self.color, self.depth):
                o.release()


class EquirectView:
    """The passes of an equirect frame: cube layers, the composite, god rays and output variants."""

    def __init__(self, ctx):
        self.ctx = ctx
        defines = {"EQUIRECT": 1}
        self.layers = CubeLayers(ctx)
        self.background = BackgroundPass(ctx, defines)
        self.godrays = GodrayPass(ctx, defines)
        self.output = OutputPass(ctx, defines)
        self.camera_match = CameraMatchPass(ctx, defines)
        self.size = None
        self.match_size = None

    def resize(self, hdr_tex) -> None:
        """Targets for the renderer's HDR texture: its framebuffer with the distances beside it."""
        if self.size == hdr_tex.glo:
            return
        if self.size is not None:
            for o in (self.fbo, self.distance):
                o.release()
        self.size = hdr_tex.glo
        self.distance = self.ctx.texture(hdr_tex.size, 1, dtype="f4")
        self.distance.filter = (LINEAR, LINEAR)
        self.distance.repeat_x = self.distance.repeat_y = False
        self.fbo = self.ctx.framebuffer([hdr_tex, self.distance])

    def _match_targets(self, hdr_tex):
        """The composite's framebuffer with the layers written apart, and the HDR target alone."""
        self.camera_match.resize(hdr_tex.size)
        key = (hdr_tex.glo, self.camera_match.layer.glo)
        if self.match_size != key:
            if self.match_size is not None:
                self.fbo_layers.release()
                self.fbo_hdr.release()
            self.match_size = key
            self.fbo_layers = self.ctx.framebuffer([hdr_tex, self.distance, self.camera_match.layer])
            self.fbo_hdr = self.ctx.framebuffer([hdr_tex])
        return self.fbo_layers

    def render(self, renderer, frame, draws, hdr_tex, out_fbo) -> None:
        """Render ``frame`` (the renderer's prepared frame) as an equirect image into ``out_fbo``."""
        scene = frame.scene
        w, h = hdr_tex.size
        self.resize(hdr_tex)
        stereo = scene.camera.stereo
        match = frame.camera_match is not None
        fbo = self._match_targets(hdr_tex) if match else self.fbo
        viewports = eye_viewports(stereo, w, h)
        eye_w = viewports[0][2]
        self.layers.resize(face_size(eye_w))
        for eye, (offset, vp) in enumerate(zip(eye_offsets(stereo, scene.camera.ipd), viewports)):
            cams = self.layers.cameras(offset, frame.camera.near, frame.camera.far)
            with renderer._timed("objects"):
                self.layers.fbo.use()
                self.layers.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                for i, cam in enumerate(cams):
                    self.layers.fbo.viewport = self.layers.viewport(i)
                    face = renderer.frame_with_camera(frame, cam)
                    renderer.objects.render(face, draws, renderer.shadow.depth, renderer.specular_tex)
                    if frame.effects.particles:
                        renderer.particles.render(face)
                self.layers.fbo.viewport = (0, 0) + self.layers.fbo.size
            with renderer._timed("background"):
                fbo.use()
                fbo.viewport = vp
                self._composite(renderer, frame, cams, eye, (w, h), match)
        fbo.viewport = (0, 0, w, h)
        if match:
            with renderer._timed("camera_match"):
                s = renderer.camera_settings(frame, own=CUBE_RESAMPLE_VARIANCE)
                self.camera_match.apply(s, self.fbo_hdr, layout=STEREO_CODES[stereo], wrap_x=True,
                                        region=renderer.source_region(0))
        godray_tex = None
        with renderer._timed("godrays"):
            if frame.effects.godrays:
                self._bind_stereo(self.godrays.prog, stereo)
                godray_tex = self.godrays.render(frame, self.distance, (w, h))
        with renderer._timed("output"):
            out_fbo.use()
            self.output.render(frame, hdr_tex, self.distance, godray_tex)

    @staticmethod
    def _bind_stereo(prog, stereo: str) -> None:
        set_uniform(prog, "u_stereo", STEREO_CODES[stereo])

    def _composite(self, renderer, frame, cams, eye: int, out_size, match: bool = False) -> None:
        bg = self.background
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        p = bg.program(frame, match)
        bg.bind(p, frame, renderer.shadow.depth)
        self.layers.bind(p, cams, 3, 4)
        set_uniform(p, "u_out_size", tuple(float(v) for v in out_size))
        set_uniform(p, "u_src_region", renderer.source_region(eye))
        self._bind_stereo(p, frame.scene.camera.stereo)
        bg.variants.fullscreen(p).render(vertices=3)

    def release(self) -> None:
        for p in (self.layers, self.background, self.godrays, self.output, self.camera_match):
            p.release()
        if self.match_size is not None:
            self.fbo_layers.release()
            self.fbo_hdr.release()
        if self.size is not None:
            self.fbo.release()
            self.distance.release()
