"""The footage's orientation track made live, frame by frame, a few frames ahead of the one shown
(issue 32 item 3: "live the estimate runs on a worker a few frames ahead of the shown one, never on
the render thread"; ARCHITECTURE "A moving camera").

A :class:`LiveOrientation` is a thread (``uwmr-orientation``) with a reader of its own (one eye of
the scene's video at :data:`~uwmr.estimators.orientation.WORK_WIDTH`, as the batch estimate reads
it) that feeds a :class:`~uwmr.estimators.orientation.TrackEstimate` the frames from
``video.start`` on, in order, at least :data:`LEAD` frames after the one shown (:meth:`show`,
called by :class:`~uwmr.render.playback.Playback` as each video frame is uploaded), and on to the
clip's end while it has nothing else to do. When it falls behind (a slow machine, a seek forward)
it skips to the frame to be shown next (a slow display shows every n-th frame: the last step
of the frames shown on): the track is then sparser there (slerped between the frames tracked),
each frame shown still tracked where the worker keeps up with the display. The render thread only
reads it (:meth:`at`: a bisection and a slerp under a lock); a frame uploaded before its own was
tracked is levelled with the newest estimate (or slerped between the frames tracked about it) and
counted in :attr:`late` (:meth:`shown_late`). While no frame ahead
is due (the worker caught up, the clip's end reached, a loop), a *refining* estimate tracks every
frame in order from the first on a second reader, and replaces the sparse one once it reaches its
last frame: after a loop on a slow machine the track is the batch's.

It is the same estimate as the batch (:func:`uwmr.estimators.motion.footage_track`, a still's and
an export's): the same frames tracked the same way give the same track; only the absolute up
(Snell's window, searched at ``up_due`` times) and the still rule are of the frames tracked so
far, so the first seconds may level by a first up that later searches refine.
"""

from __future__ import annotations

import bisect
import math
import threading
import time

import numpy as np

from ..estimators.orientation import WORK_WIDTH, TrackEstimate, angles_of
from ..video.motion import quat
from ..video.motion.orientation import euler_of, quaternion_of

__all__ = ["LEAD", "SOFTWARE_SHARE", "LiveOrientation", "start_live"]

#: Video frames the worker tracks ahead of the one shown (the decoder holds four).
LEAD = 6
#: The share of one core the worker may use beside a software renderer (it sleeps after each
#: frame for the rest): llvmpipe draws on every core, so each second the worker computes is taken
#: from the frame. Measured on the 2-core box (docs/PERFORMANCE.md, "The window with motion on"):
#: unthrottled, the window's frames took 2.5x their median while it tracked and 1x once it was
#: idle. With a GPU it is not held back (1.0).
SOFTWARE_SHARE = 0.2


