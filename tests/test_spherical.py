"""Tests for uwmr.video.spherical: the ISO-BMFF box reader/writer and Google's 360° metadata."""

from __future__ import annotations

import json
import shutil
import struct
import subprocess
from pathlib import Path

import av
import numpy as np
import pytest

from uwmr.errors import InputError, ParameterError
from uwmr.video import VideoWriter, inject_spherical, read_spherical
from uwmr.video import writer as writer_module
from uwmr.video.spherical import SPHERICAL_UUID, Box, parse_boxes, read_boxes, walk

from .test_video import make_audio_video, write_audio_only

W, H, N = 64, 32, 10
MODES = ("mono", "top-bottom", "left-right")
SAMPLE_ENTRY = ("moov", "trak", "mdia", "minf", "stbl", "stsd", "avc1")


def make_video(path, faststart=False):
    """A 64x32 H.264 video of 10 frames with different content, moov at the end or (faststart) first."""
    options = {"movflags": "faststart"} if faststart else {}
    rng = np.random.default_rng(1)
    with av.open(str(path), "w", options=options) as container:
        stream = container.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = W, H, "yuv420p"
        for i in range(N):
            pixels = rng.integers(0, 256, (H, W, 3), np.uint8)
            pixels[:, : 6 * i] = 20 * i  # a growing band, so each frame differs
            frame = av.VideoFrame.from_ndarray(pixels, format="rgb24")
            frame.pts = i
            container.mux(stream.encode(frame))
        container.mux(stream.encode(None))
    return Path(path)


def decode(path) -> np.ndarray:
    with av.open(str(path)) as container:
        return np.stack([frame.to_ndarray(format="rgb24") for frame in container.decode(video=0)])


def expected(stereo: str, software: str = "uwmr") -> dict:
    return {
        "v1": {"Spherical": "true", "Stitched": "true", "StitchingSoftware": software,
               "ProjectionType": "equirectangular", "StereoMode": stereo},
        "v2": {"stereo_mode": stereo, "projection": "equirectangular", "metadata_source": software,
               "pose": (0, 0, 0), "bounds": (0, 0, 0, 0)},
    }


def tree(path) -> list[Box]:
    """Every box of a (small) file, mdat included, parsed from its bytes."""
    return parse_boxes(Path(path).read_bytes())


def paths(boxes, type_) -> list[tuple[str, ...]]:
    return [where for where, box in walk(boxes) if box.type == type_]


def check_sizes(raw: bytes) -> None:
    """Every box tiles its parent exactly: top-level sizes sum to the file, children to the payload."""
    boxes = parse_boxes(raw)
    assert sum(box.size for box in boxes) == len(raw)
    for where, box in walk(boxes):
        if box.children is None:
            continue
        assert box.size == box.header_size + len(box.data) + sum(child.size for child in box.children), where
        pos = box.offset + box.header_size + len(box.data)
        for child in box.children:  # contiguous, no gaps or overlaps
            assert child.offset == pos, (where, child.type)
            pos = child.end
        assert struct.unpack_from(">I", raw, box.offset)[0] in (box.size, 1)  # the size as stored


def chunk_offsets(boxes) -> list[int]:
    offsets = []
    for _, box in walk(boxes):
        if box.type in ("stco", "co64"):
            dtype = ">u4" if box.type == "stco" else ">u8"
            count = struct.unpack_from(">I", box.data, 4)[0]
            offsets += np.frombuffer(box.data, dtype, count, 8).tolist()
    return offsets


def mdat_payload(raw: bytes) -> bytes:
    (mdat,) = [box for box in parse_boxes(raw) if box.type == "mdat"]
    return mdat.data


# ----------------------------------------------------------------------------------- box parsing
def test_parse_largesize_and_size_zero():
    raw = struct.pack(">I4sQ", 1, b"free", 20) + b"abcd" + struct.pack(">I4s", 0, b"mdat") + b"xyz"
    free, mdat = parse_boxes(raw)
    assert (free.type, free.size, free.header_size, free.data) == ("free", 20, 16, b"abcd")
    assert (mdat.type, mdat.offset, mdat.size, mdat.data) == ("mdat", 20, 11, b"xyz")
    assert free.to_bytes() == struct.pack(">I4s", 12, b"free") + b"abcd"  # small sizes are written in 32 bits
    with pytest.raises(ValueError, match="has size 99"):
        parse_boxes(struct.pack(">I4s", 99, b"free"))


