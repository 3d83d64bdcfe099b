"""The footage's orientation estimate connected to the scene's track (issue 32):
``video.motion = footage`` reads the video's frames (one eye, from ``video.start``) through
:func:`uwmr.estimators.motion.footage_track`, cached per file version; ``uwmr orientation
--motion footage`` prints it and ``-o`` writes it for ``video.track`` to read back without
estimating again; ``auto`` estimates it for a file without metadata, and a static camera with
moving light in view keeps exactly the fixed orientation (the level pass skipped); a still or an
export estimates only up to the last frame it shows.

Generated H.264 footage (``tests/orientation_footage.py``): the coral photo or an underwater
world with Snell's window filmed along a known track (a 60° turn, pitch and roll wobbles)."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from uwmr.analysis.equirect import camera_to_world
from uwmr.cli import main
from uwmr.estimators import motion
from uwmr.estimators.motion import estimate_footage, footage_track, scene_track

from .orientation_footage import FPS, coral, film, rotation_errors, snell_scene, wobble_track
from .particle_footage import write_h264
from .test_orientation_track import scene_with

UP = np.array([0.0, 1.0, 0.0])


@pytest.fixture(autouse=True)
def counted(monkeypatch):
    """Each test starts with no cached track and counts the estimates it makes."""
    monkeypatch.setattr(motion, "_FOOTAGE", {})
    calls = []
    real = motion.estimate_track

    def counting(frames, times, **kw):
        calls.append(len(times))
        return real(frames, times, **kw)
    monkeypatch.setattr(motion, "estimate_track", counting)
    return calls


def turning(tmp_path, world=None, seconds=2.0, offset=(0.0, 0.0, 0.0), name="turn.mp4"):
    times = np.arange(int(round(seconds * FPS))) / FPS
    true = wobble_track(times) + np.asarray(offset)
    return write_h264(tmp_path / name, film(coral() if world is None else world, true)), times, true


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def check_relative(angles, true, moves=55.0):
    err = rotation_errors(np.asarray(angles), true)
    rms, worst = float(np.sqrt(np.mean(err ** 2))), float(err.max())
    assert rms <= 1.0 and worst <= 2.5, (rms, worst)
    assert rotation_errors(np.zeros_like(true), true).max() > moves      # the truth moves far more


def test_the_command_prints_the_footage_track_of_a_turning_clip(tmp_path, capsys, counted):
    video, times, true = turning(tmp_path)
    code, out, _ = run(capsys, "orientation", video, "--motion", "footage", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["source"] == "footage" and doc["up"] == "none"
    rows = np.array(doc["track"])
    np.testing.assert_allclose(rows[:, 0], times, atol=1e-6)           # every frame, the video's clock
    check_relative(rows[:, 1:], true)
    np.testing.assert_array_equal(rows[0, 1:], 0.0)                    # relative to the first frame
    assert counted == [len(times)]


def test_snell_window_gives_the_absolute_up(tmp_path, capsys):
    video, times, true = turning(tmp_path, snell_scene(), offset=(0.0, 10.0, -7.0))
    code, out, _ = run(capsys, "orientation", video, "--motion", "footage", "--json")
    doc = json.loads(out)
    assert code == 0 and doc["source"] == "footage" and doc["up"] == "snell-window"
    est = np.array(doc["track"])[:, 1:]
    check_relative(est, true)
    ups = [np.degrees(np.arccos(np.clip((camera_to_world(a).T @ UP) @ (camera_to_world(b).T @ UP), -1, 1)))
           for a, b in zip(est, true)]
    assert max(ups) <= 2.0, ups


def test_a_level_static_clip_is_level_from_the_footage(tmp_path):
    video = write_h264(tmp_path / "still.mp4", film(coral(), np.zeros((15, 3)), noise=2.0))
    track = scene_track(scene_with(video, motion="footage"))
    assert track.source == "footage" and track.up == "none" and len(track) == 15
    assert np.abs(track.angles).max() < 0.3
    # Exactly level at every time (a static track): the level pass gives today's frames.
    assert track.is_static and all(track.at(t) == (0.0, 0.0, 0.0) for t in (0.0, 0.37, 5.0))


def test_a_written_track_is_read_back_without_estimating_again(tmp_path, capsys, counted):
    video, times, true = turning(tmp_path, seconds=1.5)
    out_path = tmp_path / "track.json"
    code, out, _ = run(capsys, "orientation", video, "--motion", "footage", "-o", out_path)
    assert code == 0 and out.startswith(f"{out_path}: {len(times)} frames, source footage, up none")
    assert counted == [len(times)]
    motion._FOOTAGE.clear()                                   # not the cache: the file is read
    code, out, _ = run(capsys, "orientation", video, "--motion", "footage", "--set", f"video.track={out_path}",
                       "--json")
    back = json.loads(out)
    assert code == 0 and back["source"] == "given" and counted == [len(times)]
    np.testing.assert_allclose(back["track"], json.loads(out_path.read_text())["track"], atol=1e-6)
    check_relative(np.array(back["track"])[:, 1:], true)


def test_the_estimate_is_cached_per_file_version(tmp_path, counted):
    video, times, _ = turning(tmp_path, seconds=1.0)
    scene = scene_with(video, motion="footage")
    first = footage_track(scene)
    assert footage_track(scene) is first and counted == [len(times)]
    assert footage_track(scene, until=0.3) is first and len(counted) == 1     # a shorter span: read off it
    st = os.stat(video)
    os.utime(video, ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))     # a new version of the file
    assert footage_track(scene) is not first and len(counted) == 2
    footage_track(scene_with(video, motion="footage", start=0.5))   # another start
    assert len(counted) == 3 and counted[-1] == len(times) - 5


def test_a_still_estimates_only_up_to_its_frame(tmp_path, counted):
    # until: the frames from video.start to the one shown then; a longer span later is estimated
    # anew (the whole file), and a still after it reads that one.
    video, times, true = turning(tmp_path, seconds=2.0)
    scene = scene_with(video, start=0.3)
    short = footage_track(scene, until=0.75)
    assert counted == [5] and short.times[-1] == pytest.approx(0.7)     # frames 0.3 .. 0.7 s
    check_relative(short.angles, true[3:8], moves=5.0)
    whole = footage_track(scene)
    assert counted == [5, len(times) - 3] and whole.times[-1] == pytest.approx(times[-1])
    assert footage_track(scene, until=1.2) is whole and footage_track(scene, until=99.0) is whole
    assert len(counted) == 2
    assert motion._frame_indices(20, 10.0, 0.3, 30.0, until=0.75) == [3, 4, 5, 6, 7]
    assert motion._frame_indices(20, 10.0, 0.3, 30.0, until=0.1) == [3]      # before start: its frame
    assert motion._frame_indices(20, 10.0, 0.0, 30.0, until=5.0) == list(range(20))


def test_the_track_from_video_start_is_on_the_videos_clock(tmp_path):
    video, times, true = turning(tmp_path)
    whole = estimate_footage(scene_with(video, motion="footage"), progress=lambda *_: None)
    late = estimate_footage(scene_with(video, motion="footage", start=0.8), progress=lambda *_: None)
    np.testing.assert_allclose(late.times, times[8:], atol=1e-9)
    assert late.at(0.0) == late.at(0.8) == (0.0, 0.0, 0.0)         # held before its first frame
    # The same turns as the whole clip's from its frame at 0.8 s on.
    check_relative(late.angles, true[8:], moves=35.0)
    assert rotation_errors(late.angles, whole.angles[8:]).max() < 0.2


def test_frames_over_the_rate_are_tracked_every_nth_and_slerped():
    assert motion._frame_indices(10, 30.0, 0.0, 30.0) == list(range(10))
    assert motion._frame_indices(10, 60.0, 0.0, 30.0) == [0, 2, 4, 6, 8, 9]   # the last one too
    assert motion._frame_indices(20, 10.0, 0.55, 30.0) == list(range(5, 20))  # the frame shown at 0.55 s
    assert motion._frame_indices(20, 10.0, 9.0, 30.0) == [19]                 # past the end: the last


def test_a_long_clip_shows_progress_on_stderr(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(motion, "PROGRESS_FRAMES", 5)
    video = write_h264(tmp_path / "still.mp4", film(coral(), np.zeros((8, 3)), w=256))
    code, out, err = run(capsys, "orientation", video, "--motion", "footage", "--json")
    assert code == 0 and json.loads(out)["source"] == "footage"
    assert "orientation from the footage" in err and "8/8" in err


def test_auto_estimates_a_turning_file_without_metadata_and_leaves_a_static_one_with_moving_light(
        tmp_path, counted):
    from uwmr.render.orientation import FrameTrack, moving_track

    from . import water_footage as wf
    video, times, true = turning(tmp_path, seconds=1.5)
    assert motion.wants_footage(scene_with(video))
    ft = moving_track(scene_with(video))                              # auto: no metadata in the file
    assert isinstance(ft, FrameTrack) and ft.track.source == "footage"
    check_relative([ft.at(t) for t in times], true, moves=35.0)
    assert counted == [len(times)]
    # A static camera with moving caustics (1 Hz, contrast 0.6) on the floor: the moving light pulls
    # the alignment (a turn of 0.1-0.3° read), the frames do not show that turn: still, the first
    # frame's orientation exactly, so no moving track and the level pass skipped (today's frames).
    lit = write_h264(tmp_path / "caustics.mp4", wf.frames(n=24, caustics=(0.6, 0.5, 1.0)), fps=wf.FPS)
    track = scene_track(scene_with(lit))
    assert track.source == "footage" and len(track) == 24 and len(counted) == 2
    assert track.is_static and all(track.at(t) == (0.0, 0.0, 0.0) for t in (0.0, 0.5, 1.5))
    assert moving_track(scene_with(lit)) is None and len(counted) == 2     # cached: not estimated again


def test_the_eye_of_a_stereo_file_is_the_one_tracked(tmp_path):
    # Top-bottom: the left (top) eye turns along the track, the right (bottom) one is still.
    times = np.arange(10) / FPS
    true = wobble_track(times)
    top = film(coral(), true, w=256)
    bottom = film(coral(), np.zeros_like(true), w=256, seed=1)
    video = write_h264(tmp_path / "tb.mp4", [np.concatenate([a, b]) for a, b in zip(top, bottom)])
    left = footage_track(scene_with(video, motion="footage", layout="top-bottom", eye="left"))
    right = footage_track(scene_with(video, motion="footage", layout="top-bottom", eye="right"))
    assert rotation_errors(left.angles, true).max() < 1.0 and rotation_errors(np.zeros_like(true), true).max() > 20
    assert right.is_static and right.at(0.5) == (0.0, 0.0, 0.0)


def test_the_renderer_reads_the_footage_track_and_skips_a_static_one(tmp_path, counted):
    from uwmr.render.orientation import FrameTrack, moving_track
    still = write_h264(tmp_path / "still.mp4", film(coral(), np.zeros((8, 3)), w=256))
    assert moving_track(scene_with(still, motion="footage")) is None    # level and static: no level pass
    video, times, true = turning(tmp_path, seconds=1.5)
    ft = moving_track(scene_with(video, motion="footage"))
    assert isinstance(ft, FrameTrack) and ft.track.source == "footage"
    check_relative([ft.at(t) for t in times], true, moves=35.0)
    assert len(counted) == 2


def test_a_still_camera_under_snells_window_is_levelled_only_where_it_is_tilted(tmp_path, counted):
    # auto, no metadata: the footage finds the camera still; level, it is no moving track (the
    # level pass skipped); tilted 2.5°, the renderer takes the window's tilt at every frame.
    from uwmr.render.orientation import FrameTrack, moving_track
    level = write_h264(tmp_path / "level.mp4", film(snell_scene(), np.zeros((6, 3))))
    assert moving_track(scene_with(level)) is None
    tilt = (0.0, 2.0, -1.5)
    tilted = write_h264(tmp_path / "tilted.mp4", film(snell_scene(), np.tile(tilt, (6, 1))))
    ft = moving_track(scene_with(tilted))
    assert isinstance(ft, FrameTrack) and ft.track.up == "snell-window" and ft.track.is_static
    up_est = camera_to_world(ft.at(0.3)).T @ UP
    up_true = camera_to_world(tilt).T @ UP
    assert np.degrees(np.arccos(np.clip(up_est @ up_true, -1.0, 1.0))) < 0.5


def test_a_still_camera_with_a_file_pose_keeps_exactly_the_pose(tmp_path, counted):
    # No window: the footage's first frame is at the file's V2 pose (what the renderer takes
    # without a track), so a still camera's track is that pose exactly and no moving track.
    from uwmr.render.orientation import moving_track

    from .spherical_files import spherical_mp4
    pose = (25.0, 10.0, -20.0)
    posed = spherical_mp4(tmp_path / "posed.mp4", film(coral(), np.zeros((1, 3)), w=256)[0], stereo="mono",
                          frames=4, pose=pose)
    track = scene_track(scene_with(posed))
    assert track.source == "footage" and track.up == "file-pose" and len(counted) == 1
    assert track.is_static and track.at(0.2) == pytest.approx(pose, abs=1e-9)
    assert moving_track(scene_with(posed)) is None
