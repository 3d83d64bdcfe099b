r"""The camera's rotation, estimated from the footage itself (issue 32, item 1's third source).

**Relative track.** Each frame is aligned to a *keyframe* on the sphere by direct photometric
alignment (:func:`uwmr.analysis.sphere_align.align_rotation`: Gauss-Newton on SO(3) over a pyramid
of small equirect spheres; every pixel with a gradient counts, so it works on blue water with
little texture, and a turn about an axis nothing shows is held, not invented). A 360° frame shows
the whole sphere, so a camera that only turns keeps seeing its keyframe, rotated, however far it
turns: aligning to the keyframe, not to the previous frame, adds no error frame after frame. The
alignment starts from the track's prediction (the last frame's rotation turned on at the last
step's rate), so a fast turn stays in the coarse level's basin. The drift control:

- a frame whose alignment to the keyframe is in doubt (its robust residual over
  :data:`KEY_GROWTH` x the first one measured against that keyframe, or fewer than
  :data:`MIN_INLIERS` of the pixels fitting: the scene changed, a diver passed, the light moved)
  is aligned to the previous frame too: when both give the same turn (within :data:`AGREE`) the
  keyframe is kept (the light or the clouds changed, not the alignment); else, *loop closure*,
  to the first keyframe and the latest ones (:data:`LOOP_TRIES`: the view has come back), else
  the frame becomes the next keyframe;
- so the error grows only at a keyframe change, by one frame-to-frame alignment's error.

**Absolute up.** Under water the surface shows it: Snell's window, the bright disc of half-angle
48.6° about the surface normal (:func:`uwmr.analysis.snell_window.find_snell_window`), searched in
the frames at :func:`up_due` times (the first frame, then every :data:`UP_EVERY` s for
:data:`UP_FRAMES` searches, then ever more rarely: a long clip costs a few more, and the same
frames are searched whether the clip is estimated at once or frame by frame live); each found
disc's centre is brought into the first frame's camera by the relative track, and their robust
mean fixes the first frame's pitch and roll (``up = "snell-window"``). Else ``up = "none"``: the track is relative to the first frame
(the metadata's gravity is the file's source, ``uwmr.video.motion``). The heading is always
relative to the first frame (yaw 0 there): nothing in the water shows north.

**A still camera.** A clip whose every frame stays within :data:`STILL` of the first, or whose
turns the frames do not show (moving light, drifting particles: the frames of over :data:`STILL`
fit the first frame with their turns no better than :data:`SUPPORT` x without: :meth:`TrackEstimate.fit`), is
a still camera, and its track is the first frame's orientation exactly; a Snell's window's up
within :data:`UP_LEVEL` of level is level. So a level static camera gives exactly today's frames
(the level pass skipped), with moving light or particles in view too.

:class:`TrackEstimate` is the estimate one frame at a time (:meth:`~TrackEstimate.add` in order,
:meth:`~TrackEstimate.result` the track so far): :func:`estimate_track` feeds it a clip's frames,
the live worker (``uwmr.render.orientation_live``) the frames a few ahead of the one shown, so
both give the same track of the same frames.

Angles are ``[yaw, pitch, roll]`` in the senses of ``video.orientation``: the frame's pixel of
camera direction ``f`` shows world direction ``R f``, ``R = Ry(-yaw) Rx(pitch) Rz(-roll)``
(:func:`uwmr.analysis.equirect.camera_to_world`; :func:`angles_of` is its inverse).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis.equirect import camera_to_world, equirect_lookup
from ..analysis.snell_window import find_snell_window
from ..analysis.sphere_align import LEVELS, SpherePyramid, align_rotation, rotation_log, rotvec_matrix
from ..errors import InputError
from .base import Estimate, FrameRequest, Timer, is_still, linear_eye

__all__ = ["FootageTrack", "FootageTracker", "OrientationEstimator", "TrackEstimate", "estimate_track",
           "angles_of", "up_due", "up_rotation", "KEY_GROWTH", "MIN_INLIERS", "FIT_EVERY", "STILL", "SUPPORT",
           "UP_EVERY", "UP_FRAMES", "UP_LEVEL", "WORK_WIDTH"]

#: The eye width (px) the frames are read at (the alignment's finest level is ``LEVELS[-1]``).
WORK_WIDTH = 512
#: A keyframe is kept while a frame's residual against it is at most this many times the first
#: residual measured against it (that of the frame after it: the noise and coding's share).
KEY_GROWTH = 1.6
#: Least share of a frame's pixels that fit its keyframe (``Alignment.inliers``) to keep it.
MIN_INLIERS = 0.7
#: Largest angle (degrees) between a frame's rotation from its keyframe and from the previous
#: frame for the keyframe to be kept when the picture has changed (a residual over KEY_GROWTH).
AGREE = 0.25
#: Keyframes kept for loop closure (the first and the latest: a long clip's memory stays bounded,
#: about 1.5 MB each) and how many of them a lost frame is tried against (the first, then the
#: latest).
MAX_KEYS, LOOP_TRIES = 16, 4
#: A clip whose every frame is within this many degrees of the first is a still camera: its
#: track is the first frame's orientation exactly (a level one then skips the level pass and
#: gives today's frames; the alignment's own noise is 0.01-0.03°).
STILL = 0.1
#: A turn the frames show: the frames turned over STILL fit the first frame with their turns
#: (the robust spread of the finest level's difference) below this share of their fit without
#: (:meth:`TrackEstimate.fit`); else the turns are the moving light's or particles' and the camera
#: is still. Measured (``benchmarks/orientation_still.py``, H.264): cameras turning 0.33-60° 0.03-0.86
#: (0.85-0.86 turning 1-2° under moving caustics), static cameras with moving caustics, god-ray
#: shafts, drifting particles 0.98-1.63 (docs/ARCHITECTURE.md "The orientation track").
SUPPORT = 0.93
#: The fit is measured in a frame turned over STILL at most every this many seconds of video (each
#: costs about 5 ms of CPU, a sixth of a tracker step: at 30 fps every third frame).
FIT_EVERY = 0.1
#: A still camera's up from Snell's window within this many degrees of level is level, as the
#: issue's "a level static video: every angle under 0.3°" (measured, generated 512 px H.264: a level
#: camera's up reads 0.01-0.03° off, rippling waves included; a tilt of 0.2° reads 0.14°, 2.5° 2.62°).
UP_LEVEL = 0.3
#: Snell's window is searched in the first frame and then every UP_EVERY seconds of video for
#: UP_FRAMES searches, then at intervals doubling (:func:`up_due`): each search costs about 0.3 s
#: of CPU at WORK_WIDTH, so a test's half-second clip searches once or twice and a 10-minute
#: clip 15 times.
UP_EVERY, UP_FRAMES = 0.5, 8
#: A frame tracked more than this many seconds after the last (the live worker caught up after a
#: seek or a slow stretch) starts from the last rotation, not the last step's rate.
JUMP = 0.5
#: Largest angle (degrees) between one frame's up and the others' median for it to count.
UP_SPREAD = 3.0


def angles_of(R) -> np.ndarray:
    """``[yaw, pitch, roll]`` (degrees) of a camera-to-world rotation ``R``: the inverse of
    :func:`uwmr.analysis.equirect.camera_to_world` (pitch within ±90°)."""
    R = np.asarray(R, np.float64)
    pitch = np.degrees(np.arcsin(np.clip(-R[1, 2], -1.0, 1.0)))
    yaw = np.degrees(np.arctan2(-R[0, 2], R[2, 2]))
    roll = np.degrees(np.arctan2(-R[1, 0], R[1, 1]))
    return np.array([yaw, pitch, roll])


def up_rotation(up) -> np.ndarray:
    """The camera-to-world rotation of yaw 0 whose camera direction ``up`` is the world's up."""
    u = np.asarray(up, np.float64) / np.linalg.norm(up)
    # R^T y = (-cos p sin r, cos p cos r, -sin p) for R = Rx(p) Rz(-r).
    pitch = np.degrees(np.arcsin(np.clip(-u[2], -1.0, 1.0)))
    roll = np.degrees(np.arctan2(-u[0], u[1]))
    return camera_to_world([0.0, pitch, roll])


