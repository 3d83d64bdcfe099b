"""The footage's orientation estimated live (issue 32 item 3): on a worker a few frames ahead of
the one shown, never on the render thread, the same track as the batch estimate of a still or
an export (``render/orientation_live.py``).

The clip films a level panorama (``coral_top.jpg``) with the camera turned along a known track
(a 40° turn, ±6° pitch and roll wobbles) through H.264, as ``tests/test_track_renders.py``."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from uwmr.analysis.equirect import camera_to_world, equirect_directions, equirect_lookup
from uwmr.estimators import motion
from uwmr.estimators.orientation import TrackEstimate
from uwmr.render.orientation import FrameTrack
from uwmr.render.orientation_live import LEAD, LiveOrientation
from uwmr.scene import scene_from_dict

from .orientation_footage import coral, rotation_errors
from .particle_footage import write_h264

FPS, FRAMES = 10, 14
PW, PH = 384, 192


def true_angles(t):
    return (40.0 * t / (FRAMES / FPS), 6.0 * math.sin(2 * math.pi * 0.8 * t),
            6.0 * math.sin(2 * math.pi * 1.3 * t + 1.0))


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("live")
    world = coral(PW).astype(np.float64)
    d = equirect_directions(PW, PH).astype(np.float64)
    frames = [np.clip(np.round(equirect_lookup(world, d @ camera_to_world(true_angles(i / FPS)).T)), 0, 255)
              .astype(np.uint8) for i in range(FRAMES)]
    turned = write_h264(tmp / "turned.mp4", frames, FPS)
    level = write_h264(tmp / "level.mp4", [world.astype(np.uint8)] * 6, FPS)
    return tmp, turned, level


def scene_of(tmp, video, **video_keys):
    return scene_from_dict({"video": {"path": str(video), "motion": "footage", **video_keys},
                            "lighting": {"mode": "naive", "itm": False, "shadows": False},
                            "camera_match": {"mode": "off"}, "output": {"width": 96, "height": 54},
                            "camera": {"fov": 60.0}}, base_dir=tmp)


def _until(cond, timeout=60.0):
    end = time.monotonic() + timeout
    while not cond() and time.monotonic() < end:
        time.sleep(0.01)
    assert cond()


@pytest.fixture
def threads_of_add(monkeypatch):
    """The names of the threads that track a frame."""
    names = []
    real = TrackEstimate.add

    def add(self, frame, t):
        names.append(threading.current_thread().name)
        return real(self, frame, t)
    monkeypatch.setattr(TrackEstimate, "add", add)
    return names


def test_the_live_pipeline_tracks_ahead_on_its_worker_and_gives_the_batch_track(ctx, clip, monkeypatch,
                                                                                threads_of_add):
    from uwmr.render.pipeline import make_renderer
    from uwmr.render.playback import Playback
    from uwmr.video.source import open_video
    tmp, turned, _ = clip
    scene = scene_of(tmp, turned, stabilize="full")

    def refuse(*a, **k):
        raise AssertionError("the batch estimate was made before the first frame")
    monkeypatch.setattr(motion, "estimate_footage", refuse)
    renderer = make_renderer(ctx, scene, live=True)
    assert renderer.options.orientation_track is None        # not estimated here
    with open_video(scene) as src:
        pb = Playback(renderer, src)
        try:
            live = pb.orientation
            assert isinstance(live, LiveOrientation)
            ft = renderer.options.orientation_track
            assert isinstance(ft, FrameTrack) and ft.track is live
            for i in range(FRAMES):
                pb.frame(i / FPS)
                if i == 0:   # the first frame waited for its own orientation, no more
                    assert live.tracked >= 1
                _until(lambda: live.tracked >= min(i + LEAD, FRAMES - 1) + 1)
            assert live.skipped == 0 and live.error is None
            # The uploaded frame was levelled with its own frame's estimate (shown before? counted).
            assert renderer.image_t == pytest.approx((FRAMES - 1) / FPS)
            stats = pb.stats()
            assert stats["orientation_tracked"] == FRAMES and stats["orientation_s"] > 0
            from uwmr.render.live_figures import live_figures
            figures = live_figures([0.1], [0.05], stats)      # uwmr bench's lines
            assert figures["orientation_tracked"] == FRAMES and figures["orientation_skipped"] == 0
            assert figures["orientation_ms_per_frame"] == pytest.approx(1e3 * stats["orientation_s"] / FRAMES)
            rows = np.asarray(live.rows())
        finally:
            pb.close()
    assert not any(t.name == "uwmr-orientation" for t in threading.enumerate())
    assert renderer.options.orientation_track is None         # the closed pipeline's track let go
    renderer.release()
    assert set(threads_of_add) == {"uwmr-orientation"}        # never the render thread
    # Against the truth, and the batch estimate (a still's, an export's) of the same frames.
    err = rotation_errors(rows[:, 1:], np.array([true_angles(t) for t in rows[:, 0]]))
    assert np.sqrt(np.mean(err ** 2)) < 1.0 and err.max() < 2.5, err
    monkeypatch.undo()
    batch = np.asarray(motion.footage_track(scene, progress=lambda *a: None).rows())
    assert rows.shape == batch.shape and np.allclose(rows, batch, atol=1e-9)
    assert np.allclose(ft.at(0.55), batch[5, 1:], atol=1e-9)   # read at its frame's time


def test_a_worker_behind_the_frames_shown_tracks_the_next_one_shown_then_refines(clip, monkeypatch):
    """Paced frame by frame: a display showing every third frame gets ahead of the worker, which
    skips to the frame to be shown next; idle, it refines the skipped ones (the batch's track)."""
    tmp, turned, _ = clip
    scene = scene_of(tmp, turned)
    tokens, free = threading.Semaphore(0), threading.Event()
    real = TrackEstimate.add

    def add(self, frame, t):
        if not free.is_set():
            assert tokens.acquire(timeout=30)
        return real(self, frame, t)
    monkeypatch.setattr(TrackEstimate, "add", add)
    live = LiveOrientation(scene, FPS, FRAMES / FPS, lead=1)
    try:
        live.show(0.0)
        tokens.release(2)
        _until(lambda: live.tracked == 2)                        # frames 0, 1; frame 2 next (in order)
        live.show(0.3)
        live.show(0.6)                                           # every third frame shown: 3, 6
        tokens.release(2)
        _until(lambda: live.tracked == 4)
        times = np.round(np.asarray(live.rows())[:, 0] * FPS).astype(int).tolist()
        assert times == [0, 1, 2, 9] and live.skipped == 6 and live.refined == 0   # 9: shown next
        late = live.late
        assert live.at(1.25) == live.at(1.3)                     # past the last tracked: held
        assert live.shown_late(1.2) and live.shown_late(0.5)     # held; slerped over a gap
        assert not live.shown_late(0.9) and not live.shown_late(0.15)
        assert live.late == late + 2                             # counted
        free.set()
        tokens.release(1)
        _until(lambda: live.tracked == FRAMES and live.skipped == 0)   # refined, then on to the end
        rows = np.asarray(live.rows())
        assert np.round(rows[:, 0] * FPS).astype(int).tolist() == list(range(FRAMES)) and live.refined == 10
    finally:
        free.set()
        tokens.release(100)
        live.close()
    monkeypatch.undo()
    batch = np.asarray(motion.footage_track(scene, progress=lambda *a: None).rows())
    assert np.allclose(rows, batch, atol=1e-9)                   # the batch's track of the clip


def test_a_level_static_clip_is_read_level_and_not_levelled(ctx, clip):
    from uwmr.render.pipeline import make_renderer
    from uwmr.render.playback import Playback
    from uwmr.video.source import open_video
    tmp, _, level = clip
    scene = scene_of(tmp, level)
    renderer = make_renderer(ctx, scene, live=True)
    with open_video(scene) as src:
        pb = Playback(renderer, src)
        try:
            for i in range(6):
                pb.frame(i / FPS)
                _until(lambda: pb.orientation.tracked >= min(i + LEAD, 5) + 1)
            assert pb.orientation.is_static
            assert all(pb.orientation.at(i / FPS) == (0.0, 0.0, 0.0) for i in range(6))
            assert renderer.analysis.level is None and not renderer.analysis.levelled   # skipped
        finally:
            pb.close()
            renderer.release()


def test_the_window_plots_the_live_track_as_it_grows(ctx, clip):
    from uwmr.viewer.state import ViewerState
    tmp, turned, _ = clip
    state = ViewerState(ctx, scene_of(tmp, turned))
    try:
        assert state.renderer.options.orientation_track is None and state.orientation_track is None
        flat = state.track()
        assert flat.shape == (2, 4) and not np.any(flat[:, 1:])   # nothing tracked yet: the fixed
        state.render()
        live = state.playback.orientation
        _until(lambda: live.tracked >= LEAD + 1)
        rows = state.track()
        assert len(rows) == live.tracked and np.allclose(rows, live.rows())
        assert state.track() is rows                              # not read again without new rows
        from uwmr.viewer.estimate_views import track_words
        assert track_words(state).startswith(f"from the footage, live: {live.tracked} frames tracked")
    finally:
        state.release()


def test_a_file_faster_than_the_batch_rate_is_tracked_on_the_batch_frames(clip):
    """A 60 fps file: the batch tracks every other frame (``MAX_RATE`` 30) and the last; the live
    worker the same ones, so its track is the batch's."""
    tmp, _, _ = clip
    world = coral(PW).astype(np.float64)
    d = equirect_directions(PW, PH).astype(np.float64)
    frames = [np.clip(np.round(equirect_lookup(world, d @ camera_to_world(true_angles(i / 60.0)).T)), 0, 255)
              .astype(np.uint8) for i in range(12)]
    scene = scene_of(tmp, write_h264(tmp / "sixty.mp4", frames, 60.0))
    batch = np.asarray(motion.footage_track(scene, progress=lambda *a: None).rows())
    assert np.round(batch[:, 0] * 60).astype(int).tolist() == [0, 2, 4, 6, 8, 10, 11]
    live = LiveOrientation(scene, 60.0, 12 / 60.0)
    try:
        live.show(0.0)
        _until(lambda: live.tracked == len(batch))
        time.sleep(0.1)
        assert live.tracked == len(batch) and np.allclose(live.rows(), batch, atol=1e-9)
    finally:
        live.close()
