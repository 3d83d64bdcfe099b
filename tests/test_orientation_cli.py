"""``uwmr orientation``: the track printed and written (CSV, JSON, atomically), read back as
``video.track``, one-line errors, and the tracks of the real files of ../shared/data/motion/
(gravity down in uwmr's frame, CORI ⊗ IORI, a damaged copy going on with what is sound)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from uwmr.cli import main
from uwmr.video.motion import quat, read_motion
from uwmr.video.motion.axes import sensor_matrix
from uwmr.video.motion.orientation import read_track, rotation_of

from .test_cli import tiny_mp4


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_a_plain_video_is_static_and_level_per_frame(tmp_path, capsys):
    video = tiny_mp4(tmp_path / "v.mp4", frames=10)
    want = np.column_stack([np.arange(10) / 10, np.zeros((10, 3))])
    # auto: no metadata, so the footage's estimate, which finds the camera still; file: fixed
    for motion, source in (("auto", "footage"), ("file", "static")):
        code, out, _ = run(capsys, "orientation", video, "--motion", motion, "--json")
        doc = json.loads(out)
        assert code == 0 and doc["source"] == source and doc["up"] == "none"
        np.testing.assert_array_equal(np.array(doc["track"]), want)


@pytest.mark.parametrize("suffix", [".csv", ".json"])
def test_a_written_track_is_read_back_as_the_given_track(tmp_path, capsys, suffix):
    video = tiny_mp4(tmp_path / "v.mp4", frames=10)
    given = tmp_path / "given.csv"
    given.write_text("time,yaw,pitch,roll\n0,0,0,0\n1,40,-10,6\n")
    out_path = tmp_path / f"track{suffix}"
    code, out, _ = run(capsys, "orientation", video, "--set", f"video.track={given}", "-o", out_path)
    assert code == 0 and out.startswith(f"{out_path}: 10 frames, source given")
    written = read_track(out_path)
    assert written.source == "given" and len(written) == 10
    # the frames between the given rows, slerped: one axis each way here, so at 0.3 s about 0.3 of each
    r = rotation_of(written.angles[3])
    ref = rotation_of([[0, 0, 0], [40, -10, 6]])
    c = (np.trace(ref[0].T @ r) - 1) / 2, (np.trace(r.T @ ref[1]) - 1) / 2
    whole = np.degrees(np.arccos((np.trace(ref[0].T @ ref[1]) - 1) / 2))
    np.testing.assert_allclose(np.degrees(np.arccos(c)), [0.3 * whole, 0.7 * whole], atol=1e-4)
    code, out2, _ = run(capsys, "orientation", video, "--set", f"video.track={out_path}", "--json")
    back = json.loads(out2)
    np.testing.assert_allclose(back["track"], written.rows(), atol=1e-6)
    assert not list(tmp_path.glob(".*part*"))


def test_errors_are_one_line(tmp_path, capsys):
    video = tiny_mp4(tmp_path / "v.mp4", frames=3)
    code, _, err = run(capsys, "orientation", video, "-o", tmp_path / "t.txt")
    assert code == 2 and err.strip() == f"uwmr: error: -o {tmp_path / 't.txt'}: expected a .csv or .json track file"
    bad = tmp_path / "bad.csv"
    bad.write_text("time,yaw,pitch,roll\nx,1,2,3\n")
    code, _, err = run(capsys, "orientation", video, "--set", f"video.track={bad}", "-o", tmp_path / "o.csv")
    assert code == 2 and "bad.csv: no sound track row" in err and not (tmp_path / "o.csv").exists()
    code, _, err = run(capsys, "orientation", video, "--set", "lighting.mode=naive")
    assert code == 2 and "orientation reads only video.motion" in err


def test_help_explains_the_sources_and_the_senses(capsys):
    with pytest.raises(SystemExit):
        main(["orientation", "--help"])
    out = capsys.readouterr().out
    for word in ("Ry(-yaw) Rx(pitch) Rz(-roll)", "'gpmf'", "'gravity'", "video.track=TRACK", "--csv"):
        assert word in out


# ----------------------------------------------------------------------------------- real files
def world_up_error(path, track):
    """Degrees between +Y and the file's measured up (GRAV, else the accelerometer) turned into
    uwmr's world by the track at each of its times (and by the image-in-body rotation undone)."""
    motion = read_motion(path)
    up = motion.gravity or motion.accel
    m = sensor_matrix(motion.source)
    at = up.times[(up.times >= track.times[0]) & (up.times <= track.times[-1])]
    u = up.values[(up.times >= track.times[0]) & (up.times <= track.times[-1])]
    u = u / np.linalg.norm(u, axis=1, keepdims=True)
    body = np.stack([track.rotation_at(t) for t in at])
    iori = motion.streams.get("IORI")
    if iori is not None:  # the track is the image's orientation: the body's is R · M^T IORI* M
        qi = quat.rotation_matrix(quat.conjugate(quat.slerp_at(iori.times, iori.values, at)))
        body = body @ np.einsum("ji,njk,kl->nil", m, qi, m)
    world = np.einsum("nij,nj->ni", body, u @ m)  # u in uwmr's camera axes is M^T u
    return np.degrees(np.arccos(np.clip(world[:, 1], -1, 1)))


