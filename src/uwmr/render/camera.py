"""Cameras: a pose (position, orientation) and a projection (field of view, near and far planes).

The scene's camera is the 360° camera's point of view turned by yaw and pitch with a vertical
field of view (symmetric frustum). A headset eye is a general pose, its orientation a quaternion
(x, y, z, w), with an asymmetric field of view given as four angles as OpenXR's ``XrFovf``
(``angle_left``, ``angle_right``, ``angle_up``, ``angle_down`` in radians; left and down negative).
Axes as everywhere in uwmr (and OpenXR's): +Y up, +X right, the camera looks along its local -Z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def perspective(fov_y_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    f = 1.0 / math.tan(math.radians(fov_y_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def frustum(tan_left: float, tan_right: float, tan_down: float, tan_up: float, near: float,
            far: float) -> np.ndarray:
    """The OpenGL projection of an asymmetric frustum given by the tangents of its four half-angles
    (``glFrustum`` with the planes at ``near * tan``; OpenXR's ``XrMatrix4x4f_CreateProjectionFov``)."""
    w, h = tan_right - tan_left, tan_up - tan_down
    m = np.zeros((4, 4))
    m[0, 0], m[0, 2] = 2.0 / w, (tan_right + tan_left) / w
    m[1, 1], m[1, 2] = 2.0 / h, (tan_up + tan_down) / h
    m[2, 2], m[2, 3] = (far + near) / (near - far), 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def quat_matrix(q) -> np.ndarray:
    """The 3×3 rotation of unit quaternion ``q`` = (x, y, z, w) (normalised here)."""
    x, y, z, w = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def look_at(eye, target, up) -> np.ndarray:
    eye, target, up = (np.asarray(a, float) for a in (eye, target, up))
    f = target - eye
    f /= np.linalg.norm(f)
    r = np.cross(f, up)
    if np.linalg.norm(r) < 1e-9:  # looking along up: pick any perpendicular
        r = np.cross(f, [1.0, 0, 0] if abs(f[0]) < 0.9 else [0, 0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = r, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


@dataclass
class Camera:
    """A pinhole camera: pose and projection.

    Built from ``yaw``/``pitch``/``fov``/``aspect`` (the scene's camera, a symmetric frustum), or
    with :meth:`from_pose` from a position, a quaternion and four field-of-view angles (a headset
    eye). ``orientation`` and ``fov_angles`` left ``None`` mean the yaw/pitch and fov/aspect form.
    """

    yaw: float = 0.0     # deg, positive turns right (towards +X)
    pitch: float = 0.0   # deg, positive looks up
    fov: float = 90.0    # vertical, deg
    aspect: float = 16 / 9
    near: float = 0.05
    far: float = 500.0
    position: tuple = (0.0, 0.0, 0.0)  # the eye (m): the 360° camera is at the origin; stereo moves it
    #: (x, y, z, w) rotation from the camera's axes to the world's; None: from yaw and pitch.
    orientation: tuple | None = None
    #: (angle_left, angle_right, angle_up, angle_down) in radians (left and down negative), the
    #: OpenXR ``XrFovf``; None: the symmetric frustum of ``fov`` and ``aspect``.
    fov_angles: tuple | None = None

    @classmethod
    def from_pose(cls, position, orientation, fov_angles, near: float = 0.05,
                  far: float = 500.0) -> "Camera":
        """A camera at ``position`` (m) turned by quaternion ``orientation`` (x, y, z, w), with the
        asymmetric field of view ``fov_angles`` = (left, right, up, down) in radians (OpenXR's
        ``XrPosef`` and ``XrFovf``: the camera looks along its local -Z, +Y up)."""
        left, right, up, down = (float(a) for a in fov_angles)
        if not (left < right and down < up):
            raise ValueError(f"fov_angles {tuple(fov_angles)}: expected left < right and down < up")
        if not (-math.pi / 2 < left and right < math.pi / 2 and -math.pi / 2 < down and up < math.pi / 2):
            raise ValueError(f"fov_angles {tuple(fov_angles)}: each angle must be within ±90°")
        q = np.asarray(orientation, float)
        if q.shape != (4,) or not np.isfinite(q).all() or np.linalg.norm(q) < 1e-9:
            raise ValueError(f"orientation {tuple(orientation)}: expected a quaternion (x, y, z, w)")
        aspect = (math.tan(right) - math.tan(left)) / (math.tan(up) - math.tan(down))
        return cls(fov=math.degrees(up - down), aspect=aspect, near=near, far=far,
                   position=tuple(float(v) for v in position),
                   orientation=tuple(float(v) for v in q / np.linalg.norm(q)),
                   fov_angles=(left, right, up, down))

    @property
    def forward(self) -> np.ndarray:
        if self.orientation is not None:
            return -quat_matrix(self.orientation)[:, 2]
        y, p = math.radians(self.yaw), math.radians(self.pitch)
        return np.array([math.sin(y) * math.cos(p), math.sin(p), -math.cos(y) * math.cos(p)])

    @property
    def right(self) -> np.ndarray:
        if self.orientation is not None:
            return quat_matrix(self.orientation)[:, 0]
        y = math.radians(self.yaw)
        return np.array([math.cos(y), 0.0, math.sin(y)])

    @property
    def up(self) -> np.ndarray:
        if self.orientation is not None:
            return quat_matrix(self.orientation)[:, 1]
        return np.cross(self.right, self.forward)

    def view(self) -> np.ndarray:
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = self.right, self.up, -self.forward
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.position, float)
        return m

    def tangents(self) -> tuple:
        """(left, right, down, up): the tangents of the frustum's half-angles (left, down < 0)."""
        if self.fov_angles is None:
            tx, ty = self.tan_half()
            return (-tx, tx, -ty, ty)
        left, right, up, down = self.fov_angles
        return (math.tan(left), math.tan(right), math.tan(down), math.tan(up))

    def projection(self) -> np.ndarray:
        if self.fov_angles is None:
            return perspective(self.fov, self.aspect, self.near, self.far)
        return frustum(*self.tangents(), self.near, self.far)

    def view_proj(self) -> np.ndarray:
        return self.projection() @ self.view()

    def tan_half(self) -> tuple:
        """Half the frustum's extent in x and y, in tangents (tan(fov/2) for a symmetric one)."""
        if self.fov_angles is None:
            t = math.tan(math.radians(self.fov) / 2)
            return (t * self.aspect, t)
        left, right, down, up = self.tangents()
        return ((right - left) / 2, (up - down) / 2)

    def tan_center(self) -> tuple:
        """The frustum's centre in tangents (0, 0 for a symmetric one): ray = forward +
        (ndc * tan_half + tan_center) along right and up (``lib/depth.glsl`` ``view_dir``)."""
        if self.fov_angles is None:
            return (0.0, 0.0)
        left, right, down, up = self.tangents()
        return ((right + left) / 2, (up + down) / 2)

    def rays(self, ndc_x, ndc_y) -> np.ndarray:
        """Unnormalised world directions through normalised device coordinates (arrays, y up), as
        the shaders rebuild them (the numpy reference of ``view_dir``)."""
        (tx, ty), (cx, cy) = self.tan_half(), self.tan_center()
        ndc_x, ndc_y = np.asarray(ndc_x, float)[..., None], np.asarray(ndc_y, float)[..., None]
        return self.forward + (ndc_x * tx + cx) * self.right + (ndc_y * ty + cy) * self.up


def scene_camera(params, aspect: float) -> Camera:
    """The camera of the scene's ``[camera]`` section: yaw, pitch and fov, or with
    ``fov_angles`` (not all 0) a headset eye's pose and asymmetric field of view (``uwmr xr
    --record``); an all-0 ``orientation`` is no rotation."""
    if any(params.fov_angles):
        q = params.orientation if any(params.orientation) else (0.0, 0.0, 0.0, 1.0)
        return Camera.from_pose(params.position, q, params.fov_angles)
    return Camera(params.yaw, params.pitch, params.fov, aspect)