def test_parse_descends_into_stsd_and_sample_entries(tmp_path):
    boxes = tree(make_video(tmp_path / "v.mp4"))
    entry = next(box for where, box in walk(boxes) if where == SAMPLE_ENTRY)
    assert len(entry.data) == 78 and struct.unpack_from(">HH", entry.data, 24) == (W, H)
    assert "avcC" in [child.type for child in entry.children]
    stsd = next(box for _, box in walk(boxes) if box.type == "stsd")
    assert len(stsd.data) == 8 and struct.unpack_from(">I", stsd.data, 4)[0] == len(stsd.children) == 1


# ----------------------------------------------------------------------------------- injection
@pytest.mark.parametrize("faststart", [False, True], ids=["moov-at-end", "faststart"])
@pytest.mark.parametrize("stereo", MODES)
def test_inject_round_trips_and_keeps_the_video(tmp_path, stereo, faststart):
    path = make_video(tmp_path / "v.mp4", faststart)
    before_raw, before_frames = path.read_bytes(), decode(path)
    before = parse_boxes(before_raw)
    assert read_spherical(path) == {"v1": None, "v2": None}
    moov_first = [box.type for box in before].index("moov") < [box.type for box in before].index("mdat")
    assert moov_first == faststart

    assert inject_spherical(path, stereo) == path
    raw = path.read_bytes()
    assert read_spherical(path) == expected(stereo)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]  # the temporary file is gone

    boxes = parse_boxes(raw)
    # V1 at the end of the video trak, V2 at the end of the avc1 sample entry, nowhere else.
    assert paths(boxes, "uuid") == [("moov", "trak", "uuid")]
    trak = next(box for box in boxes[[b.type for b in boxes].index("moov")].children if box.type == "trak")
    assert trak.children[-1].type == "uuid" and trak.children[-1].data[:16] == SPHERICAL_UUID
    assert paths(boxes, "st3d") == [(*SAMPLE_ENTRY, "st3d")]
    assert paths(boxes, "sv3d") == [(*SAMPLE_ENTRY, "sv3d")]
    entry = next(box for where, box in walk(boxes) if where == SAMPLE_ENTRY)
    assert [child.type for child in entry.children][-2:] == ["st3d", "sv3d"]
    assert [box.type for box in entry.child("sv3d").children] == ["svhd", "proj"]
    assert [box.type for box in entry.child("sv3d").child("proj").children] == ["prhd", "equi"]
    assert entry.child("st3d").data == bytes([0, 0, 0, 0, MODES.index(stereo)])

    check_sizes(raw)
    assert mdat_payload(raw) == mdat_payload(before_raw)  # the samples are copied untouched
    added = len(raw) - len(before_raw)
    assert added > 0
    shift = added if faststart else 0  # samples move only when moov comes before them
    assert chunk_offsets(boxes) == [offset + shift for offset in chunk_offsets(before)]
    np.testing.assert_array_equal(decode(path), before_frames)


def test_inject_twice_replaces_the_boxes(tmp_path):
    path = make_video(tmp_path / "v.mp4", faststart=True)
    frames = decode(path)
    inject_spherical(path, "top-bottom")
    once = path.read_bytes()
    inject_spherical(path, "top-bottom")
    assert path.read_bytes() == once  # idempotent to the byte
    inject_spherical(path, "left-right", software="another tool")
    boxes = tree(path)
    assert [len(paths(boxes, type_)) for type_ in ("uuid", "st3d", "sv3d", "svhd")] == [1, 1, 1, 1]
    assert read_spherical(path) == expected("left-right", "another tool")
    check_sizes(path.read_bytes())
    np.testing.assert_array_equal(decode(path), frames)


def _co64(raw: bytes) -> bytes:
    """A faststart file rewritten with 64-bit chunk offsets (co64), as large files have."""
    boxes = parse_boxes(raw)
    stcos = [box for _, box in walk(boxes) if box.type == "stco"]
    grow = sum(4 * struct.unpack_from(">I", box.data, 4)[0] for box in stcos)  # moov grows, mdat moves
    for box in stcos:
        count = struct.unpack_from(">I", box.data, 4)[0]
        offsets = np.frombuffer(box.data, ">u4", count, 8).astype(np.int64) + grow
        box.type, box.data = "co64", box.data[:8] + offsets.astype(">u8").tobytes()
    return b"".join(box.to_bytes() for box in boxes)


