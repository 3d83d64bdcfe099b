"""The targets of a perspective view: each eye (the flat view, a stereo eye, a headset eye) is a
surface of its own, drawn into an HDR colour + depth target of its viewport's size, and its output
written into its viewport of the view's target."""

from __future__ import annotations

from ..gl.utils import NEAREST
from .view import EyePlan, Shot, SurfacePlan, source_region


class PerspectiveLayout:
    """Plans a perspective view's surfaces and owns the HDR targets an eye draws into."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.size = None
        self.match = False

    def surfaces(self, frame, view, options) -> list:
        self.match = frame.camera_match is not None
        plans = []
        packed = view.packing(options)
        for i, eye in enumerate(view.eyes):
            x, y, w, h = (int(v) for v in eye.viewport)
            shot = Shot(eye.camera, (0, 0, w, h))
            plans.append(SurfacePlan(eye.camera, (w, h),
                                     [EyePlan([shot], source_region(packed, eye.source_eye),
                                              index=i)],
                                     view.target, (x, y, w, h)))
        return plans

    def resize(self, size) -> None:
        """Colour, video-alone and depth targets of ``size`` (w, h) px."""
        size = tuple(int(v) for v in size)
        if self.size == size:
            return
        self.release()
        self.size = size
        self.hdr = self.ctx.texture(size, 4, dtype="f2")
        self.depth = self.ctx.depth_texture(size)
        self.depth.compare_func = ""  # read as distances by the god rays
        self.depth.filter = (NEAREST, NEAREST)
        self.fbo = self.ctx.framebuffer([self.hdr], self.depth)
        # The background pass also writes the video alone, for the viewer's before/after split.
        self.plain = self.ctx.texture(size, 4, dtype="f2")
        self.bg_fbo = self.ctx.framebuffer([self.hdr, self.plain], self.depth)
        # Camera matching: the objects' own layer, sharing the depth (issue 19).
        self.layer = self.ctx.texture(size, 4, dtype="f2")
        self.layer.filter = (NEAREST, NEAREST)
        self.layer_fbo = self.ctx.framebuffer([self.layer], self.depth)

    def bind_surface(self, plan, targets, options) -> None:
        self.resize(plan.size)
        targets.fbo, targets.hdr, targets.depth = self.fbo, self.hdr, self.depth
        targets.bg_fbo = self.bg_fbo if options.split is not None else None
        targets.plain, targets.split = self.plain, options.split
        targets.out, targets.out_viewport, targets.size = plan.out, plan.out_viewport, plan.size
        targets.layers, targets.surface_fbo = None, None
        targets.layer, targets.layer_fbo, targets.match_fbo = ((self.layer, self.layer_fbo, self.fbo)
                                                               if self.match else (None, None, None))

    def bind_eye(self, eye, targets) -> None:
        targets.eye_cameras = [s.camera for s in eye.shots]
        targets.eye_index = eye.index

    def release(self) -> None:
        if self.size is not None:
            for o in (self.fbo, self.bg_fbo, self.layer_fbo, self.hdr, self.plain, self.layer, self.depth):
                o.release()
            self.size = None
