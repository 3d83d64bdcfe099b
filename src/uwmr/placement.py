"""Placing models the user adds (``--model``, the window's *Add model*) side by side in the view.

Each object's box is the one it is drawn within: its model's box all through the clip it plays
(:meth:`uwmr.model.mesh.Model.clip_bounds`), placed by its own rotation, ``scale`` and ``fit``
(:func:`uwmr.animation.object_pose`), so long, tall, flat or turned models alike are laid out by
what they really cover. The boxes go in a row across the view at ``distance`` m, separated on the
*image*: in a perspective view a box nearer the camera covers more of the image than its width,
so the row is built in tan-space (x / depth, the image plane at unit distance) where it is exact:
each box starts a gap right of the previous box's widest corner. The row is centred in the view,
and moved back when it would not fit in it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

#: Seen from ``distance``, the gap between neighbouring boxes is this many metres.
GAP = 0.15
#: The row fills at most this share of the view's width.
VIEW_SHARE = 0.9


def object_box(obj, model) -> np.ndarray:
    """(8, 3) corners of ``obj``'s box relative to ``obj.position``, in world axes: its model's box
    over its clip (rest pose for a static model), posed at t = 0 with the object's position at 0."""
    from .animation import object_pose

    clip = None
    if model.rig is not None:
        try:
            clip = model.rig.clip_index(obj.clip)
        except ValueError:
            clip = None  # an unknown clip is reported by the renderer; the rest pose here
    b = np.asarray(model.clip_bounds(clip), float)
    corners = np.array(list(itertools.product(*zip(b[0], b[1]))), float)
    at_origin = type(obj)(**{**vars(obj), "position": [0.0, 0.0, 0.0], "animation": "none"})
    m = object_pose(at_origin, 0.0, bounds=model.bounds).model_matrix
    return corners @ m[:3, :3].T + m[:3, 3]


def _row(boxes, cam, depth: float, gap: float, start: float | None):
    """Offsets along the camera's right of each box (depth ``depth`` m), and the row's image span
    (tan-space) [lo, hi]: each box a ``gap`` (tan-space) right of the one before; the first at
    ``start``'s right (None: the row centred on the view axis)."""
    right = [b @ cam.right for b in boxes]
    near = [depth + b @ cam.forward for b in boxes]

    def lay(first_x):
        xs, hi, lo = [], None, None
        for r, d in zip(right, near):
            if hi is None and start is None:
                x = first_x
            else:
                # Every corner at or right of (edge + gap) on the image: (x + r) / d >= edge + gap.
                edge = hi if hi is not None else start
                x = float(np.max((edge + gap) * d - r))
            xs.append(x)
            s = (x + r) / d
            lo = float(s.min()) if lo is None else lo
            hi = float(s.max())
        return xs, lo, hi

    if start is not None:
        return lay(0.0)
    # Centre the row: its span's middle at 0 rises with the first box's offset (bisection).
    a, b = -100.0 * depth, 100.0 * depth
    for _ in range(80):
        mid = 0.5 * (a + b)
        _, lo, hi = lay(mid)
        a, b = (a, mid) if lo + hi > 0 else (mid, b)
    return lay(0.5 * (a + b))


def arrange(objects, models, cam, distance: float = 2.0, gap: float = GAP, start: float | None = None,
            tan_half_width: float | None = None) -> float:
    """Place ``objects`` (their ``position`` is set) in a row across the view of ``cam``.

    Parameters
    ----------
    objects : list of ObjectParams
        The objects to place, left to right.
    models : list of Model
        Their loaded models (for the boxes).
    cam : uwmr.render.camera.Camera
        The view (forward, right, up and its field of view).
    distance : float
        Metres in front of the camera of the row (more when it is too wide for the view).
    gap : float
        Metres between neighbouring boxes, as seen from ``distance``.
    start : float, optional
        Begin right of this image position (tan-space, e.g. the right edge of what is already in
        the view) instead of centring the row.
    tan_half_width : float, optional
        tan of half the view's width; default the camera's.

    Returns
    -------
    float
        The right edge of the row on the image (tan-space), for a next :func:`arrange` to start at.
    """
    if not objects:
        return start if start is not None else 0.0
    boxes = [object_box(o, m) for o, m in zip(objects, models)]
    tan_w = tan_half_width if tan_half_width is not None else cam.tan_half()[0]
    # In front of the camera however deep a box is.
    depth = max(distance, max(float(-(b @ cam.forward).min()) for b in boxes) + 0.2)
    for _ in range(8):
        xs, lo, hi = _row(boxes, cam, depth, gap / distance, start)
        wide = (hi - lo) / (2 * tan_w * VIEW_SHARE) if start is None else 1.0
        if wide <= 1.0 + 1e-6:
            break
        depth *= wide
    for o, box, x in zip(objects, boxes, xs):
        # The box's middle on the view axis (vertically) at ``depth`` along it.
        up = 0.5 * float((box @ cam.up).min() + (box @ cam.up).max())
        p = np.asarray(cam.position, float) + cam.forward * depth + cam.right * x - cam.up * up
        o.position = [round(float(v), 4) for v in p]
    return hi


def image_right_edge(objects, models, cam) -> float | None:
    """The rightmost image position (tan-space) of the boxes of ``objects`` in front of ``cam``,
    or None when none is in front (where *Add model* puts the next one)."""
    edge = None
    for o, m in zip(objects, models):
        box = object_box(o, m) + np.asarray(o.position, float) - np.asarray(cam.position, float)
        d = box @ cam.forward
        if d.min() <= 0.05:
            continue
        s = float(((box @ cam.right) / d).max())
        edge = s if edge is None else max(edge, s)
    return edge


def fits_in_view(edge: float, cam) -> bool:
    return math.isfinite(edge) and edge < cam.tan_half()[0] * VIEW_SHARE