@pytest.mark.parametrize("name, source, frames, mean, p90", [("gopro_max_heromode.mp4", "gpmf", 315, 1.0, 2.0),
                                                               ("insta360_sample.insv", "insv", 30, 3.5, 6.5)])
def test_the_real_files_tracks_hold_gravity_down(shared_data, tmp_path, capsys, name, source, frames, mean, p90):
    path = shared_data / "motion" / name
    code, out, _ = run(capsys, "orientation", path, "-o", tmp_path / "t.json")
    assert code == 0
    track = read_track(tmp_path / "t.json")
    doc = json.loads((tmp_path / "t.json").read_text())
    assert doc["source"] == source and doc["up"] == "gravity" and len(doc["track"]) == frames
    assert doc["track"][0][1] == 0.0  # the heading from the first frame
    err = world_up_error(path, track)
    # Measured: GoPro's GRAV 0.69° mean, 1.53° at the 90th percentile, 2.17° at most (GRAV is GoPro's
    # own filter, not CORI's); Insta360's accelerometer, a handheld camera's accelerations in it,
    # 2.64°, 5.28°, 23° in one shake. Without the levelling the up is 10° (GoPro) and 39° (Insta360)
    # off.
    assert np.mean(err) < mean and np.percentile(err, 90) < p90, (np.mean(err), np.percentile(err, 90))


def test_the_google_camm_sample_starts_level_and_turns(shared_data, capsys):
    code, out, _ = run(capsys, "orientation", shared_data / "motion" / "gvr_sphericalv2.mp4", "--json")
    doc = json.loads(out)
    a = np.array(doc["track"])
    assert code == 0 and doc["source"] == "camm" and doc["up"] == "none" and len(a) == 149
    assert a[0, 1:].tolist() == [0.0, 0.0, 0.0]
    # the clip pans left by about 18° over its 5 s, pitch and roll within 2° (read from the file)
    assert -20 < a[-1, 1] < -15 and np.abs(a[:, 2:]).max() < 2.5


def test_a_damaged_copy_of_the_gopro_file_goes_on_with_what_is_sound(shared_data, tmp_path, capsys):
    data = bytearray((shared_data / "motion" / "gopro_max_heromode.mp4").read_bytes())
    spots = [i for i in range(len(data)) if data[i:i + 4] == b"CORI"]
    # a payload's CORI: 10 samples zeroed (no rotation); in another, one sample turned to (1, 1, 1, 1):
    # a 120° jump in a 30th of a second and back
    data[spots[2] + 8:spots[2] + 8 + 80] = bytes(80)
    data[spots[5] + 8 + 80:spots[5] + 8 + 88] = b"\x7f\xff" * 4
    path = tmp_path / "damaged.mp4"
    path.write_bytes(bytes(data))
    code, out, err = run(capsys, "orientation", path, "--json")
    assert code == 0 and len(json.loads(out)["track"]) == 315
    lines = [line for line in err.splitlines() if line]
    assert len(lines) == 2 and all(line.startswith(f"uwmr: warning: {path}") for line in lines), lines
    assert "CORI: 10 samples" in lines[0] and "gpmf orientation: 1 samples that jump" in lines[1]


def test_a_truncated_copy_of_the_gopro_file_is_one_line(shared_data, tmp_path, capsys):
    src = shared_data / "motion" / "gopro_max_heromode.mp4"
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(src.read_bytes()[:1_800_000])  # the index (moov) is at the end: video and metadata lost
    code, out, err = run(capsys, "orientation", cut, "--json")
    lines = [line for line in err.splitlines() if line]
    assert code == 2 and out == "" and len(lines) == 1, lines
    assert lines[0].startswith(f"uwmr: error: {cut}: cannot be read as a video")
