"""Chunked rendering over Ray (uwmr.distributed): any split gives the frames of one process.

One local Ray runtime serves the whole module (started with uwmr's own settings: token auth, no
dashboard), small frames and a dozen or two of them keep it quick; ``output.crf=0`` (lossless)
makes "the same frames" exact. The command-line cases (Ctrl-C, a cluster) are in
test_distributed_cli.py.
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from uwmr import api
from uwmr.errors import InputError, ParameterError
from uwmr.scene import ObjectParams

from .distributed_util import audio_samples, audio_seconds, frame_times, max_difference, sun_video

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'uwmr[cluster]')")
pytestmark = [pytest.mark.ray, pytest.mark.slow]


@pytest.fixture(scope="module")
def runtime():
    from uwmr.distributed.runtime import local_runtime
    with local_runtime(3) as root:
        yield root


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return sun_video(tmp_path_factory.mktemp("video") / "sun.mp4")


def scene_for(video, *overrides, size="160x90"):
    return api.build_scene(video=str(video), size=size, fps=10,
                           overrides=["output.crf=0", "output.quality=fast", *overrides])


# ------------------------------------------------------------------------------- no Ray needed
def test_chunk_ranges_cover_the_render_in_order():
    from uwmr.distributed.split import MIN_CHUNK_FRAMES, chunk_ranges
    for total in (1, 29, 30, 59, 60, 61, 100, 1000, 18001):
        for workers in (1, 2, 3, 16):
            ranges = chunk_ranges(total, workers)
            assert ranges[0][0] == 0 and ranges[-1][1] == total
            assert all(a < b for a, b in ranges)
            assert all(b == a2 for (_, b), (a2, _) in zip(ranges, ranges[1:]))
            sizes = [b - a for a, b in ranges]
            assert len(ranges) <= 2 * workers
            assert len(ranges) == 1 or min(sizes) >= MIN_CHUNK_FRAMES
            assert max(sizes) - min(sizes) <= 1
            if total >= 2 * workers * MIN_CHUNK_FRAMES:
                assert len(ranges) == 2 * workers
    assert chunk_ranges(10, 3, chunk_frames=4) == [(0, 4), (4, 8), (8, 10)]
    with pytest.raises(ParameterError, match="--chunk-frames 0"):
        chunk_ranges(10, 3, chunk_frames=0)


def test_windowed_sun_is_the_tracker_over_the_last_frames_and_close_to_the_unbounded_average():
    from uwmr.analysis.sun_estimate import SunEstimate
    from uwmr.analysis.sun_tracker import SunTracker
    from uwmr.analysis.sun_window import WINDOW_TOLERANCE, WindowedSunTracker, window_frames
    assert window_frames(0.0) == 1
    assert 0.8 ** window_frames(0.8) <= WINDOW_TOLERANCE < 0.8 ** (window_frames(0.8) - 1)
    rng = np.random.default_rng(3)
    estimates = []
    for i in range(80):
        az, el = np.radians(20 * np.sin(i / 9) + rng.normal(0, 2)), np.radians(60 + rng.normal(0, 2))
        d = [np.sin(az) * np.cos(el), np.sin(el), -np.cos(az) * np.cos(el)]
        estimates.append(SunEstimate.from_direction(d, (1.0, 0.9, 0.8), 5.0 + rng.normal(), 0.01))
    windowed, unbounded = WindowedSunTracker(0.8), SunTracker(0.8)
    w = windowed.window
    for i, e in enumerate(estimates):
        got, full = windowed.update(e), unbounded.update(e)
        fresh = SunTracker(0.8)
        for x in estimates[max(0, i - w + 1): i + 1]:
            want = fresh.update(x)
        np.testing.assert_array_equal(got.direction, want.direction)
        assert got.intensity == want.intensity
        # The frames left out weigh at most 0.8**w: the light differs by well under an 8-bit level.
        assert abs(got.intensity - full.intensity) <= 2 * WINDOW_TOLERANCE * 8.0
        assert np.degrees(np.arccos(min(1.0, float(np.dot(got.direction, full.direction))))) < 0.5


def test_chunks_rendered_apart_and_joined_give_the_frames_of_one_process(ctx, tmp_path, video):
    """Chunks start inside caustic slots (update_every 2 under the software budget) and in the
    middle of the sun's smoothing: their lead-in makes them equal (no Ray involved)."""
    from uwmr.distributed.chunk import render_chunk
    from uwmr.distributed.join import join_chunks
    scene = scene_for(video, "caustics.update_every=2")
    one = api.render_video(scene, tmp_path / "one.mp4", frames=12, ctx=ctx)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 12)
    parts = []
    for k, (a, b) in enumerate([(0, 5), (5, 6), (6, 12)]):
        parts.append(tmp_path / f"c{k}.mp4")
        stats = render_chunk(scene, times, a, b, parts[-1])
        assert stats["frames"] == b - a
    joined = join_chunks(parts, tmp_path / "joined.mp4", scene.output.fps)
    assert max_difference(one, joined) <= 1


