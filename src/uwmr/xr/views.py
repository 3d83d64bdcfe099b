"""Headset views as plain numbers: a pose (position, orientation quaternion x, y, z, w) and an
asymmetric field of view (angle_left/right/up/down, radians, left and down negative), in OpenXR's
reference-space axes, which are uwmr's world axes (+Y up, -Z forward, right-handed, metres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..render.camera import quat_matrix


@dataclass
class EyeView:
    """One eye at one display time, as ``xrLocateViews`` gives it."""

    position: tuple        # m
    orientation: tuple     # quaternion x, y, z, w
    fov: tuple             # angle_left, angle_right, angle_up, angle_down (rad)

    @classmethod
    def from_xr(cls, view) -> "EyeView":
        p, o, f = view.pose.position, view.pose.orientation, view.fov
        return cls((p.x, p.y, p.z), (o.x, o.y, o.z, o.w),
                   (f.angle_left, f.angle_right, f.angle_up, f.angle_down))

    @property
    def rotation(self) -> np.ndarray:
        return quat_matrix(self.orientation)

    def directions(self, width: int, height: int) -> np.ndarray:
        """Unit world directions (height, width, 3) through each pixel centre, top row first."""
        left, right, up, down = (math.tan(a) for a in self.fov)
        x = left + (np.arange(width) + 0.5) / width * (right - left)
        y = up - (np.arange(height) + 0.5) / height * (up - down)
        d = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -1.0), axis=-1)
        d = d @ self.rotation.T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points, width: int, height: int) -> np.ndarray:
        """Pixel coordinates (x right, y down from the top) of world ``points`` (n, 3); NaN
        behind the eye."""
        p = (np.asarray(points, float) - np.asarray(self.position)) @ self.rotation  # view space
        left, right, up, down = (math.tan(a) for a in self.fov)
        with np.errstate(divide="ignore", invalid="ignore"):
            xs, ys = p[:, 0] / -p[:, 2], p[:, 1] / -p[:, 2]
            px = (xs - left) / (right - left) * width
            py = (up - ys) / (up - down) * height
        out = np.stack([px, py], axis=1)
        out[p[:, 2] >= 0] = np.nan
        return out

    def to_dict(self) -> dict:
        return {"pose": {"position": [float(v) for v in self.position],
                         "orientation": [float(v) for v in self.orientation]},
                "fov": dict(zip(("angle_left", "angle_right", "angle_up", "angle_down"),
                                (float(v) for v in self.fov)))}

    @classmethod
    def from_dict(cls, d: dict) -> "EyeView":
        f = d["fov"]
        return cls(tuple(d["pose"]["position"]), tuple(d["pose"]["orientation"]),
                   (f["angle_left"], f["angle_right"], f["angle_up"], f["angle_down"]))
