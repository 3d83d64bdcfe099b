"""The one frame pipeline of the headset, the window and the export (ARCHITECTURE "One pipeline").

::

    source -> decoder            video/prefetch.py: DecodeAhead (live) / FramePrefetcher (export)
           -> per video frame    upload, the analysis image (GPU; a live one read back a display
                                 frame later through a pixel buffer), its light (CPU: inverse tone
                                 mapping, IBL, SH, sun, fog): LightWorker
           -> per display frame  Renderer.prepare(None, t, view, light) and Renderer.draw(view)
           -> (export)           the encoder on its own thread (uwmr.export)

A live :class:`Playback` (the headset, the window) never waits: the decoder runs ahead of the
display clock, the light of video frame n is made on the worker thread while n - 1's is in use
(the light lags the picture by at most one video frame), and a display frame whose video frame
is not decoded yet shows the last one (a late frame). The footage's estimates (particles, water,
caustics, god rays, the camera's grain and blur: :mod:`uwmr.estimators`) are made on one estimates worker, the shown slot's and
the next slot's ahead, and handed to the frame in :attr:`FrameLight.estimates`. A synchronous one (an export, a split
render's chunk) runs the same steps in order, in the calling thread, for each output frame: the
frame's own light, so its frames are those of one process whatever the timing.
"""

from __future__ import annotations

import collections
import dataclasses
import threading
import time
from dataclasses import dataclass

import numpy as np

from .view import source_region

__all__ = ["FrameLight", "LightWorker", "Playback", "ShownEstimates"]



@dataclass
class FrameLight:
    """The light of one video frame: ``lighting`` (:func:`uwmr.analysis.analyse_frame`'s IBL, SH
    and sun), ``linear_small`` (the analysis image as filmed: the fog's input), ``fog`` (the 16×8
    fog texture or None: made when needed), ``seconds`` (CPU time it took), ``index`` (the video
    frame); a live :class:`Playback` adds ``particles``, the footage's particle estimate of its
    slot (issue 26), and ``estimates``, made on its estimates worker (``live`` then True: the
    renderer takes them from here instead of estimating on its own thread)."""

    t: float
    lighting: object
    linear_small: np.ndarray
    fog: object
    seconds: float
    index: object = None
    particles: object = None
    live: bool = False
    #: name -> Estimate of the footage's estimates of the shown slot (issue 31), made on the
    #: playback's estimates worker (live); the renderer applies these instead of asking its scheduler
    #: (a :class:`ShownEstimates`: with the calibration each was made with, the caustics').
    estimates: dict = None


class ShownEstimates(dict):
    """name -> the Estimate shown (:meth:`Playback.shown_estimates`), and :attr:`calibrations`:
    name -> the calibration made with it on the estimates worker (the caustics': a
    :class:`~uwmr.render.footage.CausticCalibration`, its maps drawn there), handed to the
    renderer with the estimates in :attr:`FrameLight.estimates`."""

    calibrations: dict = {}


