"""What the soak runs (benchmarks/soak.py, issue 30) count, in seconds instead of ten minutes: the
live playback over a looping video with every auto estimate on, looped and sought many times,
leaves the threads, GL objects and open files as they were; an open-ended headset session keeps
a bounded record of its frames; the samples count what they say (against /proc and os.open)."""

from __future__ import annotations

import os
import threading

import pytest

from uwmr import api
from uwmr.gl.count import GLObjectCounter
from uwmr.procinfo import open_files, soak_sample

from .test_playback import make_clip

pytest.importorskip("imgui_bundle", reason="imgui-bundle is not installed")
from uwmr.viewer.state import ViewerState  # noqa: E402

#: Every auto estimate, refreshed often so that a 1.2 s clip makes several of each per loop.
AUTO = ["lighting.mode=underwater", "lighting.detect_sun=true", "camera_match.mode=auto",
        "camera_match.refresh=0.4", "particles.mode=auto", "particles.refresh=0.6", "video.loop=true",
        "caustics.grid=32", "water.resolution=32"]


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return make_clip(tmp_path_factory.mktemp("soak") / "loop.mp4")  # 36 frames: 1.2 s


@pytest.fixture
def counter(ctx):
    c = GLObjectCounter(ctx)
    yield c
    c.close()


def uwmr_threads() -> list:
    return sorted(t.name for t in threading.enumerate() if t.name.startswith("uwmr"))


def held(counter, clip) -> dict:
    """What must not grow: the pipeline's threads, GL objects per kind, files open on the clip."""
    return {"threads": uwmr_threads(), "gl": dict(counter.live), "files": open_files(clip)}


def test_loops_seeks_and_reopening_leave_threads_gl_objects_and_files_as_they_were(ctx, clip, counter):
    before = uwmr_threads()
    state = ViewerState(ctx, api.build_scene(None, clip, [], AUTO, size="96x48"))
    try:
        state.preview_scale = 1.0
        for _ in range(12):  # a loop of warm-up: every pass, target and estimate made once
            state.step(0.1)
            state.render()
        state.playback.worker.wait()
        state.playback.estimates_worker.wait()
        state.render()   # the estimates applied: the shader variants they ask for (a fog law) made once
        state.playback.orientation.wait_idle()   # the footage's orientation (auto: no metadata), all tracked
        first = held(counter, clip)
        # The decoder's container, the estimates' own reader, the orientation worker's (its
        # refining reader is closed once the track is whole).
        assert first["files"] == 3 and state.playback.orientation.readers == 1, first
        assert first["threads"] == sorted(before + ["uwmr-decode-ahead", "uwmr-estimates", "uwmr-light",
                                                    "uwmr-orientation"]), first
        loops = 0
        for k in range(60):  # 6 s of video: 5 loops, a seek every 7 steps, a reopen of the clip
            t0 = state.t
            state.step(0.1)
            loops += state.t < t0
            if k % 7 == 3:
                state.seek((k * 0.37) % state.duration)
            if k == 30:
                assert state.load_video(clip), state.errors
            state.render()
            counts = state.playback.counts()
            assert counts["decoded_buffer"] <= state.playback.decoder.depth
            assert counts["light_queue"] <= 2
            assert counts["particle_queue"] <= 8 and counts["particle_frames"] <= 6
        state.playback.worker.wait()
        state.playback.estimates_worker.wait()   # its slots' estimates take seconds (the caustics)
        state.playback.orientation.wait_idle()   # the frames skipped at the seeks refined
        assert loops >= 4
        assert state.playback.stats()["estimates"] >= 1 and state.playback.estimates_worker.done >= 1
        assert held(counter, clip) == first
        assert not state.errors, state.errors
    finally:
        state.release()
    assert uwmr_threads() == before
    assert counter.total == 0, counter.live  # everything the window made is released
    assert open_files(clip) == 0


