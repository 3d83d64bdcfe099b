"""Object transforms: placement from the scene and the procedural swim of ``animation = "swim"``.

The paper's fish "swam with a semi-random motion" (§5.2). Here each swimming object follows a smooth
seeded path inside a box around its position — a sum of sines of incommensurate frequencies per axis,
so it never repeats exactly — heads along its velocity, and undulates its body in the vertex shader
(``shaders/lib/swim.glsl``). Everything is a pure function of time and seed (ARCHITECTURE: time is injected).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scene import ObjectParams

_OCTAVES = 3


def euler_xyz(deg) -> np.ndarray:
    """Rotation matrix of XYZ Euler angles in degrees, applied X first, then Y, then Z (Rz·Ry·Rx)."""
    x, y, z = np.radians(np.asarray(deg, dtype=np.float64))
    cx, sx, cy, sy, cz, sz = math.cos(x), math.sin(x), math.cos(y), math.sin(y), math.cos(z), math.sin(z)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class SwimPath:
    """A seeded smooth path: position(t) inside centre ± extent, with a typical speed."""

    center: np.ndarray
    extent: np.ndarray
    speed: float
    seed: int

    def _terms(self):
        rng = np.random.default_rng(self.seed)
        amps = rng.uniform(0.5, 1.0, (3, _OCTAVES)) / np.arange(1, _OCTAVES + 1)
        amps /= amps.sum(axis=1, keepdims=True)          # each axis stays within [-1, 1]
        # Base angular frequency so that the typical speed is `speed` for the box's size (an
        # axis term a*sin(w t) has mean speed ~ 0.64 a w; the amplitudes of an axis sum to 1).
        size = max(float(np.linalg.norm(self.extent)), 1e-6)
        base = self.speed / (0.64 * size)
        freqs = base * rng.uniform(0.7, 1.3, (3, 1)) * np.array([1.0, 1.618, 2.718])[None, :] ** 0.5
        phases = rng.uniform(0, 2 * np.pi, (3, _OCTAVES))
        return amps, freqs, phases

    def position(self, t: float) -> np.ndarray:
        amps, freqs, phases = self._terms()
        return self.center + self.extent * np.sum(amps * np.sin(freqs * t + phases), axis=1)

    def velocity(self, t: float) -> np.ndarray:
        amps, freqs, phases = self._terms()
        return self.extent * np.sum(amps * freqs * np.cos(freqs * t + phases), axis=1)


def heading(velocity) -> np.ndarray:
    """Rotation that turns +X (the object's forward after its own rotation) along ``velocity``.

    Yaw about +Y follows the horizontal velocity; pitch is limited to ±35° so a fish never swims
    straight up; there is no roll.
    """
    v = np.asarray(velocity, dtype=np.float64)
    horiz = math.hypot(v[0], v[2])
    yaw = math.atan2(-v[2], v[0]) if horiz > 1e-9 else 0.0
    pitch = max(-math.radians(35), min(math.radians(35), math.atan2(v[1], max(horiz, 1e-9))))
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    r_yaw = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    r_pitch = np.array([[cp, -sp, 0], [sp, cp, 0], [0, 0, 1]])
    return r_yaw @ r_pitch


@dataclass
class ObjectPose:
    """Where an object is at one instant: model -> world is T(position) · rotation · scale · T(-center).

    ``center`` is the model-space point placed at ``position`` (the rest-pose box centre when the
    object has ``fit``, else the model's origin); ``rotation`` includes the swim heading.
    """

    position: np.ndarray       # (3,) world position of ``center``
    rotation: np.ndarray       # (3, 3)
    scale: float               # uniform: the object's scale times its fit factor
    center: np.ndarray         # (3,) model space
    swim_phase: float = 0.0    # radians of the body undulation; 0 for static objects

    @property
    def model_matrix(self) -> np.ndarray:
        """(4, 4) float64, model -> world."""
        m = np.eye(4)
        m[:3, :3] = self.rotation * self.scale
        m[:3, 3] = np.asarray(self.position, float) - m[:3, :3] @ np.asarray(self.center, float)
        return m


def fit_transform(obj: ObjectParams, bounds) -> tuple:
    """(scale factor, model-space centre) of ``obj.fit``: the longest side of the rest-pose box
    ``bounds`` becomes ``fit`` metres and its centre goes to the object's position; (1, origin)
    when ``fit`` is 0 or no bounds are known."""
    if obj.fit <= 0 or bounds is None:
        return 1.0, np.zeros(3)
    b = np.asarray(bounds, float)
    longest = float(np.max(b[1] - b[0]))
    return (obj.fit / longest if longest > 1e-12 else 1.0), (b[0] + b[1]) / 2.0


def object_pose(obj: ObjectParams, t: float, scene_seed: int = 0, bounds=None) -> ObjectPose:
    """The pose of ``obj`` at time ``t``: T · heading · R(rotation) · S(scale · fit) · T(-centre).

    ``bounds`` is the model's rest-pose box (2, 3), needed for ``obj.fit``.
    """
    rot = euler_xyz(obj.rotation)
    factor, center = fit_transform(obj, bounds)
    scale = obj.scale * factor
    if obj.animation == "swim":
        path = SwimPath(np.asarray(obj.position, float), np.asarray(obj.swim_extent, float),
                        obj.swim_speed, obj.seed * 7919 + scene_seed)
        # Tail beats faster for a faster swimmer: 1 Hz plus ~2 beats per body length travelled.
        # A constant frequency keeps the phase smooth in t.
        phase = 2 * np.pi * t * (1.0 + 2.0 * obj.swim_speed / max(obj.scale, 1e-6))
        return ObjectPose(path.position(t), heading(path.velocity(t)) @ rot, scale, center, phase)
    return ObjectPose(np.asarray(obj.position, float), rot, scale, center, 0.0)
