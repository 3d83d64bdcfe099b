"""The camera's orientation estimated from the footage (issue 32, item 1's third source).

Footage generated from a real panorama turned per frame along a known track
(``tests/orientation_footage.py``: a 60° turn, pitch and roll wobbles, noise, H.264): the rotation
between the estimated and the true orientation, each relative to the first frame, within 1° rms
and 2.5° at most; Snell's window gives the absolute up within 2°; a level static video reads
under 0.3° in every angle.
"""

from __future__ import annotations

import numpy as np
import pytest

from uwmr.analysis.equirect import camera_to_world, equirect_directions
from uwmr.analysis.snell_window import HALF_ANGLE, find_snell_window
from uwmr.analysis.sphere_align import SpherePyramid, align_rotation
from uwmr.errors import InputError
from uwmr.estimators.orientation import (
    STILL,
    SUPPORT,
    OrientationEstimator,
    TrackEstimate,
    angles_of,
    estimate_track,
    up_rotation,
)

from .orientation_footage import (
    FPS,
    coded,
    coral,
    film,
    film_each,
    hdr_panorama,
    rotation_errors,
    snell_scene,
    wobble_track,
)

UP = np.array([0.0, 1.0, 0.0])


def _rot(Q) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Q) - 1.0) * 0.5, -1.0, 1.0))))


def _angle(a, b) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b) / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def test_angles_of_inverts_camera_to_world():
    rng = np.random.default_rng(1)
    for _ in range(50):
        a = rng.uniform([-179, -85, -179], [179, 85, 179])
        assert np.allclose(angles_of(camera_to_world(a)), a, atol=1e-9)


def test_up_rotation_is_level_with_no_heading():
    R = camera_to_world([40.0, 12.0, -9.0])
    up_cam = R.T @ UP                                   # the camera direction of the world's up
    R0 = up_rotation(up_cam)
    assert np.allclose(R0 @ up_cam, UP, atol=1e-12)
    assert np.allclose(angles_of(R0), [0.0, 12.0, -9.0], atol=1e-9)


def test_one_alignment_finds_a_known_rotation():
    world = coral()
    a, b = film(world, [[0, 0, 0], [7.0, -5.0, 4.0]], w=256, noise=0.0)
    al = align_rotation(SpherePyramid(a), SpherePyramid(b))
    truth = camera_to_world([7.0, -5.0, 4.0])           # b's camera directions to a's (a is level)
    err = np.degrees(np.arccos(np.clip((np.trace(al.Q.T @ truth) - 1) / 2, -1, 1)))
    assert err < 0.1 and al.inliers > 0.8


def _clip(world, tmp_path, seconds=3.0, offset=(0.0, 0.0, 0.0)):
    times = np.arange(int(round(seconds * FPS))) / FPS
    true = wobble_track(times) + np.asarray(offset)
    frames, decoded_times = coded(tmp_path, film(world, true))
    assert np.allclose(decoded_times, times)
    return frames, decoded_times, true


def _check_track(track, true):
    err = rotation_errors(track.angles, true)
    rms, worst = float(np.sqrt(np.mean(err ** 2))), float(err.max())
    assert rms <= 1.0 and worst <= 2.5, (rms, worst)
    # The true track moves far more than the error: a 60° turn, wobbles of several degrees.
    assert rotation_errors(np.zeros_like(true), true).max() > 55.0
    return rms, worst


def test_a_turning_clip_of_the_coral_photo_is_tracked(tmp_path):
    frames, times, true = _clip(coral(), tmp_path)
    track = estimate_track(frames, times)
    _check_track(track, true)
    assert track.up == "none" and np.allclose(track.angles[0], 0.0)
    assert np.allclose(track.times, times) and len(track.rows()) == len(times)


@pytest.mark.parametrize("name", ["quarry_01", "kloofendal_overcast"])
def test_a_turning_clip_of_an_hdr_panorama_is_tracked(shared_data, tmp_path, name):
    frames, times, true = _clip(hdr_panorama(shared_data / "hdri" / f"{name}_1k.hdr"), tmp_path)
    _check_track(estimate_track(frames, times, up=False), true)


