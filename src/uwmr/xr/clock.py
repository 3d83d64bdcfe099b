"""Video time from the runtime's display clock.

A headset frame shows the video at the time the frame will be on the display (the predicted display
time of ``xrWaitFrame``), not at a frame counter's: when the runtime skips a display period the
video skips with it and never slows down, and the sound (which runs on wall time) stays in sync.
"""

from __future__ import annotations

from dataclasses import dataclass

NS = 1e-9


@dataclass
class VideoClock:
    """Maps predicted display times (ns, ``XrTime``) to video times (s).

    The first display time shown is ``start``; later ones are ``start`` plus the display time
    elapsed since, wrapped to the video's ``duration`` when it loops and held at its end when it
    does not. ``duration`` 0 (a still image) leaves the time running, for the waves and the fish.
    """

    start: float = 0.0
    duration: float = 0.0
    loop: bool = True
    first_display_time: int | None = None

    def video_time(self, display_time: int) -> float:
        if self.first_display_time is None:
            self.first_display_time = int(display_time)
        t = self.start + (int(display_time) - self.first_display_time) * NS
        if self.duration > 0:
            if self.loop:
                t = self.start + (t - self.start) % max(self.duration - self.start, 1e-9)
            else:
                t = min(t, self.duration)
        return t
