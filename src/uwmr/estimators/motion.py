"""The scene's per-frame orientation track (issue 32): where the filming camera pointed at each
video time, as an :class:`~uwmr.video.motion.orientation.OrientationTrack` whose ``at(t)`` gives
``(yaw, pitch, roll)`` in the senses of ``video.orientation`` (what the level pass reads).

Looked for in this order (``docs/ARCHITECTURE.md`` "The orientation track"):

1. what the user gives: ``video.track`` (a CSV/JSON track file), else ``video.orientation`` when
   given (fixed, as before);
2. ``video.motion = off``: fixed, the file's pose (V2 ``prhd``, Matroska) or level;
3. ``auto`` / ``file``: the file's motion metadata (CAMM, GPMF, Insta360; :mod:`uwmr.video.motion`),
   gyro integrated with its tilt held by gravity where there is no orientation;
4. ``footage``, and ``auto`` on a file with no motion metadata: the estimate from the frames
   (:func:`footage_track`, cached per file version; from ``video.start`` up to the last time the
   caller shows, ``until``);
5. else fixed, as 2.

A level static camera is therefore exactly today's orientation: with no metadata the footage's
estimate finds it still (``estimators/orientation.py`` ``TrackEstimate.result``: moving light and
drifting particles are no turn) and gives [0, 0, 0] at every time, so the level pass is skipped.
"""

from __future__ import annotations

import functools
import math
import warnings
from pathlib import Path

import numpy as np

from ..analysis.equirect import camera_to_world
from ..errors import InputError, InputWarning
from ..scene import Scene
from ..video.motion import read_motion
from ..video.motion.axes import orientation_from_motion
from ..video.motion.orientation import OrientationTrack, read_track
from .orientation import WORK_WIDTH, angles_of, estimate_track

__all__ = ["MAX_RATE", "estimate_footage", "footage_track", "metadata_track", "scene_track",
           "keep_footage", "static_track", "wants_footage"]


def static_track(scene: Scene) -> OrientationTrack:
    """The fixed orientation of the scene's video: ``video.orientation`` when given (``"given"``),
    else the file's pose (``up = "file-pose"``), else level (``"static"``, ``up = "none"``)."""
    from ..video.source import source_facts, source_orientation
    v = scene.video
    if "video.orientation" in scene.given or any(v.orientation):
        return OrientationTrack.fixed(v.orientation, "given", "given")
    pose = source_facts(scene)[1]
    return OrientationTrack.fixed(source_orientation(scene), "static", "file-pose" if pose else "none")


@functools.lru_cache(maxsize=16)
def _metadata(path: str, size: int, mtime: int):
    track = read_motion(path)
    return None if track is None else orientation_from_motion(track)


def _is_video(scene: Scene) -> bool:
    from ..video.file_kinds import STILL_EXTENSIONS
    return bool(scene.video.path) and Path(scene.video.path).suffix.lower() not in STILL_EXTENSIONS


def _file_version(scene: Scene) -> tuple | None:
    """(path, size, mtime) of the scene's video, what a track of it is kept by; None for a still
    image or a file that cannot be looked at (opening the video says what is wrong with it)."""
    if not _is_video(scene):
        return None
    path = Path(scene.resolve(scene.video.path))
    try:
        st = path.stat()
    except OSError:
        return None
    return str(path), st.st_size, st.st_mtime_ns


def metadata_track(scene: Scene) -> OrientationTrack | None:
    """The track of the video's own motion metadata, or None without any (or for a still).
    Damaged samples are dropped with one warning naming the file (:mod:`uwmr.video.motion`).

    Raises
    ------
    uwmr.errors.InputError
        When the metadata is there but holds nothing a track can be made of.
    """
    version = _file_version(scene)
    return None if version is None else _metadata(*version)


#: The most frames a second the footage's estimate tracks: a file at a higher rate (60 fps) is
#: tracked at every n-th frame (the least n that brings it to this) and slerped between. Measured
#: on the generated turning footage at 30 fps (``benchmarks/orientation_rate.py``): every frame
#: 0.01° rms (0.03° at most), 15/s 0.09° (0.2°), 10/s 0.2° (0.37°), 5/s 0.76° (1.6°), while
#: tracking half the frames saves only a quarter of the time (the decoding stays): so every frame
#: of a 30 fps file.
MAX_RATE = 30.0
#: A clip of more tracked frames than this shows a progress bar on stderr while it is estimated.
PROGRESS_FRAMES = 40
#: The footage's tracks estimated, per file version, layout, eye and start (the last few files),
#: each with the last frame it reaches: a shorter span is read off a longer one.
_FOOTAGE: dict = {}
_FOOTAGE_KEPT = 8