def test_inject_shifts_64_bit_offsets(tmp_path):
    path = make_video(tmp_path / "v.mp4", faststart=True)
    frames = decode(path)
    path.write_bytes(_co64(path.read_bytes()))
    np.testing.assert_array_equal(decode(path), frames)  # the converted file itself is valid
    inject_spherical(path, "mono")
    assert paths(tree(path), "co64") and not paths(tree(path), "stco")
    np.testing.assert_array_equal(decode(path), frames)
    assert read_spherical(path) == expected("mono")


def test_inject_reads_largesize_and_size_zero_boxes(tmp_path):
    # FFmpeg leaves an 8-byte free box before mdat so the mdat header can become 64-bit in place.
    path = make_video(tmp_path / "v.mp4")
    raw = path.read_bytes()
    boxes = read_boxes(path)
    free, mdat = [box for box in boxes if box.type in ("free", "mdat")]
    assert free.end == mdat.offset and free.size == 8
    raw = raw[: free.offset] + struct.pack(">I4sQ", 1, b"mdat", mdat.size + 8) + raw[mdat.offset + 8 :]
    path.write_bytes(raw)
    frames = decode(path)
    inject_spherical(path, "top-bottom")
    assert [(box.type, box.header_size) for box in read_boxes(path) if box.type == "mdat"] == [("mdat", 16)]
    np.testing.assert_array_equal(decode(path), frames)

    fast = make_video(tmp_path / "fast.mp4", faststart=True)
    last = read_boxes(fast)[-1]
    assert last.type == "mdat"
    raw = bytearray(fast.read_bytes())
    raw[last.offset : last.offset + 4] = bytes(4)  # size 0: to the end of the file
    fast.write_bytes(raw)
    frames = decode(fast)
    inject_spherical(fast, "left-right")
    assert read_spherical(fast) == expected("left-right")
    np.testing.assert_array_equal(decode(fast), frames)


def test_inject_refuses_a_32_bit_offset_overflow(tmp_path):
    path = make_video(tmp_path / "v.mp4", faststart=True)
    boxes = parse_boxes(path.read_bytes())
    for _, box in walk(boxes):
        if box.type == "stco":
            count = struct.unpack_from(">I", box.data, 4)[0]
            box.data = box.data[:8] + np.full(count, 0xFFFFFFF0, ">u4").tobytes()
    raw = b"".join(box.to_bytes() for box in boxes)
    path.write_bytes(raw)
    with pytest.raises(InputError, match=r"v\.mp4: .*32-bit chunk offset \(stco\) past 4 GiB"):
        inject_spherical(path)
    assert path.read_bytes() == raw  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["v.mp4"]


@pytest.mark.parametrize(
    "name, content, message",
    [
        ("notes.mp4", b"hello, this is not a video\n", "is not an MP4 file"),
        ("picture.mp4", b"\x89PNG\r\n\x1a\n" + bytes(40), "is not an MP4 file"),
        ("empty.mp4", b"", r"is not an MP4 file \(no moov box\)"),
        ("cut.mp4", None, "is not an MP4 file"),
    ],
)
def test_not_an_mp4(tmp_path, name, content, message):
    path = tmp_path / name
    if content is None:  # a real MP4 cut off inside its moov
        raw = make_video(tmp_path / "whole.mp4").read_bytes()
        content = raw[: len(raw) - 100]
    path.write_bytes(content)
    for call in (inject_spherical, read_spherical):
        with pytest.raises(InputError, match=f"{name}: {message}"):
            call(path)
    assert path.read_bytes() == content


def test_audio_only_and_missing_files(tmp_path):
    path = write_audio_only(tmp_path / "audio_only.mp4")
    for call in (inject_spherical, read_spherical):
        with pytest.raises(InputError, match="audio_only.mp4: has no video track"):
            call(path)
    with pytest.raises(InputError, match="missing.mp4: cannot be read"):
        inject_spherical(tmp_path / "missing.mp4")


def test_bad_stereo_value(tmp_path):
    with pytest.raises(ParameterError, match="stereo 'side-by-side' must be one of 'mono', 'top-bottom'"):
        inject_spherical(make_video(tmp_path / "v.mp4"), "side-by-side")


