"""Per-frame orientation and stabilisation (issue 32 item 2; ARCHITECTURE "The filming camera's
orientation").

Two rotations make a frame, both camera-to-world in the senses of ``video.orientation``
(:func:`uwmr.analysis.equirect.camera_to_world`, R = Ry(-yaw) Rx(pitch) Rz(-roll)):

- **filmed** R(t): how the camera was held when video frame t was exposed (``options.orientation_track``
  ``.at(t)``; without a track the one fixed orientation of the file, as before). The level pass
  resamples each video frame with its own R(t) into the world, so the light (IBL, sun, fog rows)
  and every pass after it see one level world however the camera moved.
- **shown** S(t) (``video.stabilize``): which way the frame shown is turned against the world: its
  direction g shows world direction S g. ``full``: S = I (world-locked); ``level``: S =
  Ry(-yaw_s(t)), the heading following the camera's yaw smoothed over :data:`YAW_WINDOW`, centred
  (the horizon locked, the turns kept); ``off``: S = R(t) (the frames as filmed).

The virtual objects, water, sun, god rays, fog, shadows and particles stay in the world: only the
view's cameras are turned by S (:func:`turn_plans`), and the equirect passes that build rays from
an output pixel turn them by S (``lib/equirect.glsl`` ``shown_to_world``). So a fish 2 m north
stays north of the filmed reef in every mode. Without a track (or a track at 0) S is None: the
view is the world's, as before, and the goldens are unchanged.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..analysis.equirect import camera_to_world
from ..gl.utils import declares, set_uniform

__all__ = ["YAW_TAPS", "YAW_WINDOW", "bind_shown", "chunk_footage", "filmed_orientation", "track_span",
           "fixed_orientation", "matrix_quat", "shown_rotation", "smoothed_yaw", "turn_camera",
           "turn_plans", "turn_pose"]

#: ``level``'s heading: the yaw averaged over this window (s), centred on the frame's time.
YAW_WINDOW = 1.0
#: Samples of the track in that window (a Hann window: no step as a turn enters or leaves it).
YAW_TAPS = 21


def fixed_orientation(scene, file_pose=None) -> tuple:
    """The one orientation of a file without a track: ``video.orientation`` when given or not all
    0, else the file's own pose (``file_pose``, a V2 ``prhd``), else [0, 0, 0]."""
    given = scene.video.orientation
    if any(given) or "video.orientation" in scene.given or file_pose is None:
        return tuple(float(a) for a in given)
    return tuple(float(a) for a in file_pose)


def filmed_orientation(scene, options, t=None) -> tuple:
    """[yaw, pitch, roll] of the filming camera for the video frame at ``t``: the renderer's
    ``options.orientation_track`` ``.at(t)``, or :func:`fixed_orientation` (no track or no time)."""
    track = getattr(options, "orientation_track", None)
    if track is None or t is None:
        return fixed_orientation(scene, options.file_pose)
    return tuple(float(a) for a in track.at(float(t)))