def _frame_indices(frames: int, fps: float, start: float, rate: float, until: float | None = None) -> list:
    """The frames tracked: from the one shown at ``start`` on, every n-th (n the least that keeps
    them at most ``rate`` a second), and the last one (so the slerp reaches the end): the file's
    last, or the one shown at ``until`` (s, the video's clock) when that comes first."""
    first = min(max(0, int(math.floor(start * fps + 1e-6))), frames - 1)
    last = frames - 1 if until is None else min(max(first, int(math.floor(until * fps + 1e-6))), frames - 1)
    step = max(1, int(math.ceil(fps / rate - 1e-9)))
    out = list(range(first, last + 1, step))
    if out[-1] != last:
        out.append(last)
    return out


def _bar(total: int):
    """The default progress: a tqdm bar on stderr for a long clip (as the export's), else none."""
    if total <= PROGRESS_FRAMES:
        return None, lambda: None
    import sys

    from tqdm import tqdm
    bar = tqdm(total=total, unit="frame", desc="orientation from the footage", file=sys.stderr)
    return (lambda done, _total: bar.update(done - bar.n)), bar.close


def _count(src) -> int:
    """The frames of an open video (the container's count may overstate: a looping source would
    wrap, so its duration bounds it)."""
    count = int(src.frame_count)
    if src.duration > 0:
        count = max(1, min(count, int(math.floor(src.duration * float(src.fps) + 1e-6))))
    return count


def estimate_footage(scene: Scene, rate: float = MAX_RATE, progress=None,
                     until: float | None = None) -> OrientationTrack | None:
    """The orientation estimated from the scene's video frames (one eye, ``video.layout`` /
    ``video.eye``, decoded :data:`~uwmr.estimators.orientation.WORK_WIDTH` wide) from
    ``video.start`` to the end (or to the frame shown at ``until``, seconds on the video's clock:
    past it the track holds that frame's), at most ``rate`` frames a second: an ``OrientationTrack``
    of source ``"footage"``, ``up`` ``"snell-window"``, ``"file-pose"`` (no window: the first
    frame at the file's V2 pose, as the renderer takes it) or ``"none"``, its times the frames' on the video's
    clock (seconds from the file's first frame, as the metadata's). None for a still image.
    Not cached (:func:`footage_track` is); ``progress(done, total)`` is called per frame tracked
    (None: a bar on stderr for a clip of over :data:`PROGRESS_FRAMES` frames)."""
    return _estimate(scene, rate, progress, until)[0]


def _estimate(scene: Scene, rate: float, progress, until) -> tuple:
    """:func:`estimate_footage`'s track and whether it reaches the file's last frame."""
    from ..video.source import open_video
    if not _is_video(scene):
        return None, True
    with open_video(scene, say=False) as src:
        if src.is_still:
            return None, True
        src.decode_width = WORK_WIDTH
        fps, count = float(src.fps), _count(src)
        index = _frame_indices(count, fps, scene.video.start, rate, until)
        times = [k / fps for k in index]
        close = lambda: None  # noqa: E731
        if progress is None:
            progress, close = _bar(len(times))

        def frames():
            for i, t in enumerate(times):
                yield src.frame_at(t)[..., :3]
                if progress is not None:
                    progress(i + 1, len(times))
        try:
            found = estimate_track(frames(), times)
        finally:
            close()
    angles, up = found.angles, found.up
    pose = _file_pose(scene)
    if up == "none" and pose is not None:        # the file's pose is the first frame's up, as without a track
        P = camera_to_world(pose)
        # A still camera's frames (the identity) get the pose exactly: the renderer's, no level pass anew.
        angles = np.stack([pose if np.array_equal(R, np.eye(3)) else angles_of(P @ R) for R in found.rotations])
        up = "file-pose"
    return OrientationTrack(found.times, angles, "footage", up, str(src.path)), index[-1] == count - 1


def _file_pose(scene: Scene):
    """The file's own pose (a V2 ``prhd``) when it is not level, else None."""
    from ..video.source import source_facts
    pose = source_facts(scene)[1]
    return None if pose is None or not any(pose) else tuple(float(a) for a in pose)