def test_a_diver_passing_and_the_exposure_breathing_leave_the_track(tmp_path):
    # A dark disc 25° in radius drifts across the view in frames 8-19, and the exposure breathes by
    # ±15 %: the robust alignment keeps the first keyframe throughout (no drift added).
    times = np.arange(30) / FPS
    true = wobble_track(times)
    d = equirect_directions(384, 192).astype(np.float64)
    frames = []
    for k, f in enumerate(film(coral(), true)):
        f = f.astype(np.float64)
        if 8 <= k < 20:
            c = np.array([np.sin(0.1 * k), -0.2, -np.cos(0.1 * k)])
            cover = d @ (c / np.linalg.norm(c)) > np.cos(np.radians(25.0))
            f[cover] = 0.2 * f[cover] + 10.0
        frames.append(np.clip(f * (1.0 + 0.15 * np.sin(k / 5.0)), 0, 255).astype(np.uint8))
    frames, times = coded(tmp_path, frames)
    track = estimate_track(frames, times, up=False)
    _check_track(track, true)
    assert track.keyframes == [0]


def test_a_view_that_comes_back_closes_the_loop():
    # Frames 6-11 show another picture (the coral upside down: the camera in a cave's mouth): the
    # first keyframe cannot be aligned to, the track goes on from a new one; when the first view
    # comes back its frames are aligned to the first keyframe again, whatever the detour added.
    times = np.arange(18) / FPS
    true = wobble_track(times)
    world = coral()
    frames = film(world, true, w=256)
    frames[6:12] = film(world[::-1], true[6:12], w=256, seed=1)
    track = estimate_track(frames, times, up=False)
    assert track.anchors[:6] == [0] * 6 and 0 not in track.anchors[6:12]
    assert track.anchors[12:] == [0] * 6
    back = np.r_[0:6, 12:18]
    assert rotation_errors(track.angles[back], true[back]).max() < 0.5


def test_snell_window_is_found_about_its_normal():
    R = camera_to_world([25.0, 14.0, -11.0])
    (frame,) = film(snell_scene(), [[25.0, 14.0, -11.0]], noise=2.0)
    win = find_snell_window(frame)
    assert win.found, win.reason
    assert _angle(win.normal, R.T @ UP) < 1.0
    assert abs(win.half_angle - HALF_ANGLE) < 1.5


def test_no_snell_window_where_there_is_none():
    coral_frame, = film(coral(), [[0, 0, 0]])
    assert not find_snell_window(coral_frame).found       # a cave's bright mouth is not a disc
    blue = np.zeros((192, 384, 3), np.uint8) + np.array([20, 80, 140], np.uint8)
    win = find_snell_window(blue)
    assert not win.found and "no bright disc" in win.reason


def test_snell_window_gives_the_absolute_up_of_a_turning_clip(tmp_path):
    # The camera tilted 10° up and rolled -7° on top of the wobbles: a tilted surface normal.
    frames, times, true = _clip(snell_scene(), tmp_path, offset=(0.0, 10.0, -7.0))
    track = estimate_track(frames, times)
    assert track.up == "snell-window", track.reason
    _check_track(track, true)
    ups = [_angle(camera_to_world(a).T @ UP, camera_to_world(b).T @ UP) for a, b in zip(track.angles, true)]
    assert max(ups) <= 2.0, ups


def test_a_level_static_video_reads_level(tmp_path):
    frames, times = coded(tmp_path, film(coral(), np.zeros((20, 3)), noise=2.0))
    track = estimate_track(frames, times)
    assert track.up == "none"
    assert np.abs(track.angles).max() < 0.3, np.abs(track.angles).max()
    # Within STILL of the first frame throughout: exactly level (the level pass is skipped).
    assert np.all(track.angles == 0.0) and "did not turn" in track.reason


def test_a_slow_turn_is_not_taken_for_a_still_camera():
    angles = np.zeros((6, 3))
    angles[:, 0] = np.linspace(0.0, 0.5, 6)                  # half a degree over the clip
    frames = film(coral(), angles, w=256, noise=1.0)
    track = estimate_track(frames, np.arange(6) / FPS, up=False)
    assert "did not turn" not in track.reason
    assert np.abs(track.angles[:, 0] - angles[:, 0]).max() < 0.05


def _moving_light(n):
    from .water_footage import frames
    return frames(n=n, caustics=(0.6, 0.5, 1.0))                 # 1 Hz caustics of contrast 0.6


def _drifting_particles(n):
    from .particle_footage import frames
    return frames(n=n, density=400.0, diameter=2.0, drift=(20.0, -5.0), seed=2)   # a third of the sphere


@pytest.mark.parametrize("make", [_moving_light, _drifting_particles])
def test_moving_light_or_particles_seen_by_a_still_camera_are_no_turn(tmp_path, make):
    # The moving light or particles pull the alignment off (a turn over STILL read), but the
    # frames fit the first no better with that turn than without: a still camera, exactly level.
    frames, times = coded(tmp_path, make(12))
    est = TrackEstimate()
    for f, t in zip(frames, times):
        est.add(f, t)
    assert max(_rot(Q) for Q in est.tracker.rotations) > STILL          # what the rule has to catch
    track = est.result()
    assert est.fit() >= SUPPORT and "did not turn" in track.reason, track.reason
    assert np.all(track.angles == 0.0)