class LiveOrientation:
    """The orientation track of the scene's video, estimated from its footage on a worker thread.

    ``at(t)`` gives ``(yaw, pitch, roll)`` at video time ``t`` as an
    :class:`~uwmr.video.motion.orientation.OrientationTrack` does (slerp between the frames
    tracked, the ends held; before the first is tracked, ``[0, 0, 0]``); ``rows()`` the track so
    far; ``show(t)`` tells it the time of the frame shown. Counters: :attr:`tracked`,
    :attr:`skipped` (frames jumped over to catch up, until the refined track replaces them),
    :attr:`refined` (frames the refining estimate tracked), :attr:`late`, :attr:`seconds` (the
    worker's CPU time), :attr:`error` (one line: the track then stays as it is)."""

    source = "footage"

    def __init__(self, scene, fps: float, duration: float, lead: int = LEAD, share: float = 1.0):
        from ..estimators.motion import MAX_RATE
        self.fps, self.lead, self.share = float(fps), int(lead), min(max(float(share), 0.01), 1.0)
        self.every = max(1, int(math.ceil(self.fps / MAX_RATE - 1e-9)))   # as the batch tracks
        self.slept = 0.0
        self.first = max(0, int(math.floor(float(scene.video.start) * self.fps + 1e-6)))
        self.last = max(self.first, int(math.floor(float(duration) * self.fps + 1e-6)) - 1)
        self.estimate = TrackEstimate()
        self.up = "none"
        self.reason = ""
        self.tracked = self.skipped = self.late = 0
        self.seconds = 0.0
        self.error = None
        self._times: list = []     # the frames tracked: their times (s) ...
        self._q: list = []         # ... and camera-to-world quaternions (w, x, y, z)
        self._angles: list = []
        self._base = None          # the estimate's (R0, up, still) the angles were made under
        self._index = -1           # the last frame tracked
        self._shown = self.first
        self._step = 1             # frames from one shown to the next (a slow display shows fewer)
        self._scene = scene
        self._fill, self._fill_index, self._fill_src = None, -1, None   # the refining estimate
        self.refined = 0
        self._cv = threading.Condition()
        self._stop = False
        self._src = self._reader()
        self._thread = threading.Thread(target=self._run, name="uwmr-orientation", daemon=True)
        self._thread.start()

    # -- the render thread's side ------------------------------------------------------------
    def show(self, t: float) -> None:
        """The video frame at ``t`` is shown: track up to :attr:`lead` frames after it."""
        k = int(math.floor(float(t) * self.fps + 1e-6))
        with self._cv:
            if k != self._shown:
                if 0 < k - self._shown <= self.fps:   # how far the frames shown step (not a seek)
                    self._step = k - self._shown
                self._shown = k
                self._cv.notify_all()

    def at(self, t: float) -> tuple:
        t = float(t)
        with self._cv:
            n = len(self._times)
            if n == 0:
                return (0.0, 0.0, 0.0)
            i = bisect.bisect_right(self._times, t)
            if i == 0 or i == n or self._times[i - 1] == t:
                return tuple(self._angles[max(0, i - 1)])
            times, q = np.asarray(self._times[i - 1:i + 1]), np.asarray(self._q[i - 1:i + 1])
        return tuple(float(a) for a in euler_of(quat.slerp_at(times, q, np.asarray([t])))[0])

    def shown_late(self, t: float) -> bool:
        """Whether the frame at ``t``, uploaded now, is levelled without its own estimate (its frame
        not tracked yet: the newest estimate held, or slerped between the frames tracked about
        it); counted in :attr:`late`."""
        tk = int(math.floor(float(t) * self.fps + 1e-6)) / self.fps
        with self._cv:
            ts = self._times
            i = bisect.bisect_left(ts, tk - 1e-9)
            own = i < len(ts) and (abs(ts[i] - tk) < 1e-9            # tracked, or between two frames
                                   or (i > 0 and (ts[i] - ts[i - 1]) * self.fps <= self.every + 1e-6))
            self.late += not own                                    # the batch slerps between too
        return not own

    def rows(self) -> list:
        """``[[t, yaw, pitch, roll], ...]`` of the frames tracked so far."""
        with self._cv:
            return [[t, *a] for t, a in zip(self._times, self._angles)]

    @property
    def is_static(self) -> bool:
        with self._cv:
            return bool(self._base is not None and self._base[2] and not np.any(self._angles[0]))

    @property
    def lead_s(self) -> float:
        """Seconds of video tracked ahead of the frame shown (negative: behind)."""
        with self._cv:
            return (self._index - self._shown) / self.fps if self._times else 0.0

    def wait_first(self, timeout: float = 30.0) -> None:
        """Wait until the first frame is tracked (the first frame shown levelled by it)."""
        end = time.monotonic() + timeout
        with self._cv:
            while not self._times and self.error is None and not self._stop and time.monotonic() < end:
                self._cv.wait(0.02)

    @property
    def readers(self) -> int:
        """The video readers it holds open: its own, and the refining estimate's while it refines."""
        return 1 + (self._fill_src is not None)

    def wait_idle(self, timeout: float = 60.0) -> None:
        """Wait until every frame to the clip's end is tracked, none skipped (the soak runs)."""
        end = time.monotonic() + timeout
        with self._cv:
            while ((self._index < self.last or self.skipped) and self.error is None and not self._stop
                   and time.monotonic() < end):
                self._cv.wait(0.02)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        self._thread.join()
        self._src.close()
        if self._fill_src is not None:
            self._fill_src.close()

    # -- the worker ---------------------------------------------------------------------------
    def _next(self):
        """``(estimate, frame)`` to track next, or None (stopped); under the lock. First the
        frames up to :attr:`lead` after the one shown, in order, or, behind the one shown or
        beside a slow display (one that shows every n-th frame: the last step of the frames shown),
        the frame to be shown next; then, when frames were skipped, the refining estimate's next
        (every frame in order from the first); then the rest of the clip in order; else it waits
        for :meth:`show`."""
        while not self._stop:
            if self._index < min(self._shown + max(self.lead, self._step), self.last):
                nxt = min(self._shown + self._step, self.last)         # the frame to be shown next
                if self._index >= 0 and nxt > self._index and (self._index < self._shown or self._step > self.every):
                    self.skipped += self._between(self._index, nxt)    # behind, or a slow display
                    self.estimate.searching = False   # its up: the first frame's until refined
                    return self.estimate, nxt
                return self.estimate, self._after(self._index)
            if self.skipped and self._index >= 0:
                if self._fill is None:
                    self._fill, self._fill_index = TrackEstimate(), self.first - 1
                return self._fill, self._after(self._fill_index)
            if 0 <= self._index < self.last:
                return self.estimate, self._after(self._index)
            self._cv.wait(0.05)
        return None

    def _reader(self):
        """A reader of the scene's video of its own: one eye at ``WORK_WIDTH``, as the batch reads."""
        from ..video.source import open_video
        src = open_video(self._scene, say=False)
        src.decode_width = WORK_WIDTH
        return src

    def _after(self, k: int) -> int:
        """The frame after ``k`` the batch estimate tracks (``estimators/motion.py``: from the
        first, every :attr:`every`-th, and the last)."""
        if k < self.first:
            return self.first
        return min(self.first + ((k - self.first) // self.every + 1) * self.every, self.last)

    def _between(self, k: int, j: int) -> int:
        """How many frames the batch tracks after ``k`` and before ``j``."""
        n, g = 0, self._after(k)
        while g < j and g < self.last:
            n, g = n + 1, self._after(g)
        return n

    def _run(self) -> None:
        _lowest_priority()
        while True:
            with self._cv:
                job = self._next()
            if job is None:
                return
            est, k = job
            c0 = time.thread_time()
            try:
                t = k / self.fps
                if est is self.estimate:
                    est.add(self._src.frame_at(t)[..., :3], t)
                    self._publish(k, t)
                else:
                    self._refine(k, t)
            except Exception as exc:   # shown once by the loop; the track stays as it is
                from ..video.prefetch import first_line
                with self._cv:
                    self.error = f"the orientation from the footage at {k / self.fps:.3f} s: {first_line(exc)}"
                    self._cv.notify_all()
                return
            finally:
                used = time.thread_time() - c0
                self.seconds += used
            if self.share < 1.0:   # the rest of its share: the frame loop's (a stop wakes it)
                rest = used * (1.0 / self.share - 1.0)
                with self._cv:
                    self._cv.wait_for(lambda: self._stop, timeout=rest)
                self.slept += rest

    def _refine(self, k: int, t: float) -> None:
        """One more frame of the refining estimate (a reader of its own: the frames in order, no
        seek); when it reaches the last frame tracked it replaces the estimate: every frame up
        to there tracked, as the batch estimate tracks them."""
        if self._fill_src is None:
            self._fill_src = self._reader()
        self._fill.add(self._fill_src.frame_at(t)[..., :3], t)
        self._fill_index = k
        self.refined += 1
        if k < self._index:
            return
        with self._cv:
            self.estimate, self._fill = self._fill, None
            self.skipped, self._base = 0, None   # the whole track again from the refined estimate
        self._fill_src.close()                   # its reader too, until frames are skipped again
        self._fill_src = None
        self._publish(k, t, replace=True)

    def _publish(self, k: int, t: float, replace: bool = False) -> None:
        """The frame just tracked into the track the render thread reads (every angle again when
        the first frame's up or the still rule changed: rarely, after a Snell's window search;
        ``replace``: the refined estimate's, every frame)."""
        est = self.estimate
        R0, up, still, reason = est.base()
        base = (R0, up, still)
        again = (self._base is None or up != self._base[1] or still != self._base[2]
                 or not np.array_equal(R0, self._base[0]))
        made = range(len(est)) if again else range(len(est) - 1, len(est))
        new = [tuple(float(a) for a in angles_of(est.rotation(i, base + (reason,)))) for i in made]
        q = list(quaternion_of(np.asarray(new)))
        with self._cv:
            self._times = list(est.tracker.times) if replace else self._times + [float(t)]
            self._q = q if again else self._q + q
            self._angles = new if again else self._angles + new
            self._base, self.up, self.reason = base, up, reason
            self._index = k
            self.tracked = len(self._times)
            self._cv.notify_all()


def _lowest_priority() -> None:
    """The calling thread at the lowest CPU priority (nice 19, where the system has per-thread
    priorities: Linux): its bursts (a Snell's window search is 0.1-0.3 s of CPU in one go) yield
    the cores to the render thread and the GL's, which would otherwise lose them for that frame."""
    import os
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), 19)
    except (AttributeError, OSError):
        pass


def start_live(renderer, source):
    """A :class:`LiveOrientation` of ``renderer``'s scene over ``source`` (the live pipeline's open
    video), set as the renderer's ``options.orientation_track`` (read at each frame's own time, a
    :class:`~uwmr.render.orientation.FrameTrack`), when its track is the footage's estimate
    (:func:`~uwmr.estimators.motion.wants_footage`) and no track is set yet; else None."""
    from ..estimators.motion import wants_footage
    from .orientation import FrameTrack
    scene = renderer.scene
    if renderer.options.orientation_track is not None or source.is_still or not wants_footage(scene):
        return None
    live = LiveOrientation(scene, source.fps, source.duration,
                           share=SOFTWARE_SHARE if getattr(renderer, "software", False) else 1.0)
    renderer.options.orientation_track = FrameTrack(live, source.fps, source.duration, source.loop)
    return live