def test_a_chunk_given_the_drivers_orientation_estimate_does_not_make_it_again(ctx, tmp_path, video, monkeypatch):
    """The footage's orientation (auto, a file without motion metadata) is estimated once by the
    driver (``chunk_footage``) and kept by each chunk (``keep_footage``)."""
    from uwmr.distributed.chunk import render_chunk
    from uwmr.estimators import motion
    from uwmr.render.orientation import chunk_footage
    scene = scene_for(video)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 6)
    footage = chunk_footage(scene, times[-1])
    assert footage is not None and footage[0].source == "footage"
    assert chunk_footage(scene_for(video, "video.motion=off"), times[-1]) is None
    made = []
    real = motion._estimate

    def counting(*a, **k):
        made.append(a)
        return real(*a, **k)
    monkeypatch.setattr(motion, "_estimate", counting)
    motion._FOOTAGE.clear()
    render_chunk(scene, times, 3, 6, tmp_path / "given.mp4", footage=footage)
    assert made == []
    motion._FOOTAGE.clear()
    render_chunk(scene, times, 3, 6, tmp_path / "alone.mp4")
    assert len(made) == 1                                      # without it the chunk estimates
    assert max_difference(tmp_path / "given.mp4", tmp_path / "alone.mp4") == 0


def test_joined_chunks_keep_the_timestamps_of_one_process(ctx, tmp_path, video):
    """Every frame of the joined file is shown when the one-process render shows it: the same
    first timestamp and start time (a chunk shifted by a frame still decodes the same pictures)."""
    from uwmr.distributed.chunk import render_chunk
    from uwmr.distributed.join import join_chunks
    scene = scene_for(video, size="64x36")
    one = api.render_video(scene, tmp_path / "one.mp4", frames=7, ctx=ctx)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 7)
    parts = []
    for k, (a, b) in enumerate([(0, 3), (3, 7)]):
        parts.append(tmp_path / f"c{k}.mp4")
        render_chunk(scene, times, a, b, parts[-1])
    joined = join_chunks(parts, tmp_path / "joined.mp4", scene.output.fps)
    (t_one, start_one), (t_joined, start_joined) = frame_times(one), frame_times(joined)
    assert t_one == pytest.approx([k / 10 for k in range(7)], abs=1e-6)
    assert t_joined == pytest.approx(t_one, abs=1e-6)
    assert start_joined == pytest.approx(start_one, abs=1e-6)