def _angle(A, B) -> float:
    """Degrees of the rotation between rotation matrices ``A`` and ``B``."""
    return float(np.degrees(np.arccos(np.clip((np.trace(A.T @ B) - 1.0) * 0.5, -1.0, 1.0))))


@dataclass
class _Key:
    index: int
    pyramid: SpherePyramid
    Q: np.ndarray                  # the keyframe's camera directions to the first frame's
    base: float = np.nan           # the first residual measured against it


class FootageTracker:
    """The relative track, one frame at a time (a worker a few frames ahead calls :meth:`add` in
    order): ``Q`` of each frame turns its camera directions into the first frame's."""

    def __init__(self, levels=LEVELS):
        self.levels = tuple(levels)
        self.keys: list[_Key] = []
        self.rotations: list[np.ndarray] = []
        self.times: list[float] = []
        self.residuals: list[float] = []
        self.anchors: list[int] = []               # the keyframe each frame was aligned to
        self.key_count = 1                          # keyframes made (more than kept in a long clip)
        self._prev: SpherePyramid | None = None

    def _predict(self, t: float) -> np.ndarray:
        """The last rotation turned on at the last step's rate (body frame) for ``t``."""
        Q1 = self.rotations[-1]
        dt1 = t - self.times[-1]
        if len(self.rotations) < 2 or dt1 > JUMP:
            return Q1
        dt0 = self.times[-1] - self.times[-2]
        step = rotation_log(self.rotations[-2].T @ Q1) * (dt1 / dt0 if dt0 > 0 else 1.0)
        return Q1 @ rotvec_matrix(step)

    def _good(self, key: _Key, al) -> bool:
        base = al.residual if np.isnan(key.base) else key.base
        return al.residual <= KEY_GROWTH * base and al.inliers >= MIN_INLIERS

    def add(self, frame, t: float) -> np.ndarray:
        """Track one more frame (one equirect eye, uint8 sRGB or float linear) at time ``t`` (s,
        after the last); returns its ``Q`` (3x3)."""
        pyr = SpherePyramid(frame, self.levels)
        if not self.rotations:
            self.keys.append(_Key(0, pyr, np.eye(3)))
            return self._keep(pyr, t, np.eye(3), 0.0, 0)
        pred = self._predict(t)
        key = self.keys[-1]
        last = self.rotations[-1]
        al = align_rotation(key.pyramid, pyr, key.Q.T @ pred, key.Q.T @ last)
        if self._good(key, al):
            if np.isnan(key.base):
                key.base = max(al.residual, 1e-3)
            return self._keep(pyr, t, key.Q @ al.Q, al.residual, key.index)
        step = align_rotation(self._prev, pyr, last.T @ pred, np.eye(3))
        Q = last @ step.Q
        if al.inliers >= MIN_INLIERS and _angle(key.Q @ al.Q, Q) <= AGREE:
            # The picture changed (light, clouds, a fish) but the keyframe still gives the turn the
            # last frame gives: keep it, so the changes add no drift.
            return self._keep(pyr, t, key.Q @ al.Q, al.residual, key.index)
        older = self.keys[:-1]
        for old in older[:1] + older[1:][::-1][:LOOP_TRIES - 1]:     # loop closure: the first, the latest
            back = align_rotation(old.pyramid, pyr, old.Q.T @ Q, old.Q.T @ last)
            if self._good(old, back):
                self.keys.append(self.keys.pop(self.keys.index(old)))   # the current keyframe again
                return self._keep(pyr, t, old.Q @ back.Q, back.residual, old.index)
        self.keys.append(_Key(len(self.rotations), pyr, Q))
        self.key_count += 1
        if len(self.keys) > MAX_KEYS:
            del self.keys[1]                                        # the oldest but the first
        return self._keep(pyr, t, Q, step.residual, len(self.rotations))

    def _keep(self, pyr, t, Q, residual, anchor: int) -> np.ndarray:
        self._prev = pyr
        self.rotations.append(Q)
        self.times.append(float(t))
        self.residuals.append(float(residual))
        self.anchors.append(int(anchor))
        return Q