# ----------------------------------------------------------------------------------- ffprobe
def _ffprobe_side_data(path) -> list[dict]:
    ffprobe = shutil.which("ffprobe")
    if ffprobe is None:
        pytest.skip("ffprobe is not installed (apt-get install ffmpeg)")
    result = subprocess.run([ffprobe, "-v", "error", "-show_streams", "-of", "json", str(path)],
                            capture_output=True, text=True, check=True, timeout=30)
    assert result.stderr == ""
    (stream,) = json.loads(result.stdout)["streams"]
    return stream.get("side_data_list", [])


@pytest.mark.parametrize("stereo, ffprobe_type", [("mono", "2D"), ("top-bottom", "top and bottom"),
                                                  ("left-right", "side by side")])
def test_ffprobe_reads_the_metadata(tmp_path, stereo, ffprobe_type):
    path = make_video(tmp_path / "v.mp4", faststart=True)
    inject_spherical(path, stereo)
    side_data = {item["side_data_type"]: item for item in _ffprobe_side_data(path)}
    assert side_data["Spherical Mapping"]["projection"] == "equirectangular"
    assert [side_data["Spherical Mapping"][k] for k in ("yaw", "pitch", "roll")] == [0, 0, 0]
    assert side_data["Stereo 3D"]["type"] == ffprobe_type


def test_ffprobe_reads_v1_alone(tmp_path):
    # FFmpeg reads either scheme; remove V2 to check that the V1 box is well formed on its own.
    path = make_video(tmp_path / "v.mp4")  # moov last, so removing bytes from it moves no samples
    inject_spherical(path, "top-bottom")
    boxes = tree(path)
    assert boxes[-1].type == "moov"
    entry = next(box for where, box in walk(boxes) if where == SAMPLE_ENTRY)
    entry.children = [box for box in entry.children if box.type not in ("st3d", "sv3d")]
    path.write_bytes(b"".join(box.to_bytes() for box in boxes))
    assert read_spherical(path)["v2"] is None
    side_data = {item["side_data_type"]: item for item in _ffprobe_side_data(path)}
    assert side_data["Spherical Mapping"]["projection"] == "equirectangular"
    assert side_data["Stereo 3D"]["type"] == "top and bottom"


# ----------------------------------------------------------------------------------- VideoWriter
def test_writer_marks_the_output(tmp_path):
    source = make_audio_video(tmp_path / "src.mov", seconds=1.0)
    out = tmp_path / "out.mp4"
    with VideoWriter(out, W, H, 10, audio_from=source, spherical="top-bottom") as writer:
        for i in range(N):
            writer.write(np.full((H, W, 3), 20 * i, np.uint8))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.mp4", "src.mov"]
    assert read_spherical(out) == expected("top-bottom")
    boxes = tree(out)
    assert [box.type for box in boxes].index("moov") < [box.type for box in boxes].index("mdat")  # faststart
    assert paths(boxes, "uuid") == [("moov", "trak", "uuid")] and len(paths(boxes, "sv3d")) == 1  # not on audio
    check_sizes(out.read_bytes())
    frames = decode(out)
    assert len(frames) == N and abs(int(frames[-1].mean()) - 180) <= 3
    with av.open(str(out)) as container:
        assert len(list(container.decode(audio=0))) > 0


def test_writer_without_spherical_adds_nothing(tmp_path):
    out = tmp_path / "flat.mp4"
    with VideoWriter(out, W, H, 10) as writer:
        writer.write(np.zeros((H, W, 3), np.uint8))
    assert read_spherical(out) == {"v1": None, "v2": None}


def test_writer_injection_failure_leaves_nothing(tmp_path, monkeypatch):
    def broken(path, stereo):
        assert Path(path).exists() and Path(path).name.endswith(".part.mp4")
        raise InputError(f"{path}: injection failed")

    monkeypatch.setattr(writer_module, "inject_spherical", broken)
    writer = VideoWriter(tmp_path / "out.mp4", W, H, 10, spherical="mono")
    writer.write(np.zeros((H, W, 3), np.uint8))
    with pytest.raises(InputError, match="injection failed"):
        writer.close()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("spherical", ["stereo", "", True])
def test_writer_rejects_bad_spherical(tmp_path, spherical):
    with pytest.raises(ParameterError, match="spherical .* must be None or one of 'mono', 'top-bottom', 'left-right'"):
        VideoWriter(tmp_path / "out.mp4", W, H, 10, spherical=spherical)
    assert list(tmp_path.iterdir()) == []
