"""Keyframe sampling of glTF animation channels (glTF 2.0 §3.11 and Appendix C "Interpolation").

- ``STEP``: the value of the last keyframe at or before t.
- ``LINEAR``: linear interpolation; rotations (unit quaternions, x y z w) by spherical linear
  interpolation along the shorter arc.
- ``CUBICSPLINE``: cubic Hermite spline; each keyframe holds (in-tangent, value, out-tangent) and
  the tangents are scaled by the keyframe interval:
  ``p(s) = (2s³−3s²+1)·v_k + (s³−2s²+s)·td·b_k + (−2s³+3s²)·v_k+1 + (s³−s²)·td·a_k+1``
  with ``td = t_k+1 − t_k``, ``s = (t − t_k)/td``, ``b_k`` the out-tangent of keyframe k and
  ``a_k+1`` the in-tangent of keyframe k+1; rotations are normalised afterwards.

Before the first keyframe the first value holds, after the last the last value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

INTERPOLATIONS = ("LINEAR", "STEP", "CUBICSPLINE")


@dataclass
class Channel:
    """One animated property of one node.

    ``times`` (k,) strictly increasing seconds; ``values`` (k, n) for LINEAR/STEP or (k, 3, n) for
    CUBICSPLINE (in-tangent, value, out-tangent); ``path`` is translation, rotation, scale or weights.
    """

    node: int
    path: str
    times: np.ndarray
    values: np.ndarray
    interpolation: str = "LINEAR"


def slerp(q0: np.ndarray, q1: np.ndarray, s: float) -> np.ndarray:
    """Spherical linear interpolation of unit quaternions along the shorter arc."""
    q0 = np.asarray(q0, np.float64)
    q1 = np.asarray(q1, np.float64)
    d = float(np.dot(q0, q1))
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:  # nearly equal: linear and normalised (sin θ → 0)
        q = q0 + s * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(min(d, 1.0))
    sin = np.sin(theta)
    return (np.sin((1.0 - s) * theta) * q0 + np.sin(s * theta) * q1) / sin


def sample(channel: Channel, t: float) -> np.ndarray:
    """The channel's value at time ``t`` (float64, normalised for rotations)."""
    times = channel.times
    vals = np.asarray(channel.values, np.float64)
    cubic = channel.interpolation == "CUBICSPLINE"
    rotation = channel.path == "rotation"

    def value(k):
        return vals[k, 1] if cubic else vals[k]

    if len(times) == 1 or t <= times[0]:
        out = value(0)
    elif t >= times[-1]:
        out = value(len(times) - 1)
    else:
        k = int(np.searchsorted(times, t, side="right")) - 1
        t0, t1 = float(times[k]), float(times[k + 1])
        td = t1 - t0
        s = (t - t0) / td
        if channel.interpolation == "STEP":
            out = vals[k]
        elif cubic:
            s2, s3 = s * s, s * s * s
            out = ((2 * s3 - 3 * s2 + 1) * vals[k, 1] + (s3 - 2 * s2 + s) * td * vals[k, 2]
                   + (-2 * s3 + 3 * s2) * vals[k + 1, 1] + (s3 - s2) * td * vals[k + 1, 0])
        elif rotation:
            out = slerp(vals[k], vals[k + 1], s)
        else:
            out = (1.0 - s) * vals[k] + s * vals[k + 1]
    if rotation:
        n = np.linalg.norm(out)
        out = out / n if n > 1e-12 else np.array([0.0, 0.0, 0.0, 1.0])
    return np.array(out, np.float64)