@dataclass
class FootageTrack:
    """What :func:`estimate_track` gives: per frame its ``times`` (s) and ``angles`` ``(n, 3)``
    ``[yaw, pitch, roll]`` (degrees, the senses of ``video.orientation``), ``rotations``
    ``(n, 3, 3)`` (camera to world), ``up`` (``"snell-window"`` or ``"none"``: what fixed the
    absolute up; with ``"none"`` the first frame is level by definition), ``residuals`` (each
    frame's alignment residual), ``anchors`` (the keyframe each frame was aligned to: its frame
    index), ``keyframes`` (those indices, each once), ``reason`` one line and ``seconds`` the
    time it took."""

    times: np.ndarray
    angles: np.ndarray
    rotations: np.ndarray
    up: str
    residuals: np.ndarray
    keyframes: list
    anchors: list
    reason: str
    seconds: float = 0.0
    windows: list = field(default_factory=list, repr=False)

    def rows(self) -> list:
        """``[[t, yaw, pitch, roll], ...]``: the track of ``uwmr orientation --json``."""
        return [[float(t), *map(float, a)] for t, a in zip(self.times, self.angles)]


def up_due(k: int) -> float:
    """Seconds after the first frame at which the ``k``-th search for Snell's window is due (0 for
    the first frame; every :data:`UP_EVERY` s up to :data:`UP_FRAMES`, then doubling)."""
    if k < UP_FRAMES:
        return k * UP_EVERY
    return (UP_FRAMES - 1) * UP_EVERY * 2.0 ** (k - UP_FRAMES + 1)