class LightWorker:
    """Makes :class:`FrameLight` off the render thread, one video frame at a time (or, with
    ``make``, any job: the footage's estimates have a worker of their own, so that their seconds
    never hold up the light of the frames after it).

    Jobs wait in a queue of at most ``depth``; a job submitted to a full queue replaces the oldest
    waiting one (counted in :attr:`skipped`: the worker cannot keep up). :attr:`latest` is the
    newest finished result. A thread, not a process: measured, the render thread loses as much to
    a worker process as to a thread on a loaded 2-core machine (docs/PERFORMANCE.md, "Real time"),
    and a process would copy each frame across."""

    def __init__(self, renderer, depth: int = 2, make=None, name: str = "uwmr-light"):
        self.renderer = renderer
        self.make = make
        self.at_exit = None   # called in the worker's thread as it stops (its own GL context released)
        self.depth = max(1, depth)
        self.latest: FrameLight | None = None
        self.done = 0
        self.skipped = 0
        self.seconds = 0.0      # the worker's CPU time (time.thread_time), all jobs
        self.error = None
        self._jobs = collections.deque()
        self._cv = threading.Condition()
        self._stop = False
        self._busy = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def submit(self, scene, index, t: float, linear_small, eye_image) -> None:
        with self._cv:
            if len(self._jobs) >= self.depth:
                self._jobs.popleft()
                self.skipped += 1
            self._jobs.append((scene, index, t, linear_small, eye_image))
            self._cv.notify_all()

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._stop and not self._jobs:
                    self._cv.wait(0.05)
                if self._stop:
                    break
                scene, index, t, small, eye = self._jobs.popleft()
                self._busy = True
            c0 = time.thread_time()
            try:
                if self.make is not None:
                    light = self.make(scene, t, eye)
                else:
                    light = self.renderer.light_for(scene, small, t, fog=True)
                    light.index = index
            except Exception as exc:  # shown once by the loop; the last result stays in use
                from ..video.prefetch import first_line
                with self._cv:
                    self.error, self._busy = f"the light of the frame at {t:.3f} s: {first_line(exc)}", False
                    self._cv.notify_all()
                continue
            with self._cv:
                self.latest, self._busy = light, False
                self.done += 1
                self.seconds += time.thread_time() - c0
                self._cv.notify_all()
        if self.at_exit is not None:
            self.at_exit()

    def wait(self, timeout: float = 60.0) -> None:
        """Wait until every submitted job is done (the first frame, a changed parameter)."""
        end = time.monotonic() + timeout
        with self._cv:
            while (self._jobs or self._busy) and not self._stop and time.monotonic() < end:
                self._cv.wait(0.05)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            self._cv.notify_all()
        self._thread.join()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    @property
    def queued(self) -> int:
        """Jobs waiting (at most ``depth``)."""
        with self._cv:
            return len(self._jobs)


def light_key(scene, packed) -> tuple:
    """What a frame's light depends on besides the frame: a change makes it again."""
    return (repr(scene.lighting), repr(scene.fog), packed, tuple(scene.video.orientation))


