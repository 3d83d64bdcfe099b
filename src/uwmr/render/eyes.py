"""Drawing both eyes of one headset frame through the renderer's one pass schedule: the per-frame
work (upload, analysis, fog, water, caustic map, shadow map, object poses) once with
``Renderer.prepare`` (or a live :class:`~uwmr.render.playback.Playback`'s frame), then each eye
with its own camera (pose and asymmetric field of view), its rectangle of the swapchain image and
its half of a stereo source with ``Renderer.draw``. The eyes' options (their size, the packed
source) travel with their :class:`~uwmr.render.view.View`; nothing is set on the renderer, and the
GPU is not waited for unless ``profile`` asks (``uwmr bench --xr``).
"""

from __future__ import annotations

import time

from .camera import Camera
from .view import Eye, View


def eye_cameras(eyes) -> list:
    """A :class:`~uwmr.render.camera.Camera` per :class:`~uwmr.xr.views.EyeView`."""
    return [Camera.from_pose(e.position, e.orientation, e.fov) for e in eyes]


def eye_view(eyes, fbo, rects, layout: str = "mono") -> View:
    """The headset's view: eye k's camera in its rectangle of ``fbo``, its half of a ``layout``-
    packed source (both eyes the whole frame for a mono one)."""
    return View([Eye(cam, (r.x, r.y, r.width, r.height), k)
                 for k, (cam, r) in enumerate(zip(eye_cameras(eyes), rects))], target=fbo,
                packed_source=None if layout == "mono" else layout)


def draw_eyes(renderer, image, t: float, index: int, eyes, fbo, rects, layout: str = "mono",
              playback=None, profile: bool = False) -> dict:
    """Draw ``eyes`` (:class:`~uwmr.xr.views.EyeView` each) of the frame at time ``t`` into ``fbo``.

    Parameters
    ----------
    renderer : uwmr.render.pipeline.Renderer
    image : ndarray or None
        The video frame, stereo-packed as ``layout`` says (eye k's background is its half; a mono
        frame is both eyes'); ``None`` keeps the uploaded one. Not used with ``playback``.
    eyes : list of EyeView
    fbo : moderngl.Framebuffer
        The swapchain image's framebuffer.
    rects : list of EyeRect
        Each eye's rectangle of ``fbo``.
    playback : Playback or None
        The live pipeline giving the video frame due at ``t`` and its light (the headset).
    profile : bool
        Finish the GPU after the per-frame part and after the eyes, so the times include the GPU's.

    Returns
    -------
    dict
        ``prepare_s`` and ``eyes_s``: wall seconds of the per-frame part and of both eyes (the
        GPU's work included only with ``profile``), for ``uwmr bench --xr``.
    """
    # The renderer must be made with srgb_target=True (make_renderer's default): linear values
    # are then stored with GL_FRAMEBUFFER_SRGB, so an sRGB swapchain image is encoded once, by GL,
    # and a linear one is left for the runtime to encode (uwmr.xr.swapchain).
    view = eye_view(eyes, fbo, rects, layout)
    start = time.perf_counter()
    if playback is not None:
        prepared = playback.frame(t, index, view)
    else:
        prepared = renderer.prepare(image, t, index, view)
    if profile:
        renderer.ctx.finish()
    mid = time.perf_counter()
    renderer.draw(prepared, view)
    if profile:
        renderer.ctx.finish()
    return {"prepare_s": mid - start, "eyes_s": time.perf_counter() - mid}
