"""The headset path against a real OpenXR runtime: Monado's simulated HMD with its null compositor
(``make xr-runtime``). Skipped, with the reason, where that runtime is not built."""

from __future__ import annotations

import inspect
import json
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from PIL import Image

from uwmr.xr.views import EyeView

from .xr_util import ROOT, ended_frames, equirect_lookup, run_xr, simulated_manifest, stereo_panorama, xr_env

pytestmark = pytest.mark.xr  # the simulated runtime: not in `make check`

FISH = ROOT / "src" / "uwmr" / "assets" / "quaternius" / "Clownfish.glb"
FRAMES = 60
# The fish 1 m ahead (a clear disparity); no shadows, so that outside the fish the eye shows the
# source as it is (mr360: no fog, particles or water light either).
SETTINGS = ["video.layout=top-bottom", "objects.0.position=[0.0, 0.0, -1.0]", "lighting.mode=mr360",
            "lighting.shadows=false"]


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """One recorded 60-frame session of a top-bottom stereo photo with a Quaternius fish, its
    calls recorded by the api_dump layer."""
    simulated_manifest()
    tmp = tmp_path_factory.mktemp("xr")
    photo = tmp / "stereo.png"
    source = stereo_panorama(photo)
    dump, rec = tmp / "api_dump.txt", tmp / "rec"
    sets = [a for s in SETTINGS for a in ("--set", s)]
    proc = run_xr(["--runtime", "simulated", "--video", photo, "--model", FISH, *sets,
                   "--frames", FRAMES, "--record", rec], env=xr_env(dump=dump))
    return dict(proc=proc, dump=dump, rec=rec, source=source, photo=photo, sets=sets)


def frame(session, k):
    rec = session["rec"]
    meta = json.loads((rec / f"frame_{k:05d}.json").read_text())
    images = [np.asarray(Image.open(rec / f"frame_{k:05d}_{e}.png").convert("RGB")).astype(int)
              for e in ("left", "right")]
    return meta, images, [EyeView.from_dict(v) for v in meta["views"]]


