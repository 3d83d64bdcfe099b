"""The headset path's pure parts, no runtime needed: the display clock, binding and format choice,
the controller interactions with injected hands, the recording folder, the eye geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwmr.interaction import Interaction
from uwmr.scene import ObjectParams, Scene
from uwmr.xr.bindings import choose_binding
from uwmr.xr.clock import VideoClock
from uwmr.xr.interaction import REACH, Hand, HandInteraction, fish_positions
from uwmr.xr.runtime import XrUnavailableError
from uwmr.xr.swapchain import GL_RGBA8, GL_RGBA16F, GL_SRGB8_ALPHA8, choose_format
from uwmr.xr.views import EyeView

PERIOD = 11_111_111  # ns, 90 Hz


def fake_display_times(n, skipped, start=123_456_789_000):
    """Predicted display times of a runtime that skips the display periods in ``skipped``."""
    times, k = [], 0
    while len(times) < n:
        if k not in skipped:
            times.append(start + k * PERIOD)
        k += 1
    return times


def test_video_time_follows_the_display_clock_and_skips_with_it():
    times = fake_display_times(20, skipped={5, 6, 13})
    clock = VideoClock(start=2.0, duration=100.0, loop=True)
    got = [clock.video_time(t) for t in times]
    want = [2.0 + (t - times[0]) * 1e-9 for t in times]
    np.testing.assert_allclose(got, want, atol=1e-9)
    steps = np.diff(got)
    # A dropped display period shows up as a video step of two or three periods: the video skips
    # with the display, it never slows down.
    assert np.isclose(steps[4], 3 * PERIOD * 1e-9) and np.isclose(steps[10], 2 * PERIOD * 1e-9)
    assert np.allclose(np.delete(steps, [4, 10]), PERIOD * 1e-9)


def test_video_time_loops_and_holds_at_the_end():
    loop = VideoClock(start=0.0, duration=1.0, loop=True)
    hold = VideoClock(start=0.0, duration=1.0, loop=False)
    t0 = 10**12
    for clock in (loop, hold):
        clock.video_time(t0)
    assert math.isclose(loop.video_time(t0 + 1_250_000_000), 0.25, abs_tol=1e-9)
    assert hold.video_time(t0 + 1_250_000_000) == 1.0


def test_a_looping_video_that_starts_late_loops_over_what_is_left():
    """``video.start`` 2.5 s into a 4 s video: the headset plays 2.5 → 4 s, then 2.5 s again — the
    loop is the 1.5 s after the start, not the video's whole 4 s (issue 27)."""
    clock = VideoClock(start=2.5, duration=4.0, loop=True)
    t0 = 10**12
    got = [clock.video_time(t0 + int(dt * 1e9)) for dt in (0.0, 1.0, 1.49, 1.5, 2.0, 3.2, 4.6)]
    np.testing.assert_allclose(got, [2.5, 3.5, 3.99, 2.5, 3.0, 2.7, 2.6], atol=1e-6)


def test_video_time_picks_the_video_frame_for_the_display_time(tmp_path):
    """A generated 10 fps video whose frame k is grey level 20k: the frame shown for each display
    time is the one at its video time, through a runtime clock that skips periods."""
    import av

    from uwmr.video import VideoSource
    path = tmp_path / "levels.mp4"
    with av.open(str(path), "w") as out:
        s = out.add_stream("libx264", rate=10)
        s.width, s.height, s.pix_fmt = 64, 32, "yuv444p"
        s.options = {"crf": "0"}
        for k in range(10):
            frame = av.VideoFrame.from_ndarray(np.full((32, 64, 3), 20 * k, np.uint8), format="rgb24")
            for packet in s.encode(frame):
                out.mux(packet)
        for packet in s.encode():
            out.mux(packet)
    times = fake_display_times(40, skipped=set(range(10, 30)), start=0)
    clock = VideoClock(0.0, 1.0, loop=False)
    with VideoSource(path, require_equirect=False) as source:
        for t_display in times:
            t = clock.video_time(t_display)
            level = float(source.frame_at(t)[..., 0].mean())
            assert abs(level - 20 * min(int(t * 10 + 1e-6), 9)) <= 2, (t_display, t, level)


def test_no_opengl_binding_is_one_line():
    with pytest.raises(XrUnavailableError) as info:
        choose_binding("auto", ["XR_KHR_vulkan_enable2", "XR_MND_headless"], "Some Runtime 1.0")
    msg = str(info.value)
    assert "Some Runtime 1.0 offers no OpenGL binding (XR_KHR_opengl_enable" in msg and "\n" not in msg


@pytest.mark.parametrize("requested, platform, display, exts, want", [
    ("auto", "linux", "", ["XR_KHR_opengl_enable", "XR_MNDX_egl_enable"], "egl"),
    ("auto", "linux", ":99", ["XR_KHR_opengl_enable", "XR_MNDX_egl_enable"], "glx"),
    ("auto", "win32", "", ["XR_KHR_opengl_enable"], "wgl"),
    ("glx", "linux", ":0", ["XR_KHR_opengl_enable"], "glx"),
])
def test_binding_choice(requested, platform, display, exts, want):
    assert choose_binding(requested, exts, platform=platform, display=display) == want


