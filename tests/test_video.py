"""Tests for uwmr.video: reading stills and videos by time, prefetching, and the atomic MP4 writer."""

from __future__ import annotations

import warnings
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest
from PIL import Image

from uwmr.errors import InputError, ParameterError
from uwmr.video import FramePrefetcher, VideoSource, VideoWriter

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
W, H, FPS = 64, 32, 10


def level(i: int) -> int:
    """The grey level that encodes frame index i."""
    return 10 + 20 * i


def index_of(frame: np.ndarray) -> int:
    """The frame index encoded in a decoded frame's grey level (tolerates compression error)."""
    return round((float(frame[..., :3].mean()) - 10) / 20)


def make_video(path, n=10, fps=FPS, w=W, h=H, codec="libx264", pix_fmt="yuv420p"):
    """Write a video whose frame i is solid grey level(i % 10)."""
    with av.open(str(path), "w") as container:
        video = container.add_stream(codec, rate=fps)
        video.width, video.height, video.pix_fmt = w, h, pix_fmt
        for i in range(n):
            frame = av.VideoFrame.from_ndarray(np.full((h, w, 3), level(i % 10), np.uint8), format="rgb24")
            frame = frame.reformat(format=pix_fmt)
            frame.pts = i
            container.mux(video.encode(frame))
        container.mux(video.encode(None))
    return Path(path)


def sine_frames(seconds, audio_format="fltp", rate=48000):
    """Stereo 440 Hz audio frames of 1024 samples, packed s16 or planar float."""
    for start in range(0, int(seconds * rate), 1024):
        wave = 0.3 * np.sin(2 * np.pi * 440 * (np.arange(1024) + start) / rate)
        samples = np.stack([wave, wave]).astype(np.float32)
        if audio_format == "s16":
            samples = (samples * 32767).astype(np.int16).T.reshape(1, -1)
        frame = av.AudioFrame.from_ndarray(samples, format=audio_format, layout="stereo")
        frame.sample_rate, frame.pts = rate, start
        yield frame


def write_audio_only(path):
    """A file with one short AAC track and no video."""
    with av.open(str(path), "w") as container:
        audio = container.add_stream("aac", rate=48000)
        audio.layout = "stereo"
        for frame in sine_frames(0.2):
            container.mux(audio.encode(frame))
        container.mux(audio.encode(None))
    return Path(path)


def make_audio_video(path, seconds=2.0, audio_codec="aac"):
    """A video (frame i of grey level(i % 10)) with an audio track, both `seconds` long."""
    with av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=FPS)
        video.width, video.height, video.pix_fmt = W, H, "yuv420p"
        audio = container.add_stream(audio_codec, rate=48000)  # every stream is added before muxing
        audio.layout = "stereo"
        for i in range(int(seconds * FPS)):
            frame = av.VideoFrame.from_ndarray(np.full((H, W, 3), level(i % 10), np.uint8), format="rgb24")
            frame.pts = i
            container.mux(video.encode(frame))
        for frame in sine_frames(seconds, "s16" if audio_codec == "pcm_s16le" else "fltp"):
            container.mux(audio.encode(frame))
        container.mux(video.encode(None))
        container.mux(audio.encode(None))
    return Path(path)


def write_image(path, codec, pixels, pix_fmt):
    """Write a still image with one of FFmpeg's image encoders (png, hdr, exr)."""
    with av.open(str(path), "w", format="image2") as container:
        stream = container.add_stream(codec, rate=1)
        stream.width, stream.height, stream.pix_fmt = pixels.shape[1], pixels.shape[0], pix_fmt
        container.mux(stream.encode(av.VideoFrame.from_ndarray(pixels, format=pix_fmt)))
        container.mux(stream.encode(None))
    return Path(path)


