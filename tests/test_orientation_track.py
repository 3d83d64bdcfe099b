"""The per-frame orientation track (issue 32): the [yaw, pitch, roll] convention against
``camera_to_world``, slerp between entries, CSV/JSON track files and their bad rows, the motion
metadata's axes mapped to uwmr's frame (tracks made from a known uwmr track through each
format's sensor axes), the order ``scene_track`` looks in, and ``uwmr orientation``."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from uwmr.analysis.equirect import camera_to_world
from uwmr.errors import InputError, InputWarning
from uwmr.estimators.motion import scene_track
from uwmr.scene import Scene
from uwmr.video.motion import quat
from uwmr.video.motion.axes import orientation_from_motion, sensor_matrix
from uwmr.video.motion.orientation import OrientationTrack, euler_of, quaternion_of, read_track, rotation_of
from uwmr.video.motion.track import MotionTrack, Series
from uwmr.video.source import source_orientation

from .motion_files import camm_packet, metadata_mp4


def angle_deg(ra, rb) -> np.ndarray:
    """The angle of the rotation between matrices ``ra`` and ``rb`` (..., 3, 3), degrees."""
    c = (np.trace(np.swapaxes(ra, -1, -2) @ rb, axis1=-2, axis2=-1) - 1) / 2
    return np.degrees(np.arccos(np.clip(c, -1, 1)))


# ----------------------------------------------------------------------------------- convention
def test_angles_give_the_camera_to_world_matrix_and_back():
    rng = np.random.default_rng(3)
    angles = rng.uniform([-179, -89, -179], [179, 89, 179], (200, 3))
    r = rotation_of(angles)
    ref = np.stack([camera_to_world(a) for a in angles])
    np.testing.assert_allclose(r, ref, atol=1e-12)
    np.testing.assert_allclose(euler_of(quaternion_of(angles)), angles, atol=1e-9)


def test_a_fixed_track_is_exactly_its_angles_at_any_time():
    track = OrientationTrack.fixed([12.5, -3.0, 7.25], "given", "given")
    for t in (-1.0, 0.0, 0.37, 1e4):
        assert track.at(t) == (12.5, -3.0, 7.25)
    np.testing.assert_allclose(track.rotation_at(2.0), camera_to_world([12.5, -3.0, 7.25]), atol=1e-12)
    assert track.is_static and OrientationTrack.fixed([0, 0, 0]).at(3.0) == (0.0, 0.0, 0.0)


def test_at_slerps_between_entries_and_holds_the_ends():
    track = OrientationTrack(np.array([0.0, 1.0]), np.array([[10.0, 0, 0], [50.0, 0, 0]]))
    assert track.at(0.25) == pytest.approx((20.0, 0.0, 0.0), abs=1e-9)  # one axis: linear in the angle
    assert track.at(-2.0) == (10.0, 0.0, 0.0) and track.at(9.0) == (50.0, 0.0, 0.0)
    a, b = [30.0, 20.0, -10.0], [-40.0, -15.0, 25.0]
    track = OrientationTrack(np.array([1.0, 3.0]), np.array([a, b]))
    ra, rb = camera_to_world(a), camera_to_world(b)
    whole = angle_deg(ra, rb)
    for f in (0.25, 0.5, 0.8):  # on the great arc: f of the way from a, 1 - f from b
        rm = track.rotation_at(1.0 + 2.0 * f)
        assert angle_deg(ra, rm) == pytest.approx(f * whole, abs=1e-6)
        assert angle_deg(rm, rb) == pytest.approx((1 - f) * whole, abs=1e-6)
        np.testing.assert_allclose(camera_to_world(track.at(1.0 + 2.0 * f)), rm, atol=1e-9)


# ----------------------------------------------------------------------------------- track files
def sample_track():
    t = np.arange(12) / 10
    return OrientationTrack(t, np.stack([30 * t, 5 * np.sin(t), -4 * np.cos(t)], 1), "gpmf", "gravity")


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_a_written_track_reads_back(tmp_path, suffix):
    track = sample_track()
    path = tmp_path / f"track{suffix}"
    path.write_text(track.to_csv() if suffix == ".csv" else track.to_json())
    back = read_track(path)
    assert back.source == "given" and back.up == "gravity" and back.path == str(path)
    np.testing.assert_allclose(back.times, track.times, atol=1e-6)
    np.testing.assert_allclose(back.angles, track.angles, atol=1e-6)


def test_bad_rows_are_dropped_with_one_line_each_kind(tmp_path):
    path = tmp_path / "bad.csv"
    path.write_text("time,yaw,pitch,roll\n0,1,2,3\n0.1,abc,0,0\n0.2,nan,0,0\n0.3,0,0\n0.4,0,1e9,0\n"
                    "0.5,4,5,6\n0.45,0,0,0\n0.5,0,0,0\n# a comment\n\n0.6,7,8,9\n")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        track = read_track(path)
    lines = [str(w.message) for w in caught if issubclass(w.category, InputWarning)]
    assert len(lines) == 2 and all(line.startswith(str(path)) for line in lines), lines
    assert "4 track rows" in lines[0] and "2 track rows whose time does not increase" in lines[1]
    np.testing.assert_array_equal(track.times, [0.0, 0.5, 0.6])
    np.testing.assert_array_equal(track.angles, [[1, 2, 3], [4, 5, 6], [7, 8, 9]])


def test_a_json_track_with_bad_rows_keeps_the_sound_ones(tmp_path):
    path = tmp_path / "t.json"
    path.write_text(json.dumps({"track": [[0, 1, 2, 3], [0.5, "x", 0, 0], [0.4, 0, 0, 0], [1, 0, 0, 1000],
                                          [2, 0, 0, 1], True, [3, 0, 0]]}))
    with pytest.warns(InputWarning, match="t.json: 4 track rows"):
        track = read_track(path)
    np.testing.assert_array_equal(track.times, [0.0, 0.4, 2.0])  # 0.5 was dropped, so 0.4 follows 0


@pytest.mark.parametrize("text, message", [("", "no sound track row"), ("time,yaw,pitch,roll\nx,y,z,w\n",
                                           "no sound track row"), ("{not json", "not a JSON track")])
def test_a_track_with_nothing_sound_is_one_line(tmp_path, text, message):
    path = tmp_path / ("t.json" if text.startswith("{") else "t.csv")
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InputError, match=f"{path.name}: {message}"):
            read_track(path)
    with pytest.raises(InputError, match="no such track file"):
        read_track(tmp_path / "missing.csv")


# ----------------------------------------------------------------------------------- metadata axes
def true_track(times):
    """A turning, wobbling camera in uwmr's senses: 20°/s of turn (60° over 3 s), pitch and roll
    wobbles of 8° and 6° at 0.7 and 1.1 Hz about a tilt of (5°, -4°)."""
    return np.stack([20 * times, 5 + 8 * np.sin(2 * np.pi * 0.7 * times),
                     -4 + 6 * np.sin(2 * np.pi * 1.1 * times + 0.5)], 1)


def sensor_motion(source, times, world):
    """(body quaternions, up in the body, gyro) in ``source``'s sensor axes for :func:`true_track`:
    Q_s = W M R M^T, up_s = M R^T (0, 1, 0), gyro = M ω (the body rate, central differences)."""
    m = sensor_matrix(source)
    r = rotation_of(true_track(times))
    qs = np.einsum("ij,jk,nkl,ml->nim", world, m, r, m)
    up = np.einsum("ij,nkj,k->ni", m, r, [0.0, 1.0, 0.0])
    h = 1e-4
    ra, rb = rotation_of(true_track(times - h / 2)), rotation_of(true_track(times + h / 2))
    step = np.einsum("nji,njk->nik", ra, rb)  # Ra^T Rb: the body-frame step
    w_cam = np.stack([step[:, 2, 1] - step[:, 1, 2], step[:, 0, 2] - step[:, 2, 0],
                      step[:, 1, 0] - step[:, 0, 1]], 1) / (2 * h)
    return qs, up, w_cam @ m.T


def quaternions(matrices):
    """Unit quaternions (w, x, y, z) of rotation matrices (the trace form; these are far from 180°)."""
    w = np.sqrt(np.maximum(1 + np.trace(matrices, axis1=1, axis2=2), 1e-12)) / 2
    return quat.normalize(np.stack([w, (matrices[:, 2, 1] - matrices[:, 1, 2]) / (4 * w),
                                    (matrices[:, 0, 2] - matrices[:, 2, 0]) / (4 * w),
                                    (matrices[:, 1, 0] - matrices[:, 0, 1]) / (4 * w)], 1))


def expected(times):
    a = true_track(times)
    a[:, 0] -= a[0, 0]  # the heading counted from the first frame (time 0)
    return a


@pytest.mark.parametrize("source", ["camm", "gpmf"])
def test_an_orientation_track_through_the_sensor_axes_gives_the_true_angles(tmp_path, source):
    times = np.arange(91) / 30
    world = camera_to_world([37.0, -20.0, 15.0])  # the sensor's own world: anything
    qs, up, _ = sensor_motion(source, times, world if source == "camm" else np.eye(3))
    if source == "gpmf":  # CORI starts at the identity: the camera at the start
        qs = np.einsum("ji,njk->nik", qs[0], qs)
    grav = Series(times, up) if source == "gpmf" else None
    accel = Series(times, 9.8 * up) if source == "camm" else None
    track = orientation_from_motion(MotionTrack(tmp_path / "x.mp4", source, orientation=Series(times, quaternions(qs)),
                                                accel=accel, gravity=grav))
    assert track.source == source and track.up == "gravity"
    np.testing.assert_allclose(track.angles, expected(times), atol=1e-6)


def test_a_gpmf_image_orientation_is_cori_then_iori(tmp_path):
    times = np.arange(61) / 30
    qs, up, _ = sensor_motion("gpmf", times, np.eye(3))
    qs = np.einsum("ji,njk->nik", qs[0], qs)
    m = sensor_matrix("gpmf")
    iori_uwmr = rotation_of(np.stack([np.zeros(61), 2 * np.sin(times), np.zeros(61)], 1))  # the image in the body
    iori = np.einsum("ij,njk,lk->nil", m, iori_uwmr, m)
    track = orientation_from_motion(MotionTrack(tmp_path / "x.mp4", "gpmf", orientation=Series(times, quaternions(qs)),
                                                gravity=Series(times, up), streams={"IORI": Series(times, quaternions(iori))}))
    truth = rotation_of(true_track(times)) @ iori_uwmr
    truth = np.einsum("ij,njk->nik", camera_to_world([-euler_of(quaternions(truth[:1]))[0, 0], 0, 0]), truth)
    assert angle_deg(rotation_of(track.angles), truth).max() < 1e-6


def test_a_gyro_with_an_accelerometer_integrates_to_the_true_angles(tmp_path):
    times = np.arange(0, 3.0005, 0.001)
    _, up, gyro = sensor_motion("insv", times, np.eye(3))
    track = orientation_from_motion(MotionTrack(tmp_path / "x.insv", "insv", gyro=Series(times, gyro),
                                                accel=Series(times, 9.8 * up)))
    assert track.up == "gravity"
    err = angle_deg(rotation_of(track.angles), rotation_of(expected(times)))
    assert np.sqrt(np.mean(err ** 2)) < 0.3 and err.max() < 1.0, (np.sqrt(np.mean(err ** 2)), err.max())


def test_an_orientation_with_no_up_starts_level(tmp_path):
    times = np.arange(31) / 30
    qs, _, _ = sensor_motion("camm", times, camera_to_world([10, 20, 30]))
    track = orientation_from_motion(MotionTrack(tmp_path / "x.mp4", "camm", orientation=Series(times, quaternions(qs))))
    assert track.up == "none" and track.at(0.0) == (0.0, 0.0, 0.0)
    a = true_track(times)
    truth = np.einsum("ji,njk->nik", rotation_of(a[:1])[0], rotation_of(a))  # relative to the first
    assert angle_deg(rotation_of(track.angles), truth).max() < 1e-6


# ----------------------------------------------------------------------------------- the scene's track
def camm_mp4(path, times, world, nan_at=()):
    qs, up, _ = sensor_motion("camm", times, world)
    rotvecs = quat.to_rotvec(quaternions(qs))
    samples, durations = [], []
    for k, (rv, u) in enumerate(zip(rotvecs, up)):
        rv = [np.nan] * 3 if k in nan_at else rv
        samples += [camm_packet(0, *rv), camm_packet(3, *(9.8 * u))]
        durations += [0, 33]
    path.write_bytes(metadata_mp4(samples, durations, "camm"))
    return path


def scene_with(path="", **video):
    scene = Scene()
    scene.video.path = str(path)
    for key, value in video.items():
        setattr(scene.video, key, value)
        scene.given[f"video.{key}"] = "command line"
    return scene


def test_motion_modes_pick_the_track_in_order(tmp_path):
    times = np.arange(30) * 0.033
    camm = camm_mp4(tmp_path / "camm.mp4", times, np.eye(3))
    track = scene_track(scene_with(camm))
    assert track.source == "camm" and track.up == "gravity" and len(track) == 30
    np.testing.assert_allclose(track.angles, expected(times), atol=1e-4)  # float32 packets
    assert scene_track(scene_with(camm, motion="file")).source == "camm"
    off = scene_track(scene_with(camm, motion="off"))
    assert off.source == "static" and off.at(0.5) == (0.0, 0.0, 0.0)
    given = scene_track(scene_with(camm, orientation=[5.0, 1.0, 2.0]))
    assert given.source == "given" and given.at(0.5) == (5.0, 1.0, 2.0)
    path = tmp_path / "t.csv"
    path.write_text(sample_track().to_csv())
    assert scene_track(scene_with(camm, track=str(path))).source == "given"


def test_a_level_static_camera_is_exactly_todays_orientation(tmp_path):
    from .test_cli import tiny_mp4
    video = tiny_mp4(tmp_path / "plain.mp4")
    for scene in (scene_with(video), scene_with(video, motion="file"), scene_with(), scene_with(video, motion="off")):
        track = scene_track(scene)
        # auto on a file without metadata: the footage's estimate, which finds the camera still
        assert track.source == ("footage" if scene.video.motion == "auto" and scene.video.path else "static")
        assert track.is_static and (len(track) == 1 or track.source == "footage")
        assert all(track.at(t) == source_orientation(scene) == (0.0, 0.0, 0.0) for t in (0.0, 0.31, 7.0))


def test_a_damaged_metadata_track_goes_on_with_what_is_sound(tmp_path):
    times = np.arange(30) * 0.033
    camm = camm_mp4(tmp_path / "damaged.mp4", times, np.eye(3), nan_at={3, 4, 17})
    with pytest.warns(InputWarning, match="damaged.mp4: CAMM orientation: 3 samples"):
        track = scene_track(scene_with(camm))
    assert len(track) == 27
    # the accelerometer packets of the gap still vote for the up, turned by the slerped orientation
    np.testing.assert_allclose(track.angles, np.delete(expected(times), [3, 4, 17], axis=0), atol=0.05)
    path = tmp_path / "dead_only.mp4"  # orientation and accelerometer all unsound: nothing to make a track of
    path.write_bytes(metadata_mp4([camm_packet(0, np.nan, 0, 0), camm_packet(3, np.inf, 0, 0)], [33, 33], "camm"))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        track = scene_track(scene_with(path))
    assert track.source == "static"
    assert any("dead_only.mp4" in str(w.message) and "stays fixed" in str(w.message) for w in caught)
    assert any("dead_only.mp4" in str(w.message) and "estimated from the footage" in str(w.message) for w in caught)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(InputError, match="dead_only.mp4"):
            scene_track(scene_with(path, motion="file"))


def test_an_orientation_sample_that_jumps_is_dropped(tmp_path):
    times = np.arange(31) / 30
    qs, up, _ = sensor_motion("camm", times, np.eye(3))
    q = quaternions(qs)
    q[12] = quat.multiply(q[12], quat.from_rotvec([0.0, 2.0, 0.0]))  # 115° away for a 30th of a second
    with pytest.warns(InputWarning, match=r"x.mp4: camm orientation: 1 samples that jump faster than 2000°/s"):
        track = orientation_from_motion(MotionTrack(tmp_path / "x.mp4", "camm", orientation=Series(times, q),
                                                    accel=Series(times, 9.8 * up)))
    np.testing.assert_array_equal(track.times, np.delete(times, 12))
    # (the accelerometer at 12 still votes for the up, turned by the orientation slerped over the gap)
    np.testing.assert_allclose(track.angles, np.delete(expected(times), 12, axis=0), atol=0.01)


def test_sampled_is_at_at_each_time():
    track = OrientationTrack(np.array([0.0, 0.4, 1.0]), np.array([[170.0, 5, -3], [-170.0, 8, 2], [-120.0, -4, 9]]))
    times = np.array([-0.5, 0.0, 0.1, 0.4, 0.55, 0.99, 1.0, 2.0])
    got = track.sampled(times)
    assert got.source == track.source and got.up == track.up
    for t, a in zip(times, got.angles):
        assert tuple(a) == pytest.approx(track.at(t), abs=1e-9)
    # across ±180°: the short way round (20° of yaw between 0 and 0.4 s), not 340°
    assert abs(track.at(0.2)[0]) == pytest.approx(180.0, abs=0.5)
