"""Interactions with the fish (paper §5: interaction raised presence in the study), shared by the
window (mouse) and the headset (controllers): food dropped in the water draws the swimming fish to
it; a fish can be grabbed and moved, and while held it is drawn where the hand puts it."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .animation import ObjectPose, euler_xyz, heading

#: Seconds for the fish to turn to the food, how long they stay, and how long they take to leave.
FOOD_ARRIVE, FOOD_STAY, FOOD_LEAVE = 1.5, 5.0, 1.5
#: How close to the food the fish come (share of the way from their path), and their spacing (m).
FOOD_PULL, FOOD_SPACING = 0.85, 0.35


def _smooth(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


class Interaction:
    """Food and grab state; :meth:`pose_hook` is installed as the renderer's ``pose_hook``."""

    def __init__(self):
        self.food = None        # (world point, video time it was dropped)
        self.grabbed = None     # (object index, distance from the camera)
        #: Object index -> world position it is held at (a headset hand carrying it): drawn there,
        #: in place of its own path, until released.
        self.held: dict = {}

    def drop_food(self, point, t: float) -> None:
        self.food = (np.asarray(point, float), float(t))

    def food_weight(self, t: float) -> float:
        """0 with no food; rises to 1 as the fish arrive, falls back to 0 when they leave."""
        if self.food is None:
            return 0.0
        age = t - self.food[1]
        if age < 0 or age > FOOD_ARRIVE + FOOD_STAY + FOOD_LEAVE:
            return 0.0
        return _smooth(age / FOOD_ARRIVE) * (1.0 - _smooth((age - FOOD_ARRIVE - FOOD_STAY) / FOOD_LEAVE))

    def pose_hook(self, index: int, obj, pose: ObjectPose, t: float) -> ObjectPose:
        if index in self.held:
            return dataclasses.replace(pose, position=np.asarray(self.held[index], float))
        w = self.food_weight(t) if obj.animation == "swim" else 0.0
        if w <= 0.0:
            return pose
        food = self.food[0]
        # Each fish keeps its own place around the food so they do not overlap.
        a = index * 2.39996  # golden angle
        target = food + FOOD_SPACING * np.array([math.cos(a), 0.3 * math.sin(2 * a), math.sin(a)])
        pos = np.asarray(pose.position, float)
        new = pos + FOOD_PULL * w * (target - pos)
        rotation = pose.rotation
        to_food = food - new
        dist = float(np.linalg.norm(to_food))
        if dist > 1e-3:
            # Turn from the path's heading (the model's +X after its rotation) towards the food.
            rot = euler_xyz(obj.rotation)
            forward = (rotation @ rot.T)[:, 0]
            direction = (1.0 - w) * forward + w * to_food / dist
            if np.linalg.norm(direction) > 1e-6:
                rotation = heading(direction) @ rot
        return dataclasses.replace(pose, position=new, rotation=rotation)