def halves(layout, w=W, h=H):
    """An RGB image whose first half (top or left) is red and second half blue."""
    image = np.zeros((h, w, 3), np.uint8)
    if layout == "top-bottom":
        image[: h // 2, :, 0] = 255
        image[h // 2 :, :, 2] = 255
    else:
        image[:, : w // 2, 0] = 255
        image[:, w // 2 :, 2] = 255
    return image


# --------------------------------------------------------------------------------------- stills
@pytest.mark.parametrize("suffix", [".jpg", ".png"])
def test_ldr_still_is_one_rgba8_frame(tmp_path, suffix):
    path = tmp_path / f"pano{suffix}"
    Image.fromarray(np.full((H, W, 3), (200, 100, 50), np.uint8)).save(path)
    with VideoSource(path) as source:
        assert (source.is_still, source.is_linear, source.has_audio) == (True, False, False)
        assert (source.width, source.height, source.frame_count, source.duration) == (W, H, 1, 0.0)
        frame = source.frame_at(0.0)
        assert frame.shape == (H, W, 4) and frame.dtype == np.uint8
        assert np.all(frame[..., 3] == 255)
        assert np.abs(frame[..., :3].astype(int) - (200, 100, 50)).max() <= 3
        assert source.frame_at(12.3) is frame


def test_16bit_png_is_scaled_not_clipped(tmp_path):
    grey = tmp_path / "grey16.png"
    Image.fromarray(np.full((H, W), 40000, np.uint16)).save(grey)
    rgb = write_image(tmp_path / "rgb16.png", "png", np.full((H, W, 3), (65535, 32896, 1999), np.uint16), "rgb48be")
    assert np.all(VideoSource(grey).frame_at(0)[0, 0] == (156, 156, 156, 255))  # 40000 * 255 / 65535 = 155.6
    assert np.all(VideoSource(rgb).frame_at(0)[0, 0] == (255, 128, 8, 255))  # 1999 / 257 = 7.8


def test_hdr_still_is_linear_float(tmp_path):
    pixels = np.empty((H, W, 3), np.float32)
    pixels[:] = (1024.0, 512.0, 256.0)  # exact in RGBE's shared exponent
    pixels[: H // 2] = (0.5, 0.25, 0.125)
    source = VideoSource(write_image(tmp_path / "sky.hdr", "hdr", pixels, "gbrpf32le"))
    frame = source.frame_at(0)
    assert (source.is_still, source.is_linear) == (True, True)
    assert frame.shape == (H, W, 4) and frame.dtype == np.float32
    np.testing.assert_array_equal(frame[..., :3], pixels)
    assert np.all(frame[..., 3] == 1.0)


def test_exr_keeps_values_above_one_and_replaces_non_finite(tmp_path):
    grey = np.linspace(0.0, 50.0, W * H, dtype=np.float32).reshape(H, W)
    frame = VideoSource(write_image(tmp_path / "grey.exr", "exr", grey, "grayf32le")).frame_at(0)
    np.testing.assert_allclose(frame[..., 1], grey, rtol=1e-6)

    pixels = np.full((H, W, 3), 2.0, np.float32)
    pixels[0, 0] = (np.inf, np.nan, 7.0)
    path = write_image(tmp_path / "bad.exr", "exr", pixels, "gbrpf32le")
    with pytest.warns(UserWarning, match="bad.exr: 2 NaN/Inf values replaced"):
        frame = VideoSource(path).frame_at(0)
    assert np.isfinite(frame).all()
    np.testing.assert_array_equal(frame[0, 0], (7.0, 0.0, 7.0, 1.0))


# --------------------------------------------------------------------------------------- layout
@pytest.mark.parametrize("layout", ["top-bottom", "left-right"])
def test_stereo_layout_selects_eye(tmp_path, layout):
    w, h = (W, 2 * H) if layout == "top-bottom" else (4 * H, H)
    path = tmp_path / "stereo.png"
    Image.fromarray(halves(layout, w, h)).save(path)
    left = VideoSource(path, layout=layout, eye="left").frame_at(0)
    right = VideoSource(path, layout=layout, eye="right").frame_at(0)
    assert left.shape == right.shape == (H, W, 4)
    assert np.all(left[..., :3] == (255, 0, 0)) and np.all(right[..., :3] == (0, 0, 255))


def test_stereo_video_layout(tmp_path):
    path = make_video(tmp_path / "tb.mp4", n=2, w=W, h=2 * H)
    with VideoSource(path, layout="top-bottom", eye="right") as source:
        assert (source.width, source.height) == (W, H)
        assert source.frame_at(0).flags.c_contiguous


@pytest.mark.parametrize("kwargs, name", [({"layout": "side"}, "video.layout"), ({"eye": "both"}, "video.eye")])
def test_bad_layout_or_eye(tmp_path, kwargs, name):
    path = tmp_path / "pano.png"
    Image.fromarray(halves("top-bottom")).save(path)
    with pytest.raises(InputError, match=name):
        VideoSource(path, **kwargs)


def test_an_eye_not_2_to_1_is_the_whole_sphere_unless_under_64_px_high(tmp_path):
    """Issue 24: an eye of any W x H is the whole sphere (96x64 plays); one that is not 2:1 and
    under 64 px high is one line naming the file, its eye and why."""
    with VideoSource(make_video(tmp_path / "flat.mp4", n=2, w=96, h=64)) as source:
        assert (source.width, source.height) == (96, 64)
    path = make_video(tmp_path / "low.mp4", n=2, w=96, h=62)
    with pytest.raises(InputError) as info:
        VideoSource(path)
    assert str(info.value) == (
        f"{path}: each eye is 96x62 (layout 'mono': as given), under 64 pixels high: too small to map "
        "onto the sphere; expected an eye at least 64 px high (or 2:1)"
    )
    with VideoSource(path, require_equirect=False) as source:
        assert (source.width, source.height) == (96, 62)


# --------------------------------------------------------------------------------------- timing
@pytest.fixture
def video(tmp_path):
    return make_video(tmp_path / "count.mp4", n=10)


def test_video_properties(video):
    with VideoSource(video) as source:
        assert (source.width, source.height, source.frame_count) == (W, H, 10)
        assert source.fps == pytest.approx(FPS) and source.duration == pytest.approx(1.0)
        assert (source.is_still, source.is_linear, source.has_audio) == (False, False, False)
        frame = source.frame_at(0)
        assert frame.shape == (H, W, 4) and frame.dtype == np.uint8 and np.all(frame[..., 3] == 255)


@pytest.mark.parametrize(
    "loop, times, expected",
    [
        (True, [0.0, 0.05, 0.0999999, 0.1, 0.3, 0.95, 1.0, 1.25, 2.7, -0.1], [0, 0, 1, 1, 3, 9, 0, 2, 7, 9]),
        (False, [0.0, 0.55, 0.95, 1.0, 5.0, 0.2, -1.0], [0, 5, 9, 9, 9, 2, 0]),
    ],
)
def test_frame_at_picks_last_frame_at_or_before_t(video, loop, times, expected):
    with VideoSource(video, loop=loop) as source:
        assert [index_of(source.frame_at(t)) for t in times] == expected


def test_sequential_access_does_not_seek(tmp_path):
    path = make_video(tmp_path / "long.mp4", n=40)
    with VideoSource(path) as source:
        assert [index_of(source.frame_at(i / FPS)) for i in range(35)] == [i % 10 for i in range(35)]
        assert source.seek_count == 0
        assert index_of(source.frame_at(0.2)) == 2  # backwards
        assert source.seek_count == 1
        assert index_of(source.frame_at(3.5)) == 5  # frame 35, more than 2 s ahead
        assert source.seek_count == 2


def test_prefetcher_matches_frame_at(video):
    times = [i / 20 for i in range(25)]
    with VideoSource(video) as source:
        expected = [source.frame_at(t).copy() for t in times]
    with VideoSource(video) as source, FramePrefetcher(source, times, depth=2) as prefetcher:
        got = list(prefetcher)
    assert [t for t, _ in got] == times
    for (_, frame), want in zip(got, expected):
        np.testing.assert_array_equal(frame, want)


class _FailingSource:
    def frame_at(self, t):
        if t >= 2:
            raise InputError("boom.mp4: decoding failed")
        return np.zeros((1, 2, 4), np.uint8)


def test_prefetcher_reraises_and_stops_early():
    with pytest.raises(InputError, match="boom.mp4"):
        for t, _ in FramePrefetcher(_FailingSource(), [0, 1, 2, 3]):
            assert t < 2
    prefetcher = FramePrefetcher(_FailingSource(), [0.0, 0.5, 1.0, 1.5] * 100, depth=2)
    for _ in prefetcher:
        break
    assert not prefetcher._thread.is_alive()


# --------------------------------------------------------------------------------------- errors
def _cut(src: Path, dst: Path, length: int) -> Path:
    dst.write_bytes(src.read_bytes()[:length])
    return dst


@pytest.mark.parametrize(
    "name, make, message",
    [
        ("missing.mp4", lambda p: p, "no such file"),
        ("folder.mp4", lambda p: p.mkdir() or p, "is a folder"),
        ("empty.mp4", lambda p: p.touch() or p, "empty"),
        ("notes.txt", lambda p: p.write_text("hello") and p, "unsupported file type '.txt', expected one of .avi"),
        ("noise.mp4", lambda p: p.write_bytes(np.random.default_rng(1).bytes(5000)) and p, "cannot be read as a video"),
        ("noise.jpg", lambda p: p.write_bytes(b"\xff\xd8 not a jpeg") and p, "cannot be read as an image"),
        ("noise.hdr", lambda p: p.write_bytes(b"#?RADIANCE\nnonsense\n") and p, "cannot be read as an HDR image"),
    ],
)
def test_bad_files(tmp_path, name, make, message):
    path = make(tmp_path / name)
    with pytest.raises(InputError, match=message) as info:
        VideoSource(path)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


def test_truncated_video(tmp_path, video):
    cut = _cut(video, tmp_path / "cut.mp4", int(video.stat().st_size * 0.3))
    with pytest.raises(InputError, match="cut.mp4: cannot be read as a video"):
        VideoSource(cut)
    # A Matroska file cut where its first frame would begin has a valid header and no frames.
    mkv = make_video(tmp_path / "full.mkv", n=10)
    with av.open(str(mkv)) as container:
        first_packet = next(container.demux(video=0)).pos
    with pytest.raises(InputError, match="header.mkv: no video frame could be decoded"):
        VideoSource(_cut(mkv, tmp_path / "header.mkv", first_packet))


def test_no_video_stream(tmp_path):
    path = write_audio_only(tmp_path / "audio_only.mp4")
    with pytest.raises(InputError, match="audio_only.mp4: has no video stream"):
        VideoSource(path)


def test_corrupt_frame_is_replaced_by_previous(tmp_path):
    path = make_video(tmp_path / "mjpeg.mkv", codec="mjpeg", pix_fmt="yuvj420p")
    with av.open(str(path)) as container:
        pos, size = [(p.pos, p.size) for p in container.demux(video=0) if p.size][4]
    data = bytearray(path.read_bytes())
    data[pos + 40 : pos + size - 20] = b"\x55" * (size - 60)  # keep the JPEG header, break its entropy data
    path.write_bytes(bytes(data))
    source = VideoSource(path)
    assert [index_of(source.frame_at(i / FPS)) for i in range(10)] == [0, 1, 2, 3, 3, 5, 6, 7, 8, 9]
    with pytest.warns(UserWarning, match="1 corrupt frames replaced by the previous frame"):
        source.close()


# --------------------------------------------------------------------------------------- writer
def _colour(i: int) -> tuple[int, int, int]:
    return (20 * i + 10, 200 - 15 * i, 128)


def test_writer_round_trip(tmp_path):
    out = tmp_path / "out.mp4"
    with VideoWriter(out, W, H, FPS) as writer:
        for i in range(10):
            frame = np.empty((H, W, 4), np.uint8)
            frame[..., :3], frame[..., 3] = _colour(i), 255
            writer.write(frame)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4"]
    with av.open(str(out)) as container:
        stream = container.streams.video[0]
        assert (stream.codec_context.name, stream.format.name) == ("h264", "yuv420p")
        assert stream.average_rate == FPS
    with VideoSource(out, require_equirect=False) as source:
        assert source.frame_count == 10 and source.fps == pytest.approx(FPS)
        for i in range(10):
            got = source.frame_at(i / FPS)[H // 2, W // 2, :3].astype(int)
            assert np.abs(got - _colour(i)).max() <= 4, (i, got)


def test_writer_keeps_ntsc_rate_exact(tmp_path):
    writer = VideoWriter(tmp_path / "ntsc.mp4", W, H, 29.97)
    writer.write(np.zeros((H, W, 3), np.uint8))
    writer.close()
    assert writer.rate == Fraction(2997, 100)
    assert VideoWriter(tmp_path / "x.mp4", W, H, 30000 / 1001).rate == Fraction(30000, 1001)


def test_writer_abort_and_exceptions_leave_nothing(tmp_path):
    writer = VideoWriter(tmp_path / "aborted.mp4", W, H, FPS)
    writer.write(np.zeros((H, W, 4), np.uint8))
    writer.abort()
    for error in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(error):
            with VideoWriter(tmp_path / "raised.mp4", W, H, FPS) as writer:
                writer.write(np.zeros((H, W, 4), np.uint8))
                raise error("stop")
    assert list(tmp_path.iterdir()) == []


def test_writer_reraises_encoder_errors(tmp_path, monkeypatch):
    writer = VideoWriter(tmp_path / "fails.mp4", W, H, FPS)

    def broken(frame):
        raise OSError("disk full")

    monkeypatch.setattr(writer, "_encode", broken)
    writer.write(np.zeros((H, W, 4), np.uint8))
    with pytest.raises(OSError, match="disk full"):
        writer.close()
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_bad_frames(tmp_path):
    with VideoWriter(tmp_path / "x.mp4", W, H, FPS) as writer:
        with pytest.raises(ValueError, match=r"\(32, 64, 4\) uint8"):
            writer.write(np.zeros((H, W, 4), np.float32))
        writer.write(np.zeros((H, W, 4), np.uint8))


@pytest.mark.parametrize(
    "args, message",
    [((63, 32, 10), "width 63 must be a positive even"), ((64, 0, 10), "height 0"), ((64, 32, 0), "frame rate 0")],
)
def test_writer_rejects_bad_arguments(tmp_path, args, message):
    with pytest.raises(InputError, match=message):
        VideoWriter(tmp_path / "odd.mp4", *args)
    assert list(tmp_path.iterdir()) == []


def test_writer_rejects_missing_folder(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        VideoWriter(tmp_path / "nope" / "out.mp4", W, H, FPS)
    with pytest.raises(InputError, match="not available"):
        VideoWriter(tmp_path / "out.mp4", W, H, FPS, codec="no_such_encoder")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("audio_codec, out_codec", [("aac", "aac"), ("pcm_s16le", "aac")])
def test_writer_adds_audio_cut_at_video_end(tmp_path, audio_codec, out_codec):
    source = make_audio_video(tmp_path / f"src_{audio_codec}.mov", seconds=2.0, audio_codec=audio_codec)
    out = tmp_path / "with_audio.mp4"
    with VideoWriter(out, W, H, FPS, audio_from=source) as writer:
        for i in range(FPS):  # 1 s
            writer.write(np.full((H, W, 4), level(i), np.uint8))
    with av.open(str(out)) as container:
        (video,), (audio,) = container.streams.video, container.streams.audio
        assert audio.codec_context.name == out_codec
        video_s = float(video.duration * video.time_base)
        audio_s = float(audio.duration * audio.time_base)
    assert video_s == pytest.approx(1.0)
    assert abs(audio_s - video_s) <= 1 / FPS
    with VideoSource(out) as written:
        assert written.has_audio


def burst_video(path, codec, seconds=1.5, burst=(0.6, 0.7), rate=48000):
    """A video whose mono audio (``codec``) is silent but for a 440 Hz burst over ``burst`` s."""
    with av.open(str(path), "w") as container:
        v = container.add_stream("libx264", rate=FPS)
        v.width, v.height, v.pix_fmt = W, H, "yuv420p"
        a = container.add_stream(codec, rate=rate)
        a.layout = "mono"
        for i in range(int(seconds * FPS)):
            container.mux(v.encode(av.VideoFrame.from_ndarray(np.full((H, W, 3), 60, np.uint8), format="rgb24")))
        t = np.arange(int(seconds * rate)) / rate
        tone = np.where((t >= burst[0]) & (t < burst[1]), 0.5 * np.sin(2 * np.pi * 440 * t), 0.0)
        n = a.codec_context.frame_size or 960
        for k in range(0, len(t), n):
            chunk = np.zeros(n, np.float32)
            chunk[: len(t) - k] = tone[k:k + n][:n]
            frame = av.AudioFrame.from_ndarray(chunk[None], format="flt", layout="mono")
            frame.sample_rate, frame.pts = rate, k
            container.mux(a.encode(frame))
        container.mux(a.encode(None))
        container.mux(v.encode(None))
    return path


def first_sound(path):
    """(codec, seconds from the start of the output's audio to its first sample above 0.05)."""
    with av.open(str(path)) as container:
        codec = container.streams.audio[0].codec_context.name
        samples = np.concatenate([f.to_ndarray().reshape(-1) for f in container.decode(audio=0)])
        rate = container.streams.audio[0].rate
    return codec, int(np.argmax(np.abs(samples) > 0.05)) / rate


@pytest.mark.parametrize("start", [0.0, 0.2])
@pytest.mark.parametrize("audio_codec", ["libopus", "flac", "aac"])
def test_writer_transcodes_audio_that_mp4_players_cannot_play_in_sync(tmp_path, audio_codec, start):
    # Opus and FLAC fit in an MP4 but many players and headset apps play only AAC (or MP3) there.
    source = burst_video(tmp_path / f"src_{audio_codec}.mkv", audio_codec)
    out = tmp_path / "out.mp4"
    with VideoWriter(out, W, H, FPS, audio_from=source, audio_start=start) as writer:
        for _ in range(FPS):  # 1 s
            writer.write(np.zeros((H, W, 4), np.uint8))
    codec, onset = first_sound(out)
    assert codec == "aac"
    assert onset == pytest.approx(0.6 - start, abs=0.003)  # in sync to a few ms (the burst at 0.6 s)


def test_writer_without_source_audio(tmp_path, video):
    with VideoWriter(tmp_path / "silent.mp4", W, H, FPS, audio_from=video) as writer:
        writer.write(np.zeros((H, W, 4), np.uint8))
    with VideoSource(tmp_path / "silent.mp4") as written:
        assert not written.has_audio
    with pytest.raises(InputError, match="missing.mp4: cannot be read for its audio"):
        VideoWriter(tmp_path / "out.mp4", W, H, FPS, audio_from=tmp_path / "missing.mp4")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["count.mp4", "silent.mp4"]


# --------------------------------------------------------------------------------------- real data
def _shared(name: str) -> Path:
    path = DATA / name
    if not path.exists():
        pytest.skip(f"shared data {path} is absent")
    return path


def test_real_hdri():
    with VideoSource(_shared("hdri/quarry_01_1k.hdr")) as source:
        frame = source.frame_at(0)
    assert frame.shape == (512, 1024, 4) and frame.dtype == np.float32
    luminance = 0.3 * frame[..., 0] + 0.59 * frame[..., 1] + 0.11 * frame[..., 2]
    assert luminance.max() > 1e4


def test_real_stereo_panorama():
    with VideoSource(_shared("panoramas/coral.jpg"), layout="top-bottom") as source:
        assert (source.height, source.width) == (1024, 2048)
        assert source.frame_at(0).shape == (1024, 2048, 4)


def test_real_webm():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a clean file must not report corrupt frames
        with VideoSource(_shared("panoramas/bled_lake_360.webm")) as source:
            with av.open(str(source.path)) as container:
                assert container.streams.video[0].codec_context.name == "vp9"
            assert source.has_audio and source.fps == pytest.approx(29.88, abs=0.01)
            frame = source.frame_at(1.0)
            assert frame.shape == (source.height, source.width, 4) and source.width == 2 * source.height


# --------------------------------------------------------------------------------------- audio_start
def make_switching_tone(path, audio_codec, seconds=2.0, switch=1.0, rate=48000):
    """A `seconds` long video whose stereo audio is 440 Hz until `switch` seconds, then 880 Hz."""
    with av.open(str(path), "w") as container:
        video = container.add_stream("libx264", rate=FPS)
        video.width, video.height, video.pix_fmt = W, H, "yuv420p"
        audio = container.add_stream(audio_codec, rate=rate)
        audio.layout = "stereo"
        for i in range(int(seconds * FPS)):
            frame = av.VideoFrame.from_ndarray(np.zeros((H, W, 3), np.uint8), format="rgb24")
            frame.pts = i
            container.mux(video.encode(frame))
        for start in range(0, int(seconds * rate), 1024):
            n = np.arange(1024) + start
            wave = 0.3 * np.sin(2 * np.pi * np.where(n < switch * rate, 440, 880) * n / rate)
            samples = np.stack([wave, wave]).astype(np.float32)
            if audio_codec == "pcm_s16le":
                samples = (samples * 32767).astype(np.int16).T.reshape(1, -1)
            frame = av.AudioFrame.from_ndarray(samples, format="s16" if audio_codec == "pcm_s16le" else "fltp",
                                               layout="stereo")
            frame.sample_rate, frame.pts = rate, start
            container.mux(audio.encode(frame))
        container.mux(video.encode(None))
        container.mux(audio.encode(None))
    return Path(path)


def first_880hz(samples: np.ndarray, rate=48000) -> float | None:
    """Seconds at which the tone first switches to 880 Hz: zero crossings come twice as often."""
    crossings = np.flatnonzero(np.diff(np.signbit(samples).astype(np.int8)))
    fast = np.flatnonzero(np.diff(crossings) < 41)  # half periods: 54.5 samples at 440 Hz, 27.3 at 880
    return crossings[fast[0]] / rate if len(fast) else None


@pytest.mark.parametrize("audio_codec", ["aac", "pcm_s16le"], ids=["copy", "transcode"])
@pytest.mark.parametrize("audio_start", [0.0, 0.37, 1.7])
def test_writer_audio_start(tmp_path, audio_codec, audio_start):
    source = make_switching_tone(tmp_path / f"src_{audio_codec}.mov", audio_codec)  # 2 s, 880 Hz from 1 s
    out = tmp_path / "out.mp4"
    with VideoWriter(out, W, H, FPS, audio_from=source, audio_start=audio_start) as writer:
        for i in range(FPS):  # 1 s
            writer.write(np.zeros((H, W, 3), np.uint8))
    with av.open(str(out)) as container:
        audio = container.streams.audio[0]
        audio_s = float(audio.duration * audio.time_base)
        first = next(p for p in container.demux(audio) if p.pts is not None)
        first_s = float(first.pts * first.time_base)
    with av.open(str(out)) as container:
        left = np.concatenate([frame.to_ndarray()[0] for frame in container.decode(audio=0)])
    assert abs(audio_s - min(2.0 - audio_start, 1.0)) <= 1 / FPS
    assert abs(first_s) <= 1 / FPS  # AAC priming (1024 samples) is negative, trimmed by the edit list
    # In sync to the sample (plus the zero-crossing detector's resolution): source time 1.0 s
    # plays at 1.0 - audio_start.
    switch = first_880hz(left)
    if audio_start < 1.0:
        assert switch == pytest.approx(1.0 - audio_start, abs=0.002)
    else:
        assert switch is not None and switch < 0.002  # all 880 Hz


@pytest.mark.parametrize("audio_start", [-1.0, float("nan"), "1"])
def test_writer_rejects_bad_audio_start(tmp_path, audio_start):
    with pytest.raises(ParameterError, match="audio_start .* must be a number of seconds >= 0"):
        VideoWriter(tmp_path / "out.mp4", W, H, FPS, audio_start=audio_start)
    assert list(tmp_path.iterdir()) == []


def test_writer_audio_start_past_the_audio_gives_no_audio_track(tmp_path):
    source = make_audio_video(tmp_path / "src.mov", seconds=1.0)
    with VideoWriter(tmp_path / "out.mp4", W, H, FPS, audio_from=source, audio_start=5.0) as writer:
        writer.write(np.zeros((H, W, 3), np.uint8))
    with VideoSource(tmp_path / "out.mp4") as written:
        assert not written.has_audio