@pytest.mark.parametrize("requested, display, exts, needle", [
    ("auto", "", ["XR_KHR_opengl_enable"], "no X display"),
    ("egl", "", ["XR_KHR_opengl_enable"], "--binding egl: the OpenXR runtime has no XR_MNDX_egl_enable"),
    ("glx", "", ["XR_KHR_opengl_enable", "XR_MNDX_egl_enable"], "--binding glx: no X display"),
])
def test_binding_refusals_are_one_line(requested, display, exts, needle):
    with pytest.raises(XrUnavailableError, match=needle):
        choose_binding(requested, exts, platform="linux", display=display)


def test_swapchain_format_prefers_srgb_then_linear():
    assert choose_format([GL_RGBA8, GL_SRGB8_ALPHA8, GL_RGBA16F]) == (GL_SRGB8_ALPHA8, True)
    assert choose_format([GL_RGBA16F, GL_RGBA8]) == (GL_RGBA8, False)
    assert choose_format([0x1234]) == (0x1234, False)
    with pytest.raises(XrUnavailableError, match="no swapchain formats"):
        choose_format([])


def test_eye_directions_and_projection_agree():
    q = (0.1, 0.2, -0.05, 0.97)
    eye = EyeView((0.03, 1.6, 0.1), q, (-0.8, 0.7, 0.75, -0.85))
    d = eye.directions(40, 30)
    # Each pixel centre's ray, put at 3 m, projects back onto that pixel centre.
    pts = np.asarray(eye.position) + 3.0 * d.reshape(-1, 3)
    px = eye.project(pts, 40, 30).reshape(30, 40, 2)
    xs, ys = np.meshgrid(np.arange(40) + 0.5, np.arange(30) + 0.5)
    np.testing.assert_allclose(px[..., 0], xs, atol=1e-9)
    np.testing.assert_allclose(px[..., 1], ys, atol=1e-9)
    # The top-left ray leans left (negative angle_left) and up.
    local = eye.rotation.T @ d[0, 0]
    assert math.isclose(local[0] / -local[2], math.tan(-0.8) + 0.5 / 40 * (math.tan(0.7) - math.tan(-0.8)))


# -- controllers, with injected hands ------------------------------------------------------------

def scene_with_fish(*positions, animation="none"):
    s = Scene()
    s.objects = [ObjectParams(model="fish.glb", position=list(p), animation=animation) for p in positions]
    return s


def no_bounds(obj):
    return None


IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


def hand(pos, trigger=0.0, grip=0.0, q=IDENTITY):
    return Hand(pose=(np.asarray(pos, float), np.asarray(q, float)), trigger=trigger, grip=grip)


def test_trigger_drops_food_at_the_controller_and_the_fish_come():
    scene = scene_with_fish([0.0, 0.0, -3.0], [1.0, 0.0, -3.0], animation="swim")
    hi = HandInteraction()
    positions = fish_positions(scene, 0.0, no_bounds, hi.interaction)
    idle = Hand(pose=None)
    events = hi.update([idle, hand([0.2, -0.1, -0.6], trigger=1.0)], 0.0, positions)
    assert events[0][:2] == ("food", 1) and np.allclose(events[0][2], [0.2, -0.1, -0.6])
    assert np.allclose(hi.interaction.food[0], [0.2, -0.1, -0.6])
    # Held down: no second drop; a few seconds on, every fish is nearer the food than without it.
    assert hi.update([idle, hand([0.2, -0.1, -0.6], trigger=0.9)], 0.1, positions) == []
    fed = fish_positions(scene, 3.0, no_bounds, hi.interaction)
    free = fish_positions(scene, 3.0, no_bounds, Interaction())
    food = hi.interaction.food[0]
    for i in free:
        assert np.linalg.norm(fed[i] - food) < 0.5 * np.linalg.norm(free[i] - food)


def test_grip_grabs_the_nearest_fish_within_reach_and_it_follows_the_hand():
    scene = scene_with_fish([0.0, 0.0, -1.0], [0.25, 0.0, -1.0], [3.0, 0.0, -1.0])
    hi = HandInteraction()
    pos = fish_positions(scene, 0.0, no_bounds, hi.interaction)
    # Out of reach of every fish: nothing grabbed.
    assert hi.update([hand([1.5, 0.0, -1.0], grip=1.0)], 0.0, pos) == []
    hi.update([hand([1.5, 0.0, -1.0], grip=0.0)], 0.0, pos)
    # Nearer fish 1 (0.05 m) than fish 0 (0.2 m): fish 1, with a pulse event.
    events = hi.update([hand([0.2, 0.0, -1.0], grip=1.0)], 0.1, pos)
    assert events == [("grab", 0, 1)]
    # The hand moves and turns 90° about +Y: the fish keeps its place in the hand.
    q = np.array([0.0, math.sin(math.pi / 4), 0.0, math.cos(math.pi / 4)])
    hi.update([hand([0.5, 0.3, -0.5], grip=0.8, q=q)], 0.2, pos)
    drawn = fish_positions(scene, 0.2, no_bounds, hi.interaction)
    # Offset (0.05, 0, 0) in the hand's frame, turned 90° about +Y -> (0, 0, -0.05).
    np.testing.assert_allclose(drawn[1], [0.5, 0.3, -0.55], atol=1e-9)
    np.testing.assert_allclose(drawn[0], [0.0, 0.0, -1.0])  # the others stay
    # Released (below the release threshold): it stays where it was let go.
    events = hi.update([hand([0.5, 0.3, -0.5], grip=0.1, q=q)], 0.3, pos, scene)
    assert events == [("release", 0, 1)]
    np.testing.assert_allclose(scene.objects[1].position, [0.5, 0.3, -0.55], atol=1e-9)
    assert 1 not in hi.interaction.held


