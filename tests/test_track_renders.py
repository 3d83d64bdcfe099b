"""A moving camera end to end (issue 32): a turned H.264 clip and its orientation track as a file
(``video.track``) through the scene, ``make_renderer`` and ``render_still``, as a user gives them.

The clip films a level panorama (``coral_top.jpg``, softened so one bilinear resample keeps its
detail) with the camera turned along a known track: the file's pixel of camera direction f shows
world direction R(t) f, R = Ry(-yaw) Rx(pitch) Rz(-roll). With the track and ``stabilize = full``
every still is the level panorama's view; without the track it is not (``video.motion = off``),
and ``auto`` (no track, no metadata) levels it by the footage's estimate, relative to the first frame."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwmr.analysis.equirect import camera_to_world, equirect_directions, equirect_lookup
from uwmr.api import render_still
from uwmr.render.orientation import FrameTrack, moving_track
from uwmr.scene import scene_from_dict

from .orientation_footage import coral
from .particle_footage import write_h264

FPS, FRAMES = 10, 12
PW, PH = 512, 256


def true_angles(t):
    """A 40° turn over the clip, ±6° pitch and roll wobbles (0.8 and 1.3 Hz)."""
    return (40.0 * t / (FRAMES / FPS), 6.0 * math.sin(2 * math.pi * 0.8 * t),
            6.0 * math.sin(2 * math.pi * 1.3 * t + 1.0))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("track")
    world = coral(PW // 4).astype(np.float64)
    from PIL import Image
    world = np.asarray(Image.fromarray(world.astype(np.uint8)).resize((PW, PH), Image.BICUBIC), np.float64)
    d = equirect_directions(PW, PH).astype(np.float64)
    frames = [np.clip(np.round(equirect_lookup(world, d @ camera_to_world(true_angles(i / FPS)).T)), 0, 255)
              .astype(np.uint8) for i in range(FRAMES)]
    turned = write_h264(tmp / "turned.mp4", frames, FPS)
    level = write_h264(tmp / "level.mp4", [world.astype(np.uint8)] * 3, FPS)
    track = tmp / "track.csv"
    track.write_text("time,yaw,pitch,roll\n" + "".join(
        f"{i / FPS:.4f},{a[0]:.4f},{a[1]:.4f},{a[2]:.4f}\n" for i in range(FRAMES) for a in [true_angles(i / FPS)]))
    return tmp, turned, level, track


def scene_of(tmp, video, **video_keys):
    return scene_from_dict({"video": {"path": str(video), **video_keys},
                            "lighting": {"mode": "naive", "itm": False, "shadows": False},
                            "camera_match": {"mode": "off"}, "output": {"width": 160, "height": 90},
                            "camera": {"fov": 60.0, "yaw": 15.0, "pitch": -10.0}}, base_dir=tmp)


def test_a_track_file_makes_the_renderer_level_each_frame_with_its_own_orientation(clip):
    tmp, turned, level, track = clip
    scene = scene_of(tmp, turned, track=str(track), stabilize="full")
    ft = moving_track(scene)
    assert isinstance(ft, FrameTrack)
    # Read at the time of the frame shown: the frame of 0.25 s is the one exposed at 0.2 s.
    assert np.allclose(ft.at(0.25), true_angles(0.2), atol=1e-3)
    assert np.allclose(ft.at(FRAMES / FPS + 0.3), true_angles(0.3), atol=1e-3)   # looped
    ref = render_still(scene_of(tmp, level), tmp / "ref.png", 0.0)[..., :3].astype(float)
    for t in (0.0, 0.5, 0.9):
        got = render_still(scene, tmp / f"full{t}.png", t)[..., :3].astype(float)
        bare = render_still(scene_of(tmp, turned, stabilize="full", motion="off"), tmp / f"bare{t}.png", t)[..., :3]
        assert np.abs(got - ref).mean() < 3.0, t
        if t > 0:
            assert np.abs(bare.astype(float) - ref).mean() > 8.0, t


def test_auto_levels_a_turning_file_without_metadata_by_its_footage(clip, monkeypatch):
    """No track, no metadata: ``video.motion = auto`` estimates the turns from the footage (relative
    to the first frame: nothing shows the up of the coral), so with ``stabilize = full`` every still
    is the first frame's view; with ``off`` the view turns with the camera. A still estimates the
    frames up to its own, not the whole clip."""
    from uwmr.estimators import motion
    monkeypatch.setattr(motion, "_FOOTAGE", {})
    counted, real = [], motion.estimate_track
    monkeypatch.setattr(motion, "estimate_track", lambda frames, times, **kw: counted.append(len(times))
                        or real(frames, times, **kw))
    tmp, turned, level, track = clip
    first = render_still(scene_of(tmp, turned, stabilize="full", motion="off"), tmp / "first.png", 0.0)
    first = first[..., :3].astype(float)
    for t in (0.5, 0.9):
        auto = render_still(scene_of(tmp, turned, stabilize="full"), tmp / f"auto{t}.png", t)[..., :3]
        off = render_still(scene_of(tmp, turned, stabilize="full", motion="off"), tmp / f"off{t}.png", t)[..., :3]
        assert np.abs(auto.astype(float) - first).mean() < 3.0, t
        assert np.abs(off.astype(float) - first).mean() > 8.0, t
    assert counted == [6, 10]          # frames 0-5 for the still at 0.5 s, 0-9 at 0.9 s (of 12)


def test_a_static_scene_has_no_moving_track(clip):
    tmp, turned, level, track = clip
    assert moving_track(scene_of(tmp, level)) is None
    assert moving_track(scene_of(tmp, turned, orientation=[10.0, 5.0, 0.0])) is None


def test_the_window_levels_with_the_track_and_plots_it(ctx, clip):
    """The window takes the same track (from its open source) and gives its plot the rows."""
    from uwmr.viewer.state import ViewerState
    tmp, turned, level, track = clip
    state = ViewerState(ctx, scene_of(tmp, turned, track=str(track), stabilize="full"))
    try:
        ft = state.renderer.options.orientation_track
        assert isinstance(ft, FrameTrack) and ft.fps == FPS
        assert np.allclose(ft.at(0.5), true_angles(0.5), atol=1e-3)
        rows = state.track()
        assert rows.shape == (FRAMES, 4) and np.allclose(rows[3, 1:], true_angles(0.3), atol=1e-3)
    finally:
        state.release()