def test_open_files_and_samples_count_what_proc_and_threads_say(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(b"x")
    assert open_files(path) == 0
    fds = [os.open(path, os.O_RDONLY) for _ in range(3)]
    try:
        assert open_files(path) == 3
        total = open_files()
        other = os.open(os.devnull, os.O_RDONLY)
        assert open_files() == total + 1 and open_files(path) == 3
        os.close(other)
        assert open_files() == total
        stop = threading.Event()
        extra = threading.Thread(target=stop.wait, name="soak-test-thread")
        extra.start()
        try:
            s = soak_sample(12.34, video=path, decoded_buffer=3)
            assert s["threads"] == threading.active_count() and "soak-test-thread" in s["thread_names"]
            assert s["video_fds"] == 3 and s["decoded_buffer"] == 3 and s["t"] == 12.3
            with open("/proc/self/status") as f:
                kb = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
            assert abs(s["rss_mb"] - kb / 1024) < 64  # the same process, a moment apart
            assert s["os_threads"] >= s["threads"]
        finally:
            stop.set()
            extra.join()
    finally:
        for fd in fds:
            os.close(fd)
    assert open_files(path) == 0


def test_the_counter_counts_until_closed(ctx):
    c = GLObjectCounter(ctx)
    tex, buf = ctx.texture((4, 4), 4), ctx.buffer(reserve=16)
    assert c.live == {"texture": 1, "buffer": 1}
    tex.release()
    c.close()
    untracked = ctx.texture((4, 4), 4)  # after close: not counted
    buf.release()
    untracked.release()
    assert c.live == {"texture": 0, "buffer": 0} and c.total == 0


@pytest.mark.xr
def test_an_open_ended_session_keeps_the_last_frames_timings_and_counts_missed_once(monkeypatch):
    """Without --frames a session runs for hours: its per-frame timings are the last
    TIMINGS_KEPT frames' (here 4), and the missed refreshes are counted once, at the end (counted
    each frame they cost O(frames) a frame)."""
    from .xr_util import simulated_manifest
    simulated_manifest()
    from uwmr.xr import session as xs
    monkeypatch.setattr(xs, "TIMINGS_KEPT", 4)
    calls = []
    missed = xs.missed_frames
    monkeypatch.setattr(xs, "missed_frames", lambda t, p: (calls.append(len(t)), missed(t, p))[1])
    stop = xs.Stop()
    seen = []

    def on_frame(scene, t):
        seen.append(t)
        if len(seen) >= 9:
            stop.requested = True
    result = xs.run_session(api.build_scene(size="160x90"), runtime="simulated", sound=False, stop=stop,
                            on_frame=on_frame)
    assert result.frames >= 9 and result.exit_code == 130
    for name in xs.TIMINGS:
        assert len(getattr(result, name)) == 4, name
    assert calls == [4]
    assert result.missed == missed(list(result.display_times), list(result.display_periods))
    assert result.samples == []  # samples are a soak run's (seconds)


@pytest.mark.xr
def test_a_soak_session_samples_the_pipeline_every_second(clip):
    from .xr_util import simulated_manifest
    simulated_manifest()
    from uwmr.xr import session as xs
    scene = api.build_scene(None, clip, [], AUTO, size="160x90")
    result = xs.run_session(scene, runtime="simulated", sound=False, seconds=2.5)
    assert result.exit_code == 0 and result.frames >= 1 and 1 <= len(result.samples) <= 4
    last = result.samples[-1]
    # The video open three or four times, never more: the decoder's, the estimates worker's own
    # reader (issue 31), the orientation worker's and, while it refines skipped frames, its second.
    assert 3 <= last["video_fds"] <= 4 and last["gl_objects"] > 0 and last["frames"] <= result.frames
    assert {"uwmr-decode-ahead", "uwmr-light", "uwmr-estimates", "uwmr-orientation"} <= set(last["thread_names"])
    assert "uwmr-estimate" not in last["thread_names"]   # the camera's own worker is retired (issue 31)
    assert last["decoded_buffer"] <= 4 and last["timings_kept"] == last["frames"]  # under TIMINGS_KEPT frames
    assert len(result.frame_s) == result.frames <= xs.TIMINGS_KEPT
    assert [s["t"] for s in result.samples] == sorted(s["t"] for s in result.samples)