def test_a_slow_turn_under_moving_light_is_found(tmp_path):
    from .water_footage import FPS as WFPS
    from .water_footage import frames as water
    n = 24
    true = np.zeros((n, 3))
    true[:, 0] = np.arange(n) / WFPS                              # 1°/s: 1.5° over the clip
    worlds = water(n=n, noise=0.0, caustics=(0.3, 0.5, 1.0))
    frames, _ = coded(tmp_path, film_each(worlds, true))
    track = estimate_track(frames, np.arange(n) / WFPS, up=False)
    assert "did not turn" not in track.reason, track.reason
    assert rotation_errors(track.angles, true).max() < 0.5


def test_a_level_static_camera_under_snells_window_is_exactly_level(tmp_path):
    frames, times = coded(tmp_path, film(snell_scene(), np.zeros((8, 3)), noise=2.0))
    track = estimate_track(frames, times)
    assert track.up == "snell-window" and np.all(track.angles == 0.0), track.reason   # no 0.0x° tilt
    tilted = (0.0, 2.0, -1.5)                                      # 2.5°: over UP_LEVEL, found
    frames, times = coded(tmp_path, film(snell_scene(), np.tile(tilted, (8, 1)), noise=2.0), "tilt.mp4")
    track = estimate_track(frames, times)
    up_true = camera_to_world(tilted).T @ UP
    assert track.up == "snell-window" and _angle(camera_to_world(track.angles[0]).T @ UP, up_true) < 0.5
    assert np.all(track.angles == track.angles[0])                 # still: one orientation


def test_a_turn_nothing_shows_is_held():
    # Blue water and Snell's window only: the heading is not seen (every yaw gives the same frame),
    # the tilt is. The heading is held (each frame turns the least about the unseen axis from the
    # last: a yaw within the tilts' second order, 0.2° here) instead of wandering with the noise.
    angles = np.array([[0, 0, 0], [0, 2, 1], [0, 4, 2], [0, 4, 3]], float)
    world = np.repeat(snell_scene().mean(axis=1, keepdims=True), 768, axis=1)   # each row one colour
    frames = film(world, angles, w=256, noise=1.0)
    track = estimate_track(frames, np.arange(4) / FPS)
    assert track.up == "snell-window"
    assert np.abs(track.angles[:, 0]).max() < 0.5
    assert np.abs(track.angles[:, 1:] - angles[:, 1:]).max() < 0.3


def test_estimate_track_refuses_times_that_do_not_increase():
    frame = np.zeros((64, 128, 3), np.uint8)
    with pytest.raises(InputError, match="frame times must increase"):
        estimate_track([frame, frame], [0.0, 0.0])


def test_the_estimator_interface():
    est = OrientationEstimator()
    frames = film(coral(), [[0, 0, 0], [2, 1, 0], [4, 2, -1]], w=256)
    still = est.estimate([frames[0]] * 3, [0.0, 0.1, 0.2], None)
    assert still.found is None and "still" in still.reason
    e = est.estimate(frames, [0.0, 0.1, 0.2], None)
    assert e.found and e.values["up"] == "none" and len(e.values["track"]) == 3
    assert np.allclose(e.values["track"][2][1:], [4, 2, -1], atol=0.2)
    assert est.params(e, None) == {} and est.frames_needed(None).count >= 2


def test_a_bright_disc_in_air_fixes_no_up():
    """Dry footage's sky can read as a bright disc; Snell's window is the surface seen from under
    water, so a disc in a frame whose horizon light is grey (the water estimate's "air, not
    water") fixes no up. The same world in water's colours does."""
    world = snell_scene(512)
    grey = np.repeat(world.mean(axis=-1, keepdims=True), 3, axis=-1)
    angles = [[0.0, 6.0, -4.0], [3.0, 5.0, -3.0], [6.0, 4.0, -2.0]]
    times = [0.0, 0.1, 0.2]
    dry = film(grey, angles, w=384)
    assert find_snell_window(dry[0]).found                       # the disc is there, in air
    track = estimate_track(dry, times)
    assert track.up == "none" and "in air" in track.reason and np.allclose(track.angles[0], 0.0)
    wet = estimate_track(film(world, angles, w=384), times)
    assert wet.up == "snell-window" and abs(wet.angles[0][1] - 6.0) < 2.0 and abs(wet.angles[0][2] + 4.0) < 2.0