def test_grip_hysteresis_and_reach():
    scene = scene_with_fish([0.0, 0.0, -1.0])
    hi = HandInteraction()
    pos = fish_positions(scene, 0.0, no_bounds, hi.interaction)
    near = [0.0, 0.0, -1.0 + REACH * 0.9]
    assert hi.update([hand(near, grip=0.55)], 0.0, pos) == []        # below the press threshold
    assert hi.update([hand(near, grip=0.65)], 0.0, pos) == [("grab", 0, 0)]
    assert hi.update([hand(near, grip=0.45)], 0.0, pos) == []        # above the release one: held
    assert hi.update([hand(near, grip=0.35)], 0.0, pos) == [("release", 0, 0)]
    far = [0.0, 0.0, -1.0 + REACH * 1.1]
    hi.update([hand(far, grip=0.0)], 0.0, pos)
    assert hi.update([hand(far, grip=1.0)], 0.0, pos) == []


def test_two_hands_cannot_hold_the_same_fish():
    scene = scene_with_fish([0.0, 0.0, -1.0])
    hi = HandInteraction()
    pos = fish_positions(scene, 0.0, no_bounds, hi.interaction)
    h = hand([0.0, 0.0, -0.9], grip=1.0)
    assert hi.update([h, h], 0.0, pos) == [("grab", 0, 0)]


# -- recording folder, CLI refusals ------------------------------------------------------------

def test_record_folder_errors(tmp_path):
    from uwmr.errors import InputError
    from uwmr.xr.record import check_record_dir
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="is a file, expected a folder"):
        check_record_dir(f)
    with pytest.raises(InputError, match="does not exist"):
        check_record_dir(tmp_path / "no" / "such")
    assert check_record_dir(tmp_path / "new").is_dir()


def test_simulated_runtime_not_built_names_make_xr_runtime(tmp_path, monkeypatch, capsys):
    from uwmr.cli import main
    monkeypatch.setenv("UWMR_XR_RUNTIME_CACHE", str(tmp_path))
    assert main(["xr", "--runtime", "simulated", "--frames", "1"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("uwmr: error: --runtime simulated: the simulated runtime is not built")
    assert "make xr-runtime" in err and len(err.splitlines()) == 1


def test_session_lost_is_one_line_and_exit_1(monkeypatch, capsys):
    from uwmr.cli import main
    from uwmr.xr import session
    from uwmr.xr.runtime import SessionLostError

    def lost(*a, **k):
        raise SessionLostError("Monado(XRT) 25.0.0 lost the session (headset disconnected or the "
                               "runtime stopped)")
    monkeypatch.setattr(session, "run_session", lost)
    assert main(["xr", "--frames", "1"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["uwmr: error: Monado(XRT) 25.0.0 lost the session (headset disconnected or the "
                   "runtime stopped)"]


def test_form_factor_unavailable_waits_then_one_line(monkeypatch):
    """The runtime says no headset for the whole wait: one line after it, retried meanwhile."""
    import xr

    from uwmr.xr import runtime
    calls = []

    def no_headset(instance, info):
        calls.append(now[0])
        raise xr.FormFactorUnavailableError()
    now = [0.0]
    monkeypatch.setattr(xr, "get_system", no_headset)

    def sleep(dt):
        now[0] += dt
    with pytest.raises(XrUnavailableError) as info:
        runtime.get_system(None, "Monado(XRT) 25.0.0", wait=3.0, clock=lambda: now[0], sleep=sleep)
    assert str(info.value) == ("no headset connected: Monado(XRT) 25.0.0 answered "
                               "XR_ERROR_FORM_FACTOR_UNAVAILABLE for 3 s; connect and switch on the "
                               "headset, or pass --runtime simulated")
    assert len(calls) > 5 and calls[-1] >= 3.0


def test_missed_frames_count_the_refreshes_without_a_new_frame():
    from uwmr.xr.session import missed_frames
    # A 16 ms display; the runtime lengthens its predicted period for a slow application (Monado).
    times = [0, 16_000_000, 48_000_000, 112_000_000, 128_000_000]
    periods = [16_000_000, 16_000_000, 32_000_000, 64_000_000, 64_000_000]
    assert missed_frames(times, periods) == 0 + 1 + 3 + 0
    assert missed_frames(times[:1], periods[:1]) == 0