def _in_water(win, frame):
    """``win`` (a :class:`~uwmr.analysis.snell_window.SnellWindow`) as found only under water: a
    bright disc in a frame whose light round the horizon is grey (the water estimate's "air, not
    water": saturation under :data:`uwmr.estimators.water.MIN_SATURATION`) is the sky of dry
    footage, not the surface's window (measured: a garden's sky through its trees reads as a
    44.7° disc 32° off the up; saturation there 0.32, dry panoramas 0.02-0.32, generated water
    0.97, the coral photo 0.86), so it fixes no up."""
    if not win.found:
        return win
    from dataclasses import replace

    from .water import MIN_SATURATION, fit_water
    sat = fit_water(linear_eye(frame, 512), 1.0)["saturation"]   # the saturation needs no height
    if sat >= MIN_SATURATION:
        return win
    return replace(win, found=False, reason=f"a bright disc, but in air (the horizon's light is grey: "
                                            f"saturation {sat:.2f} < {MIN_SATURATION}), not water")


def _fit_ratio(first, image, Q) -> float:
    """How well the turn ``Q`` explains a frame (its finest level ``image``) against the first
    frame (``first``, its reference level): the robust spread of their difference with the turn
    over that without it (below 1: the frames show the turn)."""
    with_turn = np.median(np.abs(equirect_lookup(image, first.dirs @ Q) - first.values))
    without = np.median(np.abs(equirect_lookup(image, first.dirs) - first.values))
    return float(with_turn / max(without, 1e-9))


def _mean_up(ups: list) -> tuple[np.ndarray, int]:
    """The robust mean of unit vectors: those within :data:`UP_SPREAD` of their median's direction."""
    u = np.asarray(ups)
    med = np.median(u, axis=0)
    med /= np.linalg.norm(med)
    keep = u @ med >= np.cos(np.radians(UP_SPREAD))
    if not keep.any():
        keep[:] = True
    m = u[keep].mean(0)
    return m / np.linalg.norm(m), int(keep.sum())


