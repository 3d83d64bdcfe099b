"""Drawing both eyes of one headset frame through the renderer's one pass schedule: the per-frame
work (upload, analysis, fog, water, caustic map, shadow map, object poses) once with
``Renderer.prepare``, then each eye with its own camera (pose and asymmetric field of view), its
rectangle of the swapchain image and its half of a stereo source with ``Renderer.draw``.
"""

from __future__ import annotations

import time

from .camera import Camera
from .view import Eye, View


def eye_cameras(eyes) -> list:
    """A :class:`~uwmr.render.camera.Camera` per :class:`~uwmr.xr.views.EyeView`."""
    return [Camera.from_pose(e.position, e.orientation, e.fov) for e in eyes]


def draw_eyes(renderer, image, t: float, index: int, eyes, fbo, rects, layout: str = "mono") -> dict:
    """Draw ``eyes`` (:class:`~uwmr.xr.views.EyeView` each) of the frame at time ``t`` into ``fbo``.

    Parameters
    ----------
    renderer : uwmr.render.pipeline.Renderer
    image : ndarray or None
        The video frame, stereo-packed as ``layout`` says (eye k's background is its half; a mono
        frame is both eyes'); ``None`` keeps the uploaded one.
    eyes : list of EyeView
    fbo : moderngl.Framebuffer
        The swapchain image's framebuffer.
    rects : list of EyeRect
        Each eye's rectangle of ``fbo``.

    Returns
    -------
    dict
        ``prepare_s`` and ``eyes_s``: wall seconds of the per-frame part and of both eyes (GPU
        finished after each), for ``uwmr bench --xr``.
    """
    # The renderer must be made with srgb_target=True (make_renderer's default): linear values
    # are then stored with GL_FRAMEBUFFER_SRGB, so an sRGB swapchain image is encoded once, by GL,
    # and a linear one is left for the runtime to encode (uwmr.xr.swapchain).
    renderer.options.packed_source = None if layout == "mono" else layout
    # The renderer's own output target is not drawn into: keep it small.
    renderer.options.size_override = (rects[0].width, rects[0].height)
    start = time.perf_counter()
    prepared = renderer.prepare(image, t, index)
    renderer.ctx.finish()
    mid = time.perf_counter()
    view = View([Eye(cam, (r.x, r.y, r.width, r.height), k)
                 for k, (cam, r) in enumerate(zip(eye_cameras(eyes), rects))], target=fbo)
    renderer.draw(prepared, view)
    renderer.ctx.finish()
    return {"prepare_s": mid - start, "eyes_s": time.perf_counter() - mid}


def draw_eye(renderer, image, t: float, layout: str, source_eye: int, index: int = 0):
    """One eye as the headset draws it, into the renderer's own output (``uwmr still`` with
    ``camera.fov_angles``): the scene's camera, eye ``source_eye`` of the ``layout``-packed
    ``image`` as its background, the per-frame work as for both eyes. (h, w, 4) uint8 RGBA."""
    renderer.options.packed_source = None if layout == "mono" else layout
    prepared = renderer.prepare(image, t, index)
    renderer.draw(prepared, View([Eye(prepared.frame.camera, (0, 0) + tuple(renderer.out_fbo.size),
                                      source_eye)]))
    return renderer.read()