class Playback:
    """The live pipeline over one open source and one renderer (the headset, the window).

    ``frame(t, index, view)`` is called once per display frame with the video time due at its
    display time; it returns the :class:`~uwmr.render.frame.Prepared` frame to draw. Counters for
    ``uwmr bench``: :attr:`uploads`, :attr:`analyses` (GPU analysis images), the decoder's
    ``late``, the worker's ``done``, ``skipped`` and ``seconds``.
    """

    def __init__(self, renderer, source, depth: int = 4):
        from ..video.prefetch import DecodeAhead
        self.renderer = renderer
        self.decoder = DecodeAhead(source, depth=depth)
        self.worker = LightWorker(renderer)
        #: Every estimate of the one scheduler (issue 31: particles, water, caustics, god rays, camera) on
        #: one worker, once per slot of each, from the frames each estimator asks for, read by a
        #: reader of the worker's own (the export's estimates); the next slot's made ahead. A
        #: renderer with no source gathers the particle slot's first frames shown (ParticleMatch).
        from ..estimators.scheduler import Estimates, SourceFrames
        from .footage import estimators
        from .particle_match import ParticleMatch
        self._particle_match = ParticleMatch()
        self._estimates = Estimates(   # the caustics' calibrated here too, on the map (_calibrate)
            estimators(), SourceFrames(renderer.scene) if renderer.estimates.frames is not None else None)
        self._slots: dict = {}          # name -> (slot, refresh, path) of the newest frame uploaded
        self._done: dict = {}           # (name, slot, refresh, path) -> its Estimate (the last few)
        self._calibrated: dict = {}     # the caustics' keys in _done -> its CausticCalibration
        self._calib_gl = None           # the worker's (GL context, caustic_map_stats), made at its first
        self.calibration_s: list = []   # wall seconds of each calibration (the maps, every share solved)
        self._done_lock = threading.Lock()
        self._shown: dict = {}          # name -> the Estimate shown (kept until the next arrives)
        self._gathered = None           # no source: the particle estimate of the frames shown
        self.estimates_worker = LightWorker(renderer, depth=8, make=self._estimate_job, name="uwmr-estimates")
        self._combined = (None,) * 4    # (light, particles, estimates, the FrameLight given)
        self._active = frozenset()      # the estimators active at the last submission
        self._shown_t = 0.0             # the time of the video frame shown (its slots' estimates)
        self.camera_estimates = 0       # camera estimates made, and their seconds (uwmr bench)
        self.camera_s = 0.0
        self.uploads = 0
        self.analyses = 0
        self.shown = None       # the index of the video frame shown
        self._pending = None    # (scene, index, t, eye image) whose analysis image is being copied
        self._key = None
        self._reported = set()
        self.estimates_worker.at_exit = self._release_calibration
        #: The footage's orientation track estimated ahead of the frame shown on a worker of its own
        #: (issue 32), where the scene's track is that estimate; else None.
        from .orientation_live import start_live
        self.orientation = start_live(renderer, source)

    @property
    def late(self) -> int:
        return self.decoder.late

    def errors(self) -> list:
        """New one-line errors (the decoder's, the worker's), each reported once."""
        out = []
        for e in (self.decoder.error, self.worker.error, getattr(self.orientation, "error", None)):
            if e is not None and e not in self._reported:
                self._reported.add(e)
                out.append(e)
        return out

    def _slot_key(self, name, scene, t) -> tuple:
        est = self._estimates.estimators[name]
        return (self._estimates.slot_of(name, scene, t), est.refresh(scene), str(scene.video.path))

    def _estimate_job(self, scene, t, job):
        """On the estimates worker: ``("gather", eye)`` feeds the no-source particle estimate; else
        ``job`` is ``(eye, [(name, time), ...])``: each estimate of the slot holding its time, unless
        made; ``eye`` the first eye of the frame the renderer uploaded (the camera's figures are
        read at its width; a still image, which the scheduler does not read again: measured on it)."""
        if isinstance(job[0], str):   # ("gather", eye)
            self._gathered = self._particle_match.update(scene, t, job[1])
            return self._gathered
        eye, job = job
        for name, u in job:
            key = (name, *self._slot_key(name, scene, u))
            with self._done_lock:
                if key in self._done:
                    continue
            camera = self._estimates.estimators[name] if name == "camera" else None
            if camera is not None:
                camera.width = eye.shape[1]
            made = self._estimates.made
            est = self._estimates.get(name, scene, u)
            if camera is not None and (est is None or est.found is None):
                est = camera.estimate([eye], [u], scene)   # no frame read: the one drawn (a still image)
                made -= 1
            if camera is not None and self._estimates.made > made:
                self.camera_estimates, self.camera_s = self.camera_estimates + 1, self.camera_s + est.seconds
            with self._done_lock:   # kept per slot: the next slot's is made ahead of it
                self._done[key] = est
                while len(self._done) > 3 * len(self._estimates.estimators):
                    self._done.pop(next(iter(self._done)))
            if name == "caustics":   # shown only with its calibration (shown_estimates)
                cal = self._calibrate(est) if est is not None else None
                with self._done_lock:
                    self._calibrated = {k: c for k, c in self._calibrated.items() if k in self._done}
                    self._calibrated[key] = cal
        return None

    def _calibrate(self, est):
        """On the estimates worker: the caustics estimate calibrated on the renderer's caustic map
        (:func:`uwmr.render.footage.calibrate`, every sun share solved), the maps drawn in a
        headless GL context of the worker's own (made at its first, released in its thread as it
        stops, beside the render thread's): seconds of GL the render thread never waits for. No
        context to be had: the estimator's own intensity, said once."""
        from . import footage
        if self._calib_gl is None:
            from ..errors import GLUnavailableError
            from ..gl.context import create_context
            try:
                ctx = create_context()
                self._calib_gl = (ctx, footage.caustic_map_stats(ctx))
            except GLUnavailableError as exc:
                self._calib_gl = (None, None)
                print(f"uwmr: the caustics are not calibrated on the map ({exc})")
        t0 = time.perf_counter()
        cal = footage.calibrate(self._estimates.estimators["caustics"], est, self.renderer.scene,
                                self._calib_gl[1]).solve_all()
        self.calibration_s.append(time.perf_counter() - t0)
        return cal

    def _release_calibration(self) -> None:
        """In the estimates worker's thread as it stops: its GL context and passes released."""
        if self._calib_gl is not None and self._calib_gl[0] is not None:
            self._calib_gl[1].release()
            self._calib_gl[0].release()
        self._calib_gl = None

    def _submit_estimates(self, scene, index, t, packed) -> None:
        """A new video frame: the estimates of every active estimator whose slot it starts (unless
        made ahead) and, in a second job, those of the slot after it."""
        r, pe = self.renderer, self._estimates
        self._active = self._actives(scene)
        eye = r.first_eye(r.last_image, packed)
        if pe.frames is None and self._particle_match.active(scene):
            self.estimates_worker.submit(scene, index, t, None, ("gather", eye))
        now, ahead = [], []
        # No source to read (the window's renderer fed arrays): the camera's of the frame drawn.
        end = float(getattr(self.decoder.source, "duration", 0.0) or 0.0) if pe.frames is not None else 0.0
        for name, est in pe.estimators.items():
            if pe.frames is None and name != "camera":
                continue
            if not est.active(scene):
                self._slots.pop(name, None)
                continue
            key = self._slot_key(name, scene, t)
            if key == self._slots.get(name):
                continue
            self._slots[name] = key
            with self._done_lock:
                if (name, *key) not in self._done:
                    now.append((name, t))
            nxt = scene.video.start + (key[0] + 1) * key[1]
            if nxt < end - 1e-6:
                ahead.append((name, nxt))
        now.sort(key=lambda job: job[0] != "camera")   # first: the first frame waits for it
        for job in (now, ahead):
            if job:
                self.estimates_worker.submit(scene, index, t, None, (eye, job))

    def _actives(self, scene) -> frozenset:
        """The names of the estimators active for ``scene``."""
        return frozenset(n for n, e in self._estimates.estimators.items() if e.active(scene))

    def _wait_for(self, name: str, timeout: float = 60.0) -> None:
        """Wait until the estimate of ``name``'s slot shown is made (no wait when it is inactive)."""
        key = self._slots.get(name)
        end = time.monotonic() + timeout
        while key is not None and self.estimates_worker.alive and time.monotonic() < end:
            with self._done_lock:
                if (name, *key) in self._done or self.estimates_worker.error is not None:
                    return
            time.sleep(0.005)

    def shown_estimates(self) -> dict:
        """name -> Estimate for the frame shown: the shown slot's of each active estimator, or until
        it is made the last one shown (a new dict only when one of them changed); the caustics'
        once its calibration is made too (the previous one and its calibration kept till then)."""
        with self._done_lock:
            got = {name: self._done.get((name, *key), self._shown.get(name)) if name != "caustics"
                   or (name, *key) in self._calibrated else self._shown.get(name) for name, key in self._slots.items()}
            made = {k[0]: c for k, c in self._calibrated.items() if c is not None and got.get(k[0]) is c.estimate}
        got = {k: v for k, v in got.items() if v is not None}
        if got.keys() != self._shown.keys() or any(got[k] is not self._shown[k] for k in got):
            kept = {n: c for n, c in getattr(self._shown, "calibrations", {}).items() if got.get(n) is c.estimate}
            self._shown = ShownEstimates(got)
            self._shown.calibrations = {**kept, **made}
        return self._shown

    def _start_analysis(self, scene, index, t, packed, new: bool = True) -> None:
        r = self.renderer
        r.analysis.analysis_image(scene, source_region(packed, 0), later=True)
        self.analyses += 1
        if new:
            self._submit_estimates(scene, index, t, packed)
            self._shown_t = t
        self._pending = (scene, index, t, None)

    def _hand_over(self) -> None:
        if self._pending is not None:
            small = self.renderer.analysis.collect()
            scene, index, t, eye = self._pending
            self._pending = None
            if small is not None:
                self.worker.submit(scene, index, t, small, eye)

    def frame(self, t: float, index: int = 0, view=None):
        r = self.renderer
        scene = r.effective_scene()
        packed = view.packing(r.options) if view is not None and view.eyes else r.options.packed_source
        self._hand_over()   # the analysis image started a display frame ago: the GPU is done
        n, image, new = self.decoder.take(t)
        key = light_key(scene, packed)
        first = wait = self.worker.latest is None
        if image is not None and new:
            tv = self.decoder.time_of(n) if not self.decoder.still else t  # the video frame's own time
            if self.orientation is not None:   # its track: the worker tracks a few frames after it
                self.orientation.show(tv)
                if first:   # the first frame is levelled with its own orientation
                    self.orientation.wait_first()
                self.orientation.shown_late(tv)
            r.upload(image, view, tv)   # levelled with its own orientation (an orientation track)
            self.uploads += 1
            self.shown = n
            self._start_analysis(scene, n, tv, packed)
        elif key != self._key and r.video_tex is not None:
            r.relevel(view)  # a new orientation (the window's sliders): the kept frame levelled again
            self._start_analysis(scene, self.shown, t, packed, new=False)  # a changed parameter
            wait = True
        if not (image is not None and new) and r.last_image is not None and self._actives(scene) != self._active:
            # An estimate switched on (a mode set to auto) over a kept frame (paused, a still image):
            # its slot's, of the frame shown, now.
            self._submit_estimates(scene, self.shown, self._shown_t, packed)
        self._key = key
        if wait:  # the first frame, or a parameter the light depends on changed: its light now
            self._hand_over()
            self.worker.wait()
            if first:   # the first frame is drawn with its slot's grain and blur
                self._wait_for("camera")
        light = self.worker.latest
        shown = self.shown_estimates()
        if self._estimates.frames is not None:
            from ..estimators.particles import record_of
            particles = record_of(shown.get("particles"))
        else:
            particles = self._gathered
        if light is not None and any(a is not b for a, b in zip(self._combined, (light, particles, shown))):
            self._combined = (light, particles, shown,
                              dataclasses.replace(light, particles=particles, live=True, estimates=shown))
        return r.prepare(None, t, index, view, light=self._combined[3] if light is not None else None)

    def seek(self, t: float) -> None:
        self.decoder.seek(t)

    def close(self) -> None:
        """Stop the decoder and the workers (no thread outlives the session)."""
        self.decoder.close()
        self.worker.close()
        self.estimates_worker.close()
        self._estimates.close()
        if self.orientation is not None:
            self.orientation.close()
            if getattr(self.renderer.options.orientation_track, "track", None) is self.orientation:
                self.renderer.options.orientation_track = None   # a new pipeline starts its own

    def counts(self) -> dict:
        """What the pipeline holds now (the soak runs check that none of it grows: decoded frames
        buffered, jobs queued on each worker, frames the particle estimate is gathering) and what
        it has done (video frames shown, camera and particle estimates made, whether the last
        frame's light found the sun)."""
        sun = getattr(self.worker.latest, "lighting", None)
        sun = getattr(sun, "sun", None)
        return {"decoded_buffer": self.decoder.buffered, "light_queue": self.worker.queued,
                "particle_queue": self.estimates_worker.queued,
                "particle_frames": self._particle_match.gathering, "video_frames": self.decoder.taken,
                "estimates_made": self.camera_estimates, "particle_estimates_made": self._particle_match.made + self._estimates.made,
                "sun_found": bool(sun is not None and sun.found)}

    def stats(self) -> dict:
        return {"uploads": self.uploads, "analyses": self.analyses, "lights": self.worker.done,
                "lights_skipped": self.worker.skipped, "late": self.decoder.late,
                "worker_s": self.worker.seconds, "decode_s": self.decoder.decode_s,
                "estimates": self.camera_estimates, "estimate_s": self.camera_s,
                "particle_s": self.estimates_worker.seconds,
                "video_frames": self.decoder.taken, **self.orientation_stats()}

    def orientation_stats(self) -> dict:
        """The live orientation worker's counters (none without one): frames tracked, skipped to
        catch up, shown before theirs was tracked (late), its CPU seconds, its lead (s)."""
        o = self.orientation
        if o is None:
            return {}
        return {"orientation_tracked": o.tracked, "orientation_skipped": o.skipped, "orientation_refined": o.refined,
                "orientation_late": o.late, "orientation_s": o.seconds, "orientation_lead_s": o.lead_s}