class TrackEstimate:
    """The footage's orientation estimated one frame at a time: :meth:`add` each frame in order
    (one equirect eye, uint8 sRGB or float linear; its time after the last), :meth:`result` the
    track of the frames added so far. ``up``: search Snell's window (at :func:`up_due` times)."""

    def __init__(self, *, up: bool = True, levels=LEVELS):
        self.tracker = FootageTracker(levels)
        self.up = bool(up)
        self.windows: list = []     # (frame index, SnellWindow[, its normal in the first frame's camera])
        self.turned = 0.0           # the largest angle (degrees) of a frame from the first
        #: Search Snell's window at the due frames (a live worker that skips frames stops: its
        #: refining estimate, which tracks every frame, searches them as the batch does).
        self.searching = True
        self.fits = 0               # frames whose fit was measured (turned over STILL, see SUPPORT)
        self._fit_sums = [0.0, 0.0]  # their turns and turn x fit ratio, summed (fit() stays O(1))
        self._first = None          # the first frame's finest level, what the turns are checked against
        self._fit_t = -np.inf       # the time of the last frame whose fit was measured
        self._searches = 0
        self._timer = Timer()

    def __len__(self) -> int:
        return len(self.tracker.rotations)

    def add(self, frame, t: float) -> np.ndarray:
        """Track one more frame at ``t`` (s); returns its ``Q`` (to the first frame's camera)."""
        times = self.tracker.times
        if times and float(t) <= times[-1]:
            raise InputError("estimate_track: the frame times must increase")
        Q = self.tracker.add(frame, t)
        turn = _angle(Q, np.eye(3))
        self.turned = max(self.turned, turn)
        if self._first is None:
            self._first = self.tracker._prev.levels[-1]
        elif turn >= STILL and float(t) - self._fit_t >= FIT_EVERY - 1e-9:
            ratio = _fit_ratio(self._first, self.tracker._prev.images[-1], Q)
            self.fits += 1
            self._fit_sums[0] += turn
            self._fit_sums[1] += turn * ratio
            self._fit_t = float(t)
        if self.up and self.searching and float(t) - self.tracker.times[0] >= up_due(self._searches) - 1e-9:
            while float(t) - self.tracker.times[0] >= up_due(self._searches) - 1e-9:
                self._searches += 1                 # one search however many were due (a jump)
            win = _in_water(find_snell_window(frame), frame)
            i = len(self.tracker.rotations) - 1
            self.windows.append((i, win, Q @ win.normal) if win.found else (i, win))
        return Q

    def fit(self) -> float:
        """How well the frames turned over :data:`STILL` fit the first with their turns, over their
        fit without (the mean of each frame's ratio weighted by its turn: a larger turn is the
        stronger evidence); NaN when none turned that far. At :data:`SUPPORT` or over: a still
        camera."""
        turns, weighted = self._fit_sums
        return weighted / turns if self.fits else float("nan")

    def base(self) -> tuple:
        """``(R0, up, still, reason)`` of the frames added so far: the first frame's camera to the
        world (its absolute up, ``up`` the word for what fixed it), whether the camera is still
        (every frame's rotation then the first's exactly: every frame within :data:`STILL` of the
        first, or turns the frames do not show, :meth:`fit`) and one line; cheap (no frame loop),
        so a live worker asks after every frame."""
        windows = self.windows
        found = [w[2] for w in windows if len(w) == 3]
        R0, up_word = np.eye(3), "none"
        if found and 2 * len(found) >= len(windows):
            u0, used = _mean_up(found)
            R0, up_word = up_rotation(u0), "snell-window"
            reason = f"up from Snell's window in {used} of {len(windows)} frames searched"
            if _angle(R0, np.eye(3)) < UP_LEVEL:
                R0 = np.eye(3)                           # the window's error, not a tilt
                reason += f" (level within {UP_LEVEL}°)"
        elif windows:
            reason = f"no Snell's window ({windows[0][1].reason}): relative to the first frame"
        else:
            reason = "relative to the first frame"
        still = False
        if len(self) > 1 and self.turned < STILL:
            still = True
            reason += f"; the camera did not turn (every frame within {STILL}° of the first)"
        elif len(self) > 1 and (fit := self.fit()) >= SUPPORT:
            still = True                                 # the light or the particles moved, not the camera
            reason += (f"; the camera did not turn (its turns of up to {self.turned:.2f}° fit the frames "
                       f"{fit:.2f} as well as none: the light or particles moved)")
        return R0, up_word, still, reason

    def rotation(self, i: int, base: tuple) -> np.ndarray:
        """Frame ``i``'s camera-to-world rotation under ``base`` (:meth:`base`)."""
        return base[0] if base[2] else base[0] @ self.tracker.rotations[i]

    def result(self) -> FootageTrack:
        """The track of the frames added so far (see :func:`estimate_track`)."""
        tracker = self.tracker
        n = len(tracker.rotations)
        base = self.base()
        up_word, reason = base[1], base[3]
        Rs = np.stack([self.rotation(i, base) for i in range(n)]) if n else np.zeros((0, 3, 3))
        angles = np.stack([angles_of(R) for R in Rs]) if n else np.zeros((0, 3))
        keys = sorted(set(tracker.anchors))
        reason += f"; {tracker.key_count} keyframe{'s' if tracker.key_count != 1 else ''}"
        return FootageTrack(np.asarray(tracker.times, np.float64), angles, Rs, up_word,
                            np.asarray(tracker.residuals), keys, list(tracker.anchors), reason,
                            self._timer(), [w[1] for w in self.windows])


