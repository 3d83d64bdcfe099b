"""Omni-directional stereo (ODS) for equirect stereo output (issue 25; ARCHITECTURE "Stereo 360°").

In an ODS image every direction d has its own eye: on the circle of diameter ``camera.ipd`` around
the camera, at right angles to d's horizontal part (the left eye on the left of the direction of
view), so a point at horizontal distance r appears in the left eye at azimuth φ + asin(ipd / 2r)
and in the right eye at φ − asin(ipd / 2r). Towards the poles the baseline fades to 0
(``camera.ods_fade``): exact ODS below the fade's start elevation, a smooth step to 0 at its end.

The renderer keeps the six cube faces of an equirect eye, all at the camera; the camera passes move
each vertex instead (``lib/ods.glsl`` ``ods_eye``): a point p is drawn at p − e(p), e the eye that
sees p (the tangent point of p's vertical plane on the circle), which puts p where its ODS ray
shows it, at that ray's distance, whatever the face. The per-pixel passes (the ground shadows of the
composite, the god-ray march) start their rays at ``ods_origin``. This module is the numpy
reference of both and the uniforms' binding.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..gl.utils import set_uniform


@dataclass(frozen=True)
class Ods:
    """The ODS of an equirect eye: ``half`` the signed half baseline (m; −ipd/2 the left eye, +ipd/2
    the right) and ``fade`` the (start, end) elevations of the pole fade (deg)."""

    half: float
    fade: tuple = (60.0, 90.0)

    def eye(self, index: int) -> "Ods":
        """This baseline for eye ``index`` (0 the left, 1 the right)."""
        return Ods(-abs(self.half) if index == 0 else abs(self.half), tuple(self.fade))


def fade(elevation, start_deg: float, end_deg: float) -> np.ndarray:
    """The share of the baseline kept at ``elevation`` (rad): 1 below ``start_deg``, a smooth step
    (3t² − 2t³) down to 0 at ``end_deg``."""
    a, b = math.radians(start_deg), math.radians(end_deg)
    t = np.clip((np.abs(elevation) - a) / max(b - a, 1e-6), 0.0, 1.0)
    return 1.0 - t * t * (3.0 - 2.0 * t)


def ods_eye(p, ods: Ods) -> np.ndarray:
    """The eye (m, relative to the camera) that sees point ``p`` (..., 3) in the eye of ``ods``."""
    p = np.asarray(p, float)
    r = np.hypot(p[..., 0], p[..., 2])
    h = ods.half * fade(np.arctan2(p[..., 1], r), *ods.fade)
    rad = np.minimum(np.abs(h), 0.999 * r)
    safe = np.where(r > 0, r, 1.0)
    a = np.stack([p[..., 0], p[..., 2]], -1) / safe[..., None]
    q = np.stack([-a[..., 1], a[..., 0]], -1)
    c = rad / safe
    e = rad[..., None] * (c[..., None] * a + (np.sign(h) * np.sqrt(1.0 - c * c))[..., None] * q)
    return np.stack([e[..., 0], np.zeros_like(r), e[..., 1]], -1)


def ods_origin(d, half: float, fade_deg=(60.0, 90.0)) -> np.ndarray:
    """The eye of the ODS ray in direction ``d`` (..., 3) for signed half baseline ``half``."""
    d = np.asarray(d, float)
    rh = np.hypot(d[..., 0], d[..., 2])
    k = half * fade(np.arctan2(d[..., 1], rh), *fade_deg) / np.where(rh > 1e-6, rh, np.inf)
    return k[..., None] * np.stack([-d[..., 2], np.zeros_like(rh), d[..., 0]], -1)


def disparity(p, ipd: float, fade_deg=(60.0, 90.0)) -> np.ndarray:
    """Azimuth disparity (rad), left eye minus right, of point ``p``: 2 asin(f · ipd / 2r), f the
    fade at p's elevation and r its horizontal distance from the camera's vertical axis."""
    p = np.asarray(p, float)
    r = np.hypot(p[..., 0], p[..., 2])
    f = fade(np.arctan2(p[..., 1], r), *fade_deg)
    return 2.0 * np.arcsin(np.minimum(f * ipd / 2.0 / r, 1.0))


#: An object whose bounding sphere comes within this horizontal distance (m) of the camera's
#: vertical axis has its edges split in an ODS eye (shaders/object.tesc): unsplit, a 0.5 m fish's
#: edges bend by ≤ 0.07° beyond it (benchmarks/ods_edge_error.py; a 3840-px pixel is 0.094°), by
#: up to 0.43° nearer. Tessellating costs ~7x the object pass on llvmpipe, so only there.
NEAR_AXIS = 0.5


def near_axis(centre, radius: float) -> bool:
    """Whether an object (bounding sphere) comes within :data:`NEAR_AXIS` of the vertical axis."""
    return math.hypot(float(centre[0]), float(centre[2])) - float(radius) < NEAR_AXIS


def bind_ods(prog, ods: Ods | None) -> None:
    """Uniforms of ``lib/ods.glsl`` (``None``: no stereo, every ray from the camera)."""
    set_uniform(prog, "u_ods_half", float(ods.half) if ods is not None else 0.0)
    fade_deg = ods.fade if ods is not None else (90.0, 90.0)
    set_uniform(prog, "u_ods_fade", tuple(math.radians(v) for v in fade_deg))
