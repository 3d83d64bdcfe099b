"""What a view draws: cameras with viewports into a target (the flat view, stereo eyes, a headset).

A :class:`View` is a list of :class:`Eye` and a framebuffer. Each eye has its own
:class:`~uwmr.render.camera.Camera` (pose and field of view, asymmetric for a headset), the
viewport it fills in the target, and which eye of a stereo-packed source is its background.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .camera import Camera


@dataclass
class Eye:
    """One camera of a view.

    Parameters
    ----------
    camera : Camera
        Its pose and projection (``Camera.from_pose`` for a headset eye).
    viewport : tuple
        ``(x, y, width, height)`` in the target's pixels, GL convention (y up from the bottom).
    source_eye : int
        The eye of a stereo-packed source (``Renderer.packed_source``) drawn as its background:
        0 left (top of top-bottom), 1 right; ignored for a mono source.
    """

    camera: Camera
    viewport: tuple
    source_eye: int = 0


@dataclass
class View:
    """Eyes drawn into one target: ``target`` a ``moderngl.Framebuffer`` (``None``: the
    renderer's own output, :attr:`Renderer.out_fbo`)."""

    eyes: list = field(default_factory=list)
    target: object = None