def smoothed_yaw(track, t: float, window: float = YAW_WINDOW, taps: int = YAW_TAPS) -> float:
    """The track's yaw at ``t`` averaged over ``window`` seconds centred on ``t`` (Hann weights),
    unwrapped about the yaw at ``t`` so a turn through ±180° averages as the turn it is."""
    times = float(t) + np.linspace(-window / 2.0, window / 2.0, taps)
    yaws = np.array([float(track.at(float(s))[0]) for s in times])
    centre = yaws[taps // 2]
    yaws = centre + (yaws - centre + 180.0) % 360.0 - 180.0
    w = np.hanning(taps + 2)[1:-1]
    return float(np.sum(w * yaws) / np.sum(w))


def shown_rotation(scene, options, t=None):
    """S (3x3, world from shown) of the video frame at ``t`` for ``video.stabilize``; ``None`` when
    it is the identity (no track, ``full``, or a level track heading 0): the view is the world's."""
    track = getattr(options, "orientation_track", None)
    mode = scene.video.stabilize
    if track is None or t is None or mode == "full":
        return None
    if mode == "off":
        s = camera_to_world(track.at(float(t)))
    else:
        s = camera_to_world((smoothed_yaw(track, float(t)), 0.0, 0.0))
    return None if np.array_equal(s, np.eye(3)) else s


def matrix_quat(m) -> tuple:
    """The unit quaternion (x, y, z, w) of rotation matrix ``m`` (the inverse of
    :func:`uwmr.render.camera.quat_matrix`; Shepperd's method, stable for every angle)."""
    m = np.asarray(m, float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = ((m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s)
    elif m[0, 0] >= m[1, 1] and m[0, 0] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] >= m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    q = np.asarray(q) / np.linalg.norm(q)
    return tuple(float(v) for v in q)


def turn_camera(camera, s):
    """``camera`` (a :class:`~uwmr.render.camera.Camera` in the frame shown) in the world: its axes
    and position turned by ``s``; its projection (fov, aspect or asymmetric angles) kept."""
    axes = np.column_stack([camera.right, camera.up, -camera.forward])
    return dataclasses.replace(camera, orientation=matrix_quat(s @ axes),
                               position=tuple(float(v) for v in s @ np.asarray(camera.position, float)))


def turn_pose(pose, s):
    """A tracked pose ``(position, quaternion x, y, z, w)`` in the frame shown (a headset's
    controller) in the world: position and rotation turned by ``s`` (None, or no pose: as it is)."""
    if s is None or pose is None:
        return pose
    from .camera import quat_matrix
    position, q = pose
    return (tuple(float(v) for v in s @ np.asarray(position, float)), matrix_quat(s @ quat_matrix(q)))


def turn_plans(plans, s):
    """A view's :class:`~uwmr.render.view.SurfacePlan` list with every camera (the surfaces' and
    their shots') turned by ``s`` (None: as they are)."""
    if s is None:
        return plans
    for plan in plans:
        plan.camera = turn_camera(plan.camera, s)
        for eye in plan.eyes:
            eye.shots = [dataclasses.replace(shot, camera=turn_camera(shot.camera, s)) for shot in eye.shots]
    return plans


def bind_shown(prog, s) -> None:
    """``lib/equirect.glsl``'s turn of an output pixel's direction into the world (``s``: S, None
    for the identity); nothing where the program has no such uniform."""
    if not declares(prog, "u_turned"):
        return
    set_uniform(prog, "u_turned", int(s is not None))
    if s is not None:  # mat3 uniforms are column-major: S^T row by row is S column by column
        set_uniform(prog, "u_world_from_shown", tuple(np.asarray(s, np.float32).T.reshape(-1)))


class FrameTrack:
    """An orientation track read at the time of the video frame shown: a time ``t`` on the video's
    clock (an export's ``video.start + i / fps``, the live decoder's frame time) is wrapped by the
    video's ``duration`` when it loops and floored to its frame (``fps``), as
    :meth:`uwmr.video.reader.VideoSource.frame_at` picks the frame, so each frame is levelled with
    the orientation of its own exposure."""

    def __init__(self, track, fps: float, duration: float, loop: bool):
        self.track, self.fps, self.duration, self.loop = track, float(fps), float(duration), bool(loop)

    def frame_time(self, t: float) -> float:
        t = float(t)
        if self.loop and self.duration > 0:
            t %= self.duration
        if self.fps > 0:
            t = math.floor(t * self.fps + 1e-6) / self.fps
        return t

    def at(self, t: float) -> tuple:
        return self.track.at(self.frame_time(t))

    def rows(self) -> list:
        return self.track.rows()


def track_span(scene, until: float | None) -> float | None:
    """The last video time whose orientation a render showing up to ``until`` reads: ``level``'s
    smoothed yaw reads half its window beyond (None: the whole file)."""
    if until is not None and scene.video.stabilize == "level":
        return float(until) + YAW_WINDOW / 2.0
    return until


def chunk_footage(scene, until: float | None):
    """What a split render's driver estimates once for all its chunks: ``(track, span)``, the
    footage's orientation estimate up to the render's last frame ``until`` (:func:`track_span`),
    handed to each chunk (``estimators.motion.keep_footage``) so that none estimates it again;
    None where the scene's track is not the footage's estimate."""
    from ..estimators.motion import footage_track, wants_footage
    if not scene.video.path or not wants_footage(scene):
        return None
    span = track_span(scene, until)
    return footage_track(scene, until=span), span


def moving_track(scene, source=None, live: bool = False, until: float | None = None):
    """The scene's orientation track (:func:`uwmr.estimators.motion.scene_track`) as the renderer
    reads it (:class:`FrameTrack`), or None when it is the one fixed orientation the renderer takes
    without a track (:func:`fixed_orientation`: ``video.orientation``, the file's pose, level): then
    it levels every frame by that as before (a level still camera: the level pass skipped).
    ``source``: the scene's video already open (its frame rate, length and loop are read from it).
    ``live`` (the window, the headset): None where the track would be the footage's estimate
    (:func:`~uwmr.estimators.motion.wants_footage`): the live pipeline's worker makes it frame by
    frame ahead of the one shown (:mod:`uwmr.render.orientation_live`), never before the first.
    ``until``: the last time (s, the video's clock) the caller shows (a still's, an export's last
    frame): the footage is estimated only that far, and ``level``'s smoothed yaw's half window
    beyond (None: the whole file)."""
    import warnings

    from ..estimators.motion import scene_track, wants_footage
    if not scene.video.path:
        return None
    with warnings.catch_warnings(record=True) as said:   # wants_footage reads the metadata too
        warnings.simplefilter("always")
        until = track_span(scene, until)
        track = None if live and wants_footage(scene) else scene_track(scene, until=until)
    for w in said:   # a cut MP4's boxes: the video's own reader says so in its one line
        if "no motion track can be read" not in str(w.message):
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
    if track is None:
        return None
    from ..video.source import source_facts
    if track.is_static and tuple(track.at(0.0)) == fixed_orientation(scene, source_facts(scene)[1]):
        return None      # what the renderer does without a track (a still tilted camera is no such)
    if source is not None:   # the caller's open source (the window's): not opened again
        return FrameTrack(track, source.fps, source.duration, source.loop)
    from ..video.source import open_video
    src = open_video(scene, say=False)
    try:
        return FrameTrack(track, src.fps, src.duration, src.loop)
    finally:
        src.close()