def fish_box(scene_obj, model_bounds, eye, t, w, h, margin=3):
    """The fish's projected bounding box in an eye's image (x0, y0, x1, y1), from its pose."""
    from uwmr.animation import object_pose
    pose = object_pose(scene_obj, t, 0, model_bounds)
    b = model_bounds
    corners = np.array([[x, y, z, 1.0] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
    world = (corners @ pose.model_matrix.T)[:, :3]
    px = eye.project(world, w, h)
    lo, hi = np.nanmin(px, 0) - margin, np.nanmax(px, 0) + margin
    return (max(int(lo[0]), 0), max(int(lo[1]), 0), min(int(np.ceil(hi[0])), w), min(int(np.ceil(hi[1])), h))


@pytest.fixture(scope="module")
def fish(session):
    from uwmr.api import build_scene
    from uwmr.model import load_model
    scene = build_scene(None, session["photo"], [FISH], session["sets"][1::2])
    return scene, scene.objects[0], load_model(FISH, textures=False).bounds


def test_the_session_reaches_focused_and_ends_cleanly(session):
    proc = session["proc"]
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = proc.stdout.splitlines()[0]
    states = summary.split("states ", 1)[1].split(";")[0].split()
    assert states[:5] == ["IDLE", "READY", "SYNCHRONIZED", "VISIBLE", "FOCUSED"]
    assert states[-3:] == ["STOPPING", "IDLE", "EXITING"]
    assert f"{FRAMES} frames at 320x240 per eye" in summary


def test_the_runtime_saw_60_frames_with_a_projection_layer_of_two_views(session):
    frames = ended_frames(session["dump"])
    with_layer = [f for f in frames if f[0]]
    assert with_layer == [(1, 2)] * FRAMES
    assert all(f == (0, None) for f in frames if not f[0])  # before the runtime wanted images


def test_60_frames_of_both_eyes_were_recorded(session):
    rec = session["rec"]
    assert sorted(p.name for p in rec.glob("*_left.png")) == [f"frame_{k:05d}_left.png" for k in range(FRAMES)]
    assert len(list(rec.glob("*_right.png"))) == FRAMES and len(list(rec.glob("*.json"))) == FRAMES
    assert not list(rec.glob(".*"))  # no partial files left
    meta, images, eyes = frame(session, 0)
    assert images[0].shape == (240, 320, 3)
    assert set(meta["views"][0]["fov"]) == {"angle_left", "angle_right", "angle_up", "angle_down"}


def test_video_time_follows_display_time(session):
    metas = [frame(session, k)[0] for k in range(FRAMES)]
    d = np.array([m["display_time"] for m in metas], np.int64)
    t = np.array([m["video_time"] for m in metas])
    assert np.all(np.diff(d) > 0)
    np.testing.assert_allclose(t - t[0], (d - d[0]) * 1e-9, atol=1e-6)


def test_each_eye_shows_its_half_of_the_source_through_its_pose(session, fish):
    scene, obj, bounds = fish
    src = session["source"]
    halves = [src[: src.shape[0] // 2], src[src.shape[0] // 2:]]
    for k in (0, FRAMES // 2, FRAMES - 1):
        meta, images, eyes = frame(session, k)
        for e, (image, eye) in enumerate(zip(images, eyes)):
            h, w = image.shape[:2]
            mask = np.ones((h, w), bool)
            x0, y0, x1, y1 = fish_box(obj, bounds, eye, meta["video_time"], w, h)
            mask[y0:y1, x0:x1] = False
            own = equirect_lookup(halves[e], eye.directions(w, h))
            other = equirect_lookup(halves[1 - e], eye.directions(w, h))
            diff = np.abs(image - own)[mask].mean()
            assert diff <= 3.0, (k, e, diff)
            assert np.abs(image - other)[mask].mean() > 20  # the other eye's half is far off


def test_the_fish_is_in_both_eyes_with_the_disparity_of_the_eye_positions(session, fish):
    scene, obj, bounds = fish
    src = session["source"]
    halves = [src[: src.shape[0] // 2], src[src.shape[0] // 2:]]
    from uwmr.animation import object_pose
    for k in (0, FRAMES - 1):
        meta, images, eyes = frame(session, k)
        centre = object_pose(obj, meta["video_time"], 0, bounds).position
        measured, predicted = [], []
        for e, (image, eye) in enumerate(zip(images, eyes)):
            h, w = image.shape[:2]
            x0, y0, x1, y1 = fish_box(obj, bounds, eye, meta["video_time"], w, h, margin=6)
            differs = np.abs(image - equirect_lookup(halves[e], eye.directions(w, h))).max(-1) > 12
            inside = np.zeros_like(differs)
            inside[y0:y1, x0:x1] = True
            assert differs[inside].sum() > 200, "the fish is drawn in this eye"
            assert differs[~inside].mean() < 0.002, "and nowhere else"
            ys, xs = np.nonzero(differs & inside)
            measured.append(xs.mean())
            predicted.append(eye.project([centre], w, h)[0, 0])
        want = predicted[0] - predicted[1]
        got = measured[0] - measured[1]
        assert want > 8  # about 11 px at 1 m for a 63 mm IPD
        assert abs(got - want) <= 1.0 + 0.1 * want, (got, want)


def test_each_eye_equals_a_still_with_its_pose_and_fov(session, fish):
    from uwmr.api import build_scene, render_still
    for k in (0, FRAMES - 1):
        meta, images, eyes = frame(session, k)
        for image, view in zip(images, meta["views"]):
            f = view["fov"]
            angles = [f["angle_left"], f["angle_right"], f["angle_up"], f["angle_down"]]
            sets = session["sets"][1::2] + [f"video.eye={view['eye']}", f"camera.fov_angles={angles}",
                                            f"camera.position={view['pose']['position']}",
                                            f"camera.orientation={view['pose']['orientation']}"]
            scene = build_scene(None, session["photo"], [FISH], sets, size="320x240")
            still = render_still(scene, None, t=meta["video_time"])[..., :3].astype(int)
            assert np.abs(still - image).max() <= 2, (k, view["eye"], np.abs(still - image).max())


def test_still_cli_takes_a_recorded_eye(session, tmp_path):
    """The same through ``uwmr still`` (one eye of the last frame)."""
    meta, images, eyes = frame(session, FRAMES - 1)
    view = meta["views"][1]
    f = view["fov"]
    angles = [f["angle_left"], f["angle_right"], f["angle_up"], f["angle_down"]]
    out = tmp_path / "right.png"
    sets = session["sets"] + ["--set", "video.eye=right", "--set", f"camera.fov_angles={angles}",
                              "--set", f"camera.position={view['pose']['position']}",
                              "--set", f"camera.orientation={view['pose']['orientation']}"]
    proc = subprocess.run([sys.executable, "-m", "uwmr", "still", "--video", session["photo"], "--model", FISH,
                           *sets, "--size", "320x240", "--time", repr(meta["video_time"]), "-o", out],
                          capture_output=True, text=True, env=xr_env(), timeout=120)
    assert proc.returncode == 0, proc.stderr
    still = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert np.abs(still - images[1]).max() <= 2


def test_the_runtime_accepts_the_suggested_bindings_of_four_controllers(session):
    line = session["proc"].stdout.splitlines()[1]
    assert line == ("controllers: bindings accepted for 4 of 4 profiles (khr/simple_controller, "
                    "oculus/touch_controller, htc/vive_controller, valve/index_controller)")
    calls = session["dump"].read_text(errors="replace").count("XrResult xrSuggestInteractionProfileBindings")
    assert calls == 4


# -- bindings, faults, interrupts ------------------------------------------------------------

@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="xvfb-run is not installed (apt-get install xvfb)")
def test_glx_binding_under_xvfb(tmp_path):
    simulated_manifest()
    proc = run_xr(["--runtime", "simulated", "--binding", "glx", "--frames", 3, "--record", tmp_path / "r"],
                  prefix=("xvfb-run", "-a"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(glx): 3 frames at 320x240" in proc.stdout and "FOCUSED" in proc.stdout
    # The GLX eyes show the demo scene like the EGL ones: a real image, not a cleared one.
    left = np.asarray(Image.open(tmp_path / "r" / "frame_00002_left.png"))
    assert left.std() > 10


def test_egl_binding_explicit(tmp_path):
    simulated_manifest()
    proc = run_xr(["--runtime", "simulated", "--binding", "egl", "--frames", 2])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "(egl): 2 frames" in proc.stdout


def test_no_runtime_is_one_line_naming_what_to_install(tmp_path):
    simulated_manifest()
    env = xr_env(XR_RUNTIME_JSON=str(tmp_path / "none.json"))
    proc = run_xr(["--frames", 1], env=env, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("uwmr: error: no OpenXR runtime: install and start an OpenXR runtime")
    assert "`make xr-runtime`" in lines[-1] and "--runtime simulated" in lines[-1]
    assert "Traceback" not in proc.stderr


def test_the_simulated_controllers_are_tracked_and_recorded(session):
    """Monado's simulated controllers (SIMULATED_LEFT/RIGHT=simple) bind to the aim action: each
    recorded frame has both hands' aim poses, left of the head and right of it, in front."""
    meta, images, eyes = frame(session, FRAMES - 1)
    hands = meta["hands"]
    assert len(hands) == 2 and all(h["pose"] is not None for h in hands)
    head = np.mean([v["pose"]["position"] for v in meta["views"]], axis=0)
    left, right = (np.array(h["pose"]["position"]) for h in hands)
    assert left[0] < head[0] < right[0] and np.isclose(right[0] - left[0], 0.4, atol=0.05)
    assert left[2] < head[2] and right[2] < head[2]
    assert all(h["trigger"] == 0.0 and h["grip"] == 0.0 for h in hands)


def test_scene_errors_are_those_of_still(tmp_path):
    simulated_manifest()
    missing = tmp_path / "missing.jpg"
    xr_proc = run_xr(["--runtime", "simulated", "--video", missing, "--frames", 1], timeout=60)
    still = subprocess.run([sys.executable, "-m", "uwmr", "still", "--video", str(missing), "-o",
                            str(tmp_path / "o.png")], capture_output=True, text=True, env=xr_env())
    assert xr_proc.returncode == still.returncode == 2
    assert xr_proc.stderr.strip() == still.stderr.strip() and xr_proc.stderr.count("\n") == 1
    bad = run_xr(["--runtime", "simulated", "--set", "camera.fov=500", "--frames", 1], timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().startswith("uwmr: error: camera.fov")


def test_ctrl_c_mid_session_ends_it_cleanly(tmp_path):
    simulated_manifest()
    proc = subprocess.Popen([sys.executable, "-m", "uwmr", "xr", "--runtime", "simulated", "--record",
                             str(tmp_path / "rec")], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=xr_env())
    try:
        for line in proc.stderr:
            if "the session is focused" in line:
                break
        else:
            pytest.fail("the session never reached FOCUSED")
        deadline = time.monotonic() + 60
        while not list((tmp_path / "rec").glob("frame_00002.json")) and time.monotonic() < deadline:
            time.sleep(0.1)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-2000:]
    assert out.splitlines()[0].split("states ", 1)[1].split(";")[0].split()[-3:] == ["STOPPING", "IDLE", "EXITING"]
    assert "uwmr: interrupted; the session was ended" in err and "Traceback" not in err
    # Every recorded frame is whole: as many left and right images as JSON files.
    rec = tmp_path / "rec"
    n = len(list(rec.glob("*.json")))
    assert n >= 3 and len(list(rec.glob("*_left.png"))) == len(list(rec.glob("*_right.png"))) == n
    assert not list(rec.glob(".*"))


def _video_with_sound(path):
    import av
    with av.open(str(path), "w") as out:
        v = out.add_stream("libx264", rate=10)
        v.width, v.height, v.pix_fmt = 128, 64, "yuv420p"
        a = out.add_stream("aac", rate=48000)
        a.layout = "stereo"
        for k in range(10):
            for p in v.encode(av.VideoFrame.from_ndarray(np.full((64, 128, 3), 20 * k, np.uint8), format="rgb24")):
                out.mux(p)
        tone = (0.2 * np.sin(2 * np.pi * 440 * np.arange(48000) / 48000)).astype(np.float32)
        for i in range(0, 48000, 1024):
            f = av.AudioFrame.from_ndarray(np.stack([tone[i:i + 1024]] * 2), format="fltp", layout="stereo")
            f.sample_rate, f.pts = 48000, i
            for p in a.encode(f):
                out.mux(p)
        for s in (v, a):
            for p in s.encode():
                out.mux(p)


def test_sound_plays_or_one_warning_line(session, tmp_path):
    """A video with sound: played through the system output, or (no output, as on this machine)
    one warning line; a still (the recorded session's photo) gets none."""
    from uwmr.xr.sound import open_output
    simulated_manifest()
    video = tmp_path / "tone.mp4"
    _video_with_sound(video)
    proc = run_xr(["--runtime", "simulated", "--video", video, "--frames", 3])
    assert proc.returncode == 0, proc.stderr[-2000:]
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("uwmr: warning:")]
    try:
        out, _ = open_output(48000)
        out.close()
        has_output = True
    except OSError:
        has_output = False
    if has_output:
        assert warnings == []
    else:
        assert len(warnings) == 1 and warnings[0].startswith("uwmr: warning: no sound output (")
        assert warnings[0].endswith("the video's sound is not played")
        assert "ALSA lib" not in proc.stderr  # alsa-lib's own lines are kept out
    assert "uwmr: warning" not in session["proc"].stderr


def test_bench_xr_reports_both_eye_sizes():
    """Two sessions: the runtime's eye size and one asked for with --eye-size (small here: the
    default second size, a Quest 3's 1832x1920, is the same code at 45 times the pixels)."""
    simulated_manifest()
    from uwmr.xr.bench import QUEST3_EYE, bench_xr
    assert inspect.signature(bench_xr).parameters["sizes"].default == (None, QUEST3_EYE) == (None, (1832, 1920))
    proc = subprocess.run([sys.executable, "-m", "uwmr", "bench", "--xr", "--frames", "1", "--json",
                           "--eye-size", "runtime", "--eye-size", "240x250"],
                          capture_output=True, text=True, env=xr_env(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    result = json.loads(proc.stdout)
    assert [r["eye_size"] for r in result["runs"]] == [[320, 240], [240, 250]]
    for r in result["runs"]:  # issue 23's real-time figures, from the frames run as a headset runs them
        live = r["live"]
        assert live["frame_ms_median"] > 0 and live["render_cpu_ms_median"] > 0
        assert live["frame_ms_median"] <= live["frame_ms_p99"] <= live["frame_ms_max"]
        # The demo's photo: uploaded and analysed once for the whole session.
        assert live["video_frames"] == 1 and live["uploads_per_video_frame"] == 1.0
        assert live["analyses_per_video_frame"] == 1.0 and live["late_video_frames"] == 0
    assert abs(result["budget_ms"] - 1000 / 90) < 1e-9
    for r in result["runs"]:
        assert r["frames"] == 1 and r["missed"] >= 0
        assert r["frame_ms"] >= r["per_frame_ms"] + 2 * r["per_eye_ms"] - 1e-6


def test_the_runtimes_exit_request_ends_the_session_with_exit_0(monkeypatch):
    """STOPPING that the application did not ask for (the runtime's exit request, here made by
    calling xrRequestExitSession behind the loop's back after 3 frames): ended, exit code 0."""
    simulated_manifest()
    import xr

    from uwmr.api import build_scene
    from uwmr.xr import session as xs
    original = xs.FrameLoop.frame

    def frame(self, result):
        original(self, result)
        if result.frames == 3:
            xr.request_exit_session(self.session)
    monkeypatch.setattr(xs.FrameLoop, "frame", frame)
    result = xs.run_session(build_scene(size="160x90"), runtime="simulated", frames=1000, sound=False)
    assert result.exit_code == 0 and 3 <= result.frames < 10
    assert result.states[-3:] == ["STOPPING", "IDLE", "EXITING"]


def test_a_lost_session_is_one_line_and_exit_1(monkeypatch, capsys):
    simulated_manifest()
    import xr

    from uwmr.cli import main
    from uwmr.xr import session as xs

    def lost(self, result, frames, stopper):
        raise xr.SessionLostError()
    monkeypatch.setattr(xs.FrameLoop, "run", lost)
    assert main(["xr", "--runtime", "simulated", "--frames", "5", "--size", "160x90"]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("uwmr")]
    assert len(err) == 1 and err[0].startswith("uwmr: error: Monado(XRT)")
    assert err[0].endswith("25.0.0 lost the session (headset disconnected or the runtime stopped)")


def test_a_linear_swapchain_is_not_encoded_twice(monkeypatch, tmp_path):
    """With a linear RGBA8 swapchain (the runtime would encode for the display) the renderer stores
    linear light: the eye, encoded as the runtime would, matches the still of its pose (8-bit
    linear storage costs precision in the darks, not brightness); twice-encoded would be far
    brighter."""
    simulated_manifest()
    from uwmr.api import build_scene, render_still
    from uwmr.xr import session as xs
    from uwmr.xr import swapchain
    monkeypatch.setattr(swapchain, "PREFERRED", (swapchain.GL_RGBA8,))
    result = xs.run_session(build_scene(size="160x90"), runtime="simulated", frames=2, record=tmp_path,
                            sound=False)
    assert result.swapchain_format == swapchain.GL_RGBA8
    meta, images, eyes = frame({"rec": tmp_path}, 1)
    view = meta["views"][0]
    f = view["fov"]
    angles = [f["angle_left"], f["angle_right"], f["angle_up"], f["angle_down"]]
    scene = build_scene(None, None, [], [f"camera.fov_angles={angles}",
                                         f"camera.position={view['pose']['position']}",
                                         f"camera.orientation={view['pose']['orientation']}"], size="320x240")
    still = render_still(scene, None, t=meta["video_time"])[..., :3].astype(int)
    diff = np.abs(still - images[0])
    assert diff.mean() < 2.0 and np.median(diff) <= 1, (diff.mean(), np.median(diff))


def test_the_haptic_pulse_is_accepted_by_the_runtime(monkeypatch):
    """xrApplyHapticFeedback on each simulated controller (what a grab sends) succeeds."""
    simulated_manifest()
    from uwmr.api import build_scene
    from uwmr.xr import session as xs
    original, pulses = xs.FrameLoop.frame, []

    def frame(self, result):
        original(self, result)
        if result.frames == 2 and not pulses:
            for hand in (0, 1):
                self.controllers.pulse(hand)
                pulses.append(hand)
    monkeypatch.setattr(xs.FrameLoop, "frame", frame)
    result = xs.run_session(build_scene(size="160x90"), runtime="simulated", frames=4, sound=False)
    assert pulses == [0, 1] and result.frames == 4 and result.exit_code == 0


def test_a_truncated_video_plays_on_with_one_line_and_ends_cleanly(tmp_path):
    """A cut-off MP4 (its index first): the headset shows its last frame once the frames run out,
    the session ends as asked (exit 0), and the truncation is one warning line, no traceback."""
    from .test_bad_inputs import noise_mp4
    simulated_manifest()
    full = noise_mp4(tmp_path / "full.mp4", faststart=True)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.25)])
    proc = run_xr(["--runtime", "simulated", "--video", cut, "--frames", 12, "--record", tmp_path / "r"])
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    warnings = [line for line in proc.stderr.splitlines() if line.startswith("uwmr: warning:")]
    assert len(warnings) == 1 and "cut.mp4: the video ends at" in warnings[0], proc.stderr[-2000:]
    import re
    end = float(re.search(r"the video ends at ([0-9.]+) s", warnings[0]).group(1))
    last = json.loads((tmp_path / "r" / "frame_00011.json").read_text())["video_time"]
    assert last > end, (last, end)  # the session went on past the cut
