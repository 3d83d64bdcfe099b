"""The sun's temporal smoothing as a function of a fixed window of frames.

:class:`SunTracker` is an exponential moving average: its state at frame ``i`` depends on every
frame before it, so a render split into time chunks (``uwmr render --workers``) could not give the
frames of one process. :class:`WindowedSunTracker` makes the smoothed sun of frame ``i`` a pure
function of the raw detections of frames ``i - W + 1 .. i``: it replays a fresh :class:`SunTracker`
over that window at every frame. The frames dropped from the window would carry a weight of at most
``smoothing ** W`` in the moving average; ``W`` is chosen so that this is below one 8-bit level
(1/256), so the light matches the unbounded average to within what an 8-bit output shows.
A chunk starting at frame ``a`` feeds the frames ``a - W + 1 .. a - 1`` before its first one
(``Renderer.warm_up``), and its frames then equal those of one process.
"""

from __future__ import annotations

import math
from collections import deque

from .sun_estimate import SunEstimate
from .sun_tracker import SunTracker

#: Weight below which the frames before the window are left out (one 8-bit level).
WINDOW_TOLERANCE = 1.0 / 256.0
#: The longest window, frames (``lighting.sun_smoothing`` up to 0.99 would otherwise ask for 552);
#: at 30 fps four seconds of history, also the most a chunk decodes before its start.
MAX_WINDOW = 120


def window_frames(smoothing: float) -> int:
    """The frames in the window for ``smoothing`` (the weight of the previous state, in [0, 1)).

    The smallest ``W >= 1`` with ``smoothing ** W <= WINDOW_TOLERANCE``, at most ``MAX_WINDOW``.
    """
    if smoothing <= 0.0:
        return 1
    w = math.ceil(math.log(WINDOW_TOLERANCE) / math.log(smoothing))
    return int(min(max(w, 1), MAX_WINDOW))


class WindowedSunTracker:
    """A :class:`SunTracker` whose result at each frame depends only on the last ``W`` frames.

    Parameters
    ----------
    smoothing : float
        Weight of the previous state, in [0, 1), as for :class:`SunTracker`; it sets the window
        (:func:`window_frames`).
    """

    def __init__(self, smoothing: float = 0.8):
        self._inner = SunTracker(smoothing=smoothing)
        self._history: deque = deque()
        self.smoothing = smoothing

    @property
    def smoothing(self) -> float:
        return self._inner.smoothing

    @smoothing.setter
    def smoothing(self, value: float) -> None:
        if value != getattr(self, "_smoothing", None):
            self._inner.smoothing = value
            self._smoothing = value
            self.window = window_frames(self._inner.smoothing)
            while len(self._history) > self.window:
                self._history.popleft()

    def reset(self) -> None:
        """Forget the history (a seek backwards, a new source)."""
        self._history.clear()
        self._inner.reset()

    @property
    def current(self) -> SunEstimate:
        """The last reported estimate (not found before any frame was fed)."""
        return self._inner.current

    def update(self, estimate: SunEstimate) -> SunEstimate:
        """Feed one frame's raw detection; returns the sun smoothed over the window ending here."""
        self._history.append(estimate)
        if len(self._history) > self.window:
            self._history.popleft()
        self._inner.reset()
        result = SunEstimate.none()
        for e in self._history:
            result = self._inner.update(e)
        return result