def footage_track(scene: Scene, progress=None, until: float | None = None) -> OrientationTrack | None:
    """The orientation estimated from the footage's frames (``source = "footage"``, see
    :func:`estimate_footage`) from ``video.start`` to the end, or to the frame shown at ``until``
    (s, the video's clock: a still's time, an export's last frame), cached per file version (path,
    size, mtime), layout, eye and start: a cached track that reaches that frame is given again
    (a still after an export reads the export's), a longer span is estimated anew and kept.
    None for a still image or a file that cannot be looked at."""
    key = _footage_key(scene)
    if key is None:
        return None
    need = math.inf if until is None else float(until)
    if key not in _FOOTAGE or _FOOTAGE[key][0] < need:
        track, whole = _estimate(scene, MAX_RATE, progress, until)
        keep_footage(scene, track, None if whole else need)   # the file's end holds every later time too
    return _FOOTAGE[key][1]


def _footage_key(scene: Scene) -> tuple | None:
    """What the footage's track of ``scene`` is kept by: its video's version (path, size, mtime),
    layout, eye and start; None for a still image or a file that cannot be looked at."""
    version = _file_version(scene)
    if version is None:
        return None
    v = scene.video
    return (*version, v.layout, v.eye, float(v.start))


def keep_footage(scene: Scene, track: OrientationTrack | None, until: float | None = None) -> None:
    """Keep ``track``, the footage's estimate of ``scene``'s video up to ``until`` (None: the whole
    file), as :func:`footage_track` keeps what it estimates (the last :data:`_FOOTAGE_KEPT`): a
    split render's chunk is given the driver's estimate (``uwmr.distributed``) instead of
    estimating the same frames again."""
    key = _footage_key(scene)
    if key is None:
        return
    _FOOTAGE.pop(key, None)
    while len(_FOOTAGE) >= _FOOTAGE_KEPT:
        del _FOOTAGE[next(iter(_FOOTAGE))]
    _FOOTAGE[key] = (math.inf if until is None else float(until), track)


def wants_footage(scene: Scene) -> bool:
    """Whether :func:`scene_track` comes to the footage's estimate for ``scene``: a video with no
    ``video.track`` nor given ``video.orientation``, and ``video.motion = footage`` (or ``auto``,
    the file holding no motion metadata). A live view asks, so that
    its worker estimates the track frame by frame instead (``uwmr.render.orientation_live``).
    Metadata with nothing sound counts as none (``scene_track`` says so when it reads it)."""
    v = scene.video
    if v.track or "video.orientation" in scene.given or any(v.orientation) or not _is_video(scene):
        return False
    if v.motion == "footage":
        return True
    if v.motion != "auto":
        return False
    try:
        return metadata_track(scene) is None
    except InputError:
        return True


def scene_track(scene: Scene, progress=None, until: float | None = None) -> OrientationTrack:
    """The scene's orientation track (see the module's order).

    Raises
    ------
    uwmr.errors.InputError
        A ``video.track`` file with no sound row, or ``video.motion = file`` with metadata that
        holds nothing sound (with ``auto`` that is a warning and the footage's estimate).
    uwmr.errors.InputError
        ``video.motion = footage`` on footage that cannot be read (with ``auto``: a warning and
        the fixed orientation).

    ``progress(done, total)``: the footage's estimate's progress (None: a bar on stderr for a
    long clip). ``until``: the last time (s, the video's clock) the caller shows: the footage is
    estimated only up to the frame shown then (None: to the end).
    """
    v = scene.video
    if v.track:
        try:
            return read_track(scene.resolve(v.track))
        except InputError as exc:
            if scene.source_file is None or scene.given.get("video.track") == "command line":
                raise
            raise InputError(f"{scene.where('video.track')}: {exc}") from None
    if "video.orientation" in scene.given or any(v.orientation) or v.motion == "off":
        return static_track(scene)
    if v.motion in ("auto", "file"):
        try:
            found = metadata_track(scene)
        except InputError as exc:
            if v.motion == "file":
                raise
            warnings.warn(InputWarning(f"{exc}; the orientation is estimated from the footage", path=v.path,
                                       kind="motion"), stacklevel=2)
            found = None
        if found is not None:
            return found
        if v.motion == "file":
            return static_track(scene)
    try:
        return footage_track(scene, progress, until) or static_track(scene)
    except InputError as exc:
        if v.motion == "footage":
            raise
        warnings.warn(InputWarning(f"{exc}; the orientation stays fixed", path=v.path, kind="motion"), stacklevel=2)
        return static_track(scene)