def test_without_ray_workers_answer_with_the_install_command(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(ParameterError) as err:
        api.render_video(api.build_scene(size="160x90"), tmp_path / "x.mp4", frames=2, workers=2)
    assert "pip install 'uwmr[cluster]'" in str(err.value) and "\n" not in str(err.value)
    assert not list(tmp_path.iterdir())


# ------------------------------------------------------------------------------------ with Ray
def test_three_workers_give_the_frames_of_one_process(ctx, runtime, tmp_path, video):
    scene = scene_for(video)
    one = api.render_video(scene, tmp_path / "one.mp4", frames=16, ctx=ctx)
    done = []
    split = api.render_video(scene, tmp_path / "split.mp4", frames=16, workers=3, chunk_frames=5,
                             progress=lambda d, n: done.append((d, n)))
    assert max_difference(one, split) <= 1
    assert done[-1] == (16, 16)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.mp4", "split.mp4"]


def test_equirect_stereo_export_with_audio_and_metadata(ctx, runtime, tmp_path, video):
    """Omni-directional stereo (a wide ipd and a pole fade, so the eyes differ by whole pixels) split
    over Ray gives the one process's frames."""
    from uwmr.video.spherical import read_spherical

    from .distributed_util import decoded
    scene = scene_for(video, "camera.projection=equirect", 'camera.stereo="top-bottom"',
                      "video.start=0.2", "camera.ipd=0.3", "camera.ods_fade=[30, 80]", size="128x128")
    one = api.render_video(scene, tmp_path / "one.mp4", frames=12, ctx=ctx)
    split = api.render_video(scene, tmp_path / "split.mp4", frames=12, workers=3, chunk_frames=4)
    assert max_difference(one, split) <= 1
    first = decoded(one)[0].astype(int)
    assert np.abs(first[:64] - first[64:]).max() > 40  # the eyes see the fish from their own sides
    assert read_spherical(split) == read_spherical(one)
    assert read_spherical(split)["v2"]["stereo_mode"] == "top-bottom"
    # The audio from video.start, once: as long as the video, as in the one-process render.
    assert abs(audio_seconds(split) - 1.2) <= 0.1
    assert abs(audio_seconds(split) - audio_seconds(one)) <= 0.03


def test_split_audio_from_video_start_is_the_one_process_audio_sample_by_sample(ctx, runtime, tmp_path):
    """A source whose sound changes all the time (a chirp) and video.start = 0.3 s: the split
    render's audio is the one-process render's, sample for sample (audio taken from 0, or shifted,
    would differ), and its video timestamps are the same too."""
    source = sun_video(tmp_path / "chirp.mp4", frames=12, sound="chirp")
    scene = scene_for(source, "video.start=0.3", size="64x36")
    one = api.render_video(scene, tmp_path / "one.mp4", frames=6, ctx=ctx)
    split = api.render_video(scene, tmp_path / "split.mp4", frames=6, workers=2, chunk_frames=3)
    a, b = audio_samples(one), audio_samples(split)
    assert a.shape == b.shape and a.shape[1] > 0.5 * 48000
    np.testing.assert_array_equal(a, b)
    assert frame_times(split) == frame_times(one)
    # The one-process audio is the source's from 0.3 s (AAC frames of 1024 samples, copied): its
    # first 2048 samples match the source's audio from there, and not from 0.
    src = audio_samples(source)
    off = round(0.3 * 48000)
    n = 2048
    ref, lag = src[0, off + 1024: off + 1024 + n], a[0, 1024: 1024 + n]
    assert np.abs(ref - lag).max() < 0.02
    assert np.abs(src[0, 1024: 1024 + n] - lag).max() > 0.1


def test_shipped_inputs_render_the_same(ctx, runtime, tmp_path, video):
    from uwmr.distributed.inputs import bundle, materialise
    scene = scene_for(video)
    shipped = bundle(scene)
    local = materialise(scene, shipped, tmp_path)
    assert local.video.path != scene.video.path
    assert open(local.video.path, "rb").read() == open(video, "rb").read()
    for a, b in zip(local.objects, scene.objects):
        assert open(a.model, "rb").read() == open(scene.resolve(b.model), "rb").read()
    one = api.render_video(scene, tmp_path / "one.mp4", frames=6, ctx=ctx)
    split = api.render_video(scene, tmp_path / "split.mp4", frames=6, workers=2, chunk_frames=3,
                             ship_inputs=True)
    assert max_difference(one, split) <= 1
    # The workers wrote theirs into the runtime's session folder, not beside the scene's files.
    assert list(Path(runtime).glob("session_*/uwmr-inputs-*"))


def test_a_worker_killed_mid_chunk_is_retried_and_the_render_is_identical(ctx, runtime, tmp_path, video):
    import psutil
    scene = scene_for(video)
    one = api.render_video(scene, tmp_path / "one.mp4", frames=16, ctx=ctx)
    result, killed = {}, []

    def run():
        try:
            result["out"] = api.render_video(scene, tmp_path / "split.mp4", frames=16, workers=2,
                                             chunk_frames=8)
        except BaseException as exc:  # reported by the assertion below
            result["error"] = exc

    thread = threading.Thread(target=run)
    thread.start()
    end = time.time() + 120
    while not killed and thread.is_alive() and time.time() < end:
        for p in psutil.process_iter(["cmdline"]):
            if p.info["cmdline"] and p.info["cmdline"][0].startswith("ray::render_chunk_task"):
                time.sleep(0.3)  # some frames into the chunk
                p.kill()
                killed.append(p.pid)
                break
        time.sleep(0.05)
    thread.join(180)
    assert killed, "no chunk task was seen running"
    assert "error" not in result, result.get("error")
    assert max_difference(one, result["out"]) <= 1


def test_a_user_error_in_a_chunk_ends_the_render_with_one_line(runtime, tmp_path, video):
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF this is not a model")
    # Added past build_scene (whose --model placement would refuse the file at once), so that the
    # chunks are the first to load it.
    scene = api.build_scene(video=str(video), size="160x90", fps=10)
    scene.objects = [ObjectParams(model=str(bad), position=[0.0, 0.0, -2.0])]
    out = tmp_path / "out.mp4"
    with pytest.raises(InputError) as err:
        api.render_video(scene, out, frames=12, workers=2, chunk_frames=3)
    text = str(err.value)
    assert "broken.glb" in text and "\n" not in text and "Traceback" not in text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.glb"]


def test_a_chunk_renders_on_the_egl_device_it_is_given(ctx, tmp_path, video):
    from uwmr.distributed.chunk import render_chunk
    from uwmr.errors import GLUnavailableError
    scene = scene_for(video)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 3)
    render_chunk(scene, times, 0, 3, tmp_path / "default.mp4")
    render_chunk(scene, times, 0, 3, tmp_path / "device0.mp4", device_index=0)
    assert max_difference(tmp_path / "default.mp4", tmp_path / "device0.mp4") == 0
    with pytest.raises(GLUnavailableError, match="EGL device 7") as err:
        render_chunk(scene, times, 0, 3, tmp_path / "device7.mp4", device_index=7)
    assert "\n" not in str(err.value)


def test_gpus_per_worker_beyond_the_runtime_is_one_line(runtime, tmp_path, video):
    with pytest.raises(ParameterError, match=r"--gpus-per-worker 1: the Ray runtime has 0 GPUs"):
        api.render_video(scene_for(video), tmp_path / "x.mp4", frames=3, workers=1, gpus_per_worker=1)
    assert not list(tmp_path.iterdir())
