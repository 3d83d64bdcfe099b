"""Drawing both eyes of one headset frame: the per-frame work (upload, analysis, fog, water,
caustic map, shadow map, object poses) once, then each eye's passes through its own camera into its
rectangle of the swapchain image.

Everything the session needs from the renderer goes through :func:`draw_eyes`, so that it follows
the renderer's interface in one place.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..render.budget import budgeted
from ..render.camera import Camera
from .views import EyeView, frustum


@dataclass
class HeadsetCamera(Camera):
    """A camera with a headset eye's pose and asymmetric field of view.

    The view rays of the background and god-ray shaders are ``fwd + ndc.x tx right + ndc.y ty up``
    (``lib/depth.glsl``); for an off-centre frustum :attr:`forward` is therefore the frustum's
    centre ray (in view space ``((tan r + tan l) / 2, (tan u + tan d) / 2, -1)``) and
    :meth:`tan_half` its half extents, which gives each pixel its exact direction."""

    rot: np.ndarray = None            # (3, 3) eye -> world
    fov_angles: tuple = (0.0, 0.0, 0.0, 0.0)

    @classmethod
    def of(cls, eye: EyeView, near: float = 0.05, far: float = 500.0) -> "HeadsetCamera":
        l, r, u, d = (math.tan(a) for a in eye.fov)
        fov_y = math.degrees(math.atan(u) - math.atan(d))
        return cls(fov=fov_y, aspect=(r - l) / (u - d), near=near, far=far,
                   position=tuple(float(v) for v in eye.position), rot=eye.rotation,
                   fov_angles=tuple(eye.fov))

    def _tans(self):
        return tuple(math.tan(a) for a in self.fov_angles)

    @property
    def right(self) -> np.ndarray:
        return self.rot[:, 0]

    @property
    def up(self) -> np.ndarray:
        return self.rot[:, 1]

    @property
    def forward(self) -> np.ndarray:
        l, r, u, d = self._tans()
        return -self.rot[:, 2] + 0.5 * (r + l) * self.rot[:, 0] + 0.5 * (u + d) * self.rot[:, 1]

    def view(self) -> np.ndarray:
        m = np.eye(4)
        m[:3, :3] = self.rot.T
        m[:3, 3] = -self.rot.T @ np.asarray(self.position, float)
        return m

    def projection(self) -> np.ndarray:
        return frustum(self.fov_angles, self.near, self.far)

    def tan_half(self) -> tuple:
        l, r, u, d = self._tans()
        return (0.5 * (r - l), 0.5 * (u - d))


def eye_halves(image, layout: str) -> list:
    """Per eye, its part of a stereo-packed frame (left eye on top / on the left); a mono frame
    for both."""
    if image is None or layout == "mono":
        return [image, image]
    h, w = image.shape[:2]
    if layout == "top-bottom":
        return [image[: h // 2], image[h // 2: 2 * (h // 2)]]
    return [image[:, : w // 2], image[:, w // 2: 2 * (w // 2)]]


def draw_eyes(renderer, image, t: float, index: int, eyes, fbo, rects, layout: str = "mono") -> dict:
    """Draw ``eyes`` (:class:`EyeView` each) of the frame at time ``t`` into ``fbo``.

    Parameters
    ----------
    renderer : uwmr.render.pipeline.Renderer
    image : ndarray or None
        The video frame, stereo-packed as ``layout`` says (each eye gets its half, a mono frame
        both); ``None`` keeps the uploaded one.
    eyes : list of EyeView
    fbo : moderngl.Framebuffer
        The swapchain image's framebuffer.
    rects : list of EyeRect
        Each eye's rectangle of ``fbo``.

    Returns
    -------
    dict
        ``prepare_s`` and ``eyes_s``: wall seconds of the per-frame part and of the eyes (GPU
        finished after each), for ``uwmr bench --xr``.
    """
    import time
    halves = eye_halves(image, layout)
    user_scene = renderer.scene
    renderer.scene = budgeted(user_scene, renderer.software)
    renderer.resize(rects[0].width, rects[0].height)
    out_fbo, size = renderer.out_fbo, renderer._size
    try:
        renderer.output.srgb_store = True  # linear values stored: GL encodes an sRGB swapchain once
        start = time.perf_counter()
        frame, draws = renderer._prepare(halves[0], t, index)
        renderer.ctx.finish()
        prepared = time.perf_counter()
        # The eye's target is the swapchain image; the output pass restores the viewport to
        # ``_size`` after each eye, so that is the swapchain's size while drawing.
        renderer.out_fbo, renderer._size = fbo, (fbo.width, fbo.height)
        for k, (eye, rect) in enumerate(zip(eyes, rects)):
            if k > 0 and layout != "mono" and halves[k] is not None:
                renderer.upload(halves[k])   # this eye's half of a stereo source
                frame = dataclasses.replace(frame, video_tex=renderer.video_tex,
                                            video_mipmapped=renderer.video_mipmapped)
            cam = HeadsetCamera.of(eye)
            renderer._perspective(renderer.frame_with_camera(frame, cam), draws,
                                  viewport=(rect.x, rect.y, rect.width, rect.height))
        renderer.ctx.finish()
        renderer.last_frame = frame
        return {"prepare_s": prepared - start, "eyes_s": time.perf_counter() - prepared}
    finally:
        renderer.out_fbo, renderer._size = out_fbo, size
        renderer.scene = user_scene
