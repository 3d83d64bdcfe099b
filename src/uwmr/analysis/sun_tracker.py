"""Temporal smoothing of the per-frame sun estimates, so the light does not jitter.

An exponential moving average, direction on the sphere by normalised lerp;
:mod:`uwmr.analysis.sun_window` bounds it to a fixed window of frames for chunked renders.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, check_float
from .sun_estimate import SunEstimate

__all__ = ["SunTracker"]


class SunTracker:
    """Temporal smoothing of per-frame sun estimates so the light does not jitter.

    Direction is smoothed by normalised lerp (an exponential moving average on the sphere),
    colour, intensity and solid angle by an exponential moving average:
    ``state = smoothing * state + (1 - smoothing) * new``. A found sun after a not-found one,
    or a jump larger than ``snap_deg`` (a cut in the video), is adopted at once. After a miss the
    last sun is kept for ``hold_frames`` frames, then "not found" is reported.

    Parameters
    ----------
    smoothing : float
        Weight of the previous state, in [0, 1); 0 disables smoothing.
    hold_frames : int
        Number of consecutive misses that still report the last sun.
    snap_deg : float
        Jumps of more than this many degrees are adopted without smoothing.
    """

    def __init__(self, smoothing: float = 0.8, hold_frames: int = 5, snap_deg: float = 45.0):
        self.smoothing = check_float("smoothing", smoothing, 0.0, 0.999999)
        if not isinstance(hold_frames, (int, np.integer)) or hold_frames < 0:
            raise ParameterError(f"hold_frames must be an integer >= 0, got {hold_frames!r}")
        self.hold_frames = int(hold_frames)
        self.snap_deg = check_float("snap_deg", snap_deg, 0.0, 180.0)
        self.reset()

    def reset(self) -> None:
        """Forget the history."""
        self._state: SunEstimate | None = None
        self._misses = 0

    @property
    def current(self) -> SunEstimate:
        """The last reported estimate (not found before any sun was seen)."""
        return self._state if self._state is not None else SunEstimate.none()

    def update(self, estimate: SunEstimate) -> SunEstimate:
        """Feed one frame's estimate and get the smoothed one.

        Parameters
        ----------
        estimate : SunEstimate
            This frame's detection.

        Returns
        -------
        SunEstimate
            The smoothed estimate.
        """
        if not isinstance(estimate, SunEstimate):
            raise ParameterError(f"SunTracker.update needs a SunEstimate, got {type(estimate).__name__}")
        if not estimate.found:
            self._misses += 1
            if self._state is not None and self._misses <= self.hold_frames:
                return self._state
            self._state = None
            return SunEstimate.none()
        self._misses = 0
        prev = self._state
        new_d = np.asarray(estimate.direction, dtype=np.float64)
        if prev is None:
            self._state = SunEstimate.from_direction(
                new_d, estimate.color, estimate.intensity, estimate.solid_angle
            )
            return self._state
        old_d = np.asarray(prev.direction, dtype=np.float64)
        angle = math.degrees(math.acos(float(np.clip(np.dot(old_d, new_d), -1.0, 1.0))))
        s = 0.0 if angle > self.snap_deg else self.smoothing
        d = s * old_d + (1.0 - s) * new_d
        if np.linalg.norm(d) < 1e-9:  # opposite directions: take the new one
            d = new_d
        col = s * np.asarray(prev.color) + (1.0 - s) * np.asarray(estimate.color)
        inten = s * prev.intensity + (1.0 - s) * estimate.intensity
        omega = s * prev.solid_angle + (1.0 - s) * estimate.solid_angle
        self._state = SunEstimate.from_direction(d, col, inten, omega)
        return self._state
