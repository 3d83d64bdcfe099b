"""The window's headset button: the session runs in a child process while the window keeps its
preview, and a parameter changed in the window reaches the running session (against the
simulated runtime; skipped without it)."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.viewer.headset import toml_value
from uwmr.viewer.state import ViewerState

from .xr_util import simulated_manifest

pytestmark = pytest.mark.xr  # the simulated runtime: not in `make check`


def wait(cond, timeout=120.0):
    deadline = time.monotonic() + timeout
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.1)
    return cond()


def test_toml_values_round_trip():
    import tomllib
    for v in (True, 2, 1.5, [0.1, -2.0, 3.0], "a \"quoted\" name"):
        assert tomllib.loads(f"x = {toml_value(v)}")["x"] == v


def test_a_headset_session_from_the_window_keeps_the_preview_and_takes_live_parameters(ctx, tmp_path):
    simulated_manifest()
    state = ViewerState(ctx, api.build_scene(size="160x90"))
    rec = tmp_path / "rec"
    try:
        assert state.start_headset("simulated", ["--record", rec])
        assert wait(lambda: state.headset.focused or state.headset.finished), "no session"
        assert not state.headset.finished, state.headset.error
        assert wait(lambda: (rec / "frame_00002.json").exists())
        # The window goes on drawing its preview while the headset runs.
        preview = state.render(readback=True)
        assert preview is not None and preview.shape == (90, 160, 4) and preview[..., :3].std() > 5
        # A parameter changed in the window reaches the session between two of its frames.
        assert state.set("output.exposure", 2.5)
        assert wait(lambda: state.headset.applied)
        frame, line = state.headset.applied[0]
        assert line == "output.exposure=2.5"
        assert wait(lambda: (rec / f"frame_{frame + 1:05d}.json").exists())
        state.stop_headset()
        assert state.headset.wait(60) and state.headset.returncode == 130
    finally:
        state.release()
    def mean(k):
        return np.asarray(Image.open(rec / f"frame_{k:05d}_left.png")).astype(float).mean()
    # Exposure 2.5 brightens the frames from then on by about 40 levels (the sky clips at 255);
    # the head's wobble moves neighbouring frames' means by a few levels only.
    assert frame >= 2  # the change was sent after frame 2 was recorded
    assert abs(mean(frame - 1) - mean(frame - 2)) < 8
    assert mean(frame + 1) > mean(frame - 1) + 20
    assert json.loads((rec / f"frame_{frame:05d}.json").read_text())["display_time"] > 0


def test_a_failing_headset_session_shows_its_one_line(ctx, tmp_path, monkeypatch):
    monkeypatch.setenv("UWMR_XR_RUNTIME_CACHE", str(tmp_path))
    state = ViewerState(ctx, api.build_scene(size="160x90"))
    try:
        state.start_headset("simulated")
        assert state.headset.wait(60)
        assert state.headset.returncode == 2
        assert state.headset.error.startswith("--runtime simulated: the simulated runtime is not built")
    finally:
        state.release()
