"""The viewer's camera at the 360° camera's position (the origin): yaw, pitch, vertical fov."""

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
    yaw: float = 0.0     # deg, positive turns right (towards +X)
    pitch: float = 0.0   # deg, positive looks up
    fov: float = 90.0    # vertical, deg
    aspect: float = 16 / 9
    near: float = 0.05
    far: float = 500.0
    position: tuple = (0.0, 0.0, 0.0)  # the eye (m): the 360° camera is at the origin; stereo moves it

    @property
    def forward(self) -> np.ndarray:
        y, p = math.radians(self.yaw), math.radians(self.pitch)
        return np.array([math.sin(y) * math.cos(p), math.sin(p), -math.cos(y) * math.cos(p)])

    @property
    def right(self) -> np.ndarray:
        y = math.radians(self.yaw)
        return np.array([math.cos(y), 0.0, math.sin(y)])

    @property
    def up(self) -> np.ndarray:
        return np.cross(self.right, self.forward)

    def view(self) -> np.ndarray:
        m = np.eye(4)
        m[0, :3], m[1, :3], m[2, :3] = self.right, self.up, -self.forward
        m[:3, 3] = -m[:3, :3] @ np.asarray(self.position, float)
        return m

    def projection(self) -> np.ndarray:
        return perspective(self.fov, self.aspect, self.near, self.far)

    def view_proj(self) -> np.ndarray:
        return self.projection() @ self.view()

    def tan_half(self) -> tuple:
        t = math.tan(math.radians(self.fov) / 2)
        return (t * self.aspect, t)