def estimate_track(frames, times, *, up: bool = True, levels=LEVELS) -> FootageTrack:
    """The camera's orientation in every frame of a clip, from the footage alone (a
    :class:`TrackEstimate` fed every frame).

    Parameters
    ----------
    frames : iterable of numpy.ndarray
        One equirect eye per frame (uint8 sRGB or float linear, any aspect: the whole sphere),
        in order; consumed once (a generator of decoded frames is fine).
    times : sequence of float
        Each frame's time (s), increasing.
    up : bool
        Search Snell's window for the absolute up (else the first frame is level).
    levels : tuple of int
        The alignment pyramid's widths (px), coarsest first.

    Returns
    -------
    FootageTrack
        ``times``, ``angles`` [yaw, pitch, roll] per frame, ``up`` ("snell-window" or "none").
    """
    times = np.asarray(times, np.float64).reshape(-1)
    if times.size and np.any(np.diff(times) <= 0):
        raise InputError("estimate_track: the frame times must increase")
    est = TrackEstimate(up=up, levels=levels)
    for frame, t in zip(frames, times):
        est.add(frame, t)
    if len(est) < len(times):
        raise InputError(f"estimate_track: {len(est)} frames for {len(times)} times")
    return est.result()


class OrientationEstimator:
    """The footage's orientation track of the frames given, in the :mod:`uwmr.estimators.base`
    form (a clip's frames at once; live, a worker a few frames ahead feeds a
    :class:`FootageTracker` frame by frame instead)."""

    name = "orientation"
    #: Frames: 8 a source frame apart (the scheduler spaces them by at least one), at WORK_WIDTH.
    request = FrameRequest(count=8, spacing=1.0 / 30.0, width=WORK_WIDTH)

    def frames_needed(self, scene) -> FrameRequest:
        return self.request

    def estimate(self, frames, times, scene) -> Estimate:
        timer = Timer()
        why = is_still(frames, times)
        if why is not None:
            return Estimate(self.name, None, reason=f"a still shows no turn ({why})", seconds=timer())
        track = estimate_track(frames, times)
        values = dict(up=track.up, track=track.rows(), keyframes=track.keyframes)
        return Estimate(self.name, True, values, track.reason, timer(), debug={"track": track})

    def params(self, estimate: Estimate, scene) -> dict:
        """Nothing: a track is no scene key (``video.motion = footage`` reads it through
        :func:`estimate_track`)."""
        return {}
