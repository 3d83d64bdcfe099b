"""HEVC exports, 10 bits, the limits players decode, and the GPU encoder/decoder with their
software fallback (issue 20, items 1-3). Encodes are tiny (64x32 to 96x48, a few frames); the
8192x4096 cases are checked without encoding. On a machine without an NVIDIA GPU (these tests'
home) the fallback lines are checked; on one with a GPU those tests skip."""

from __future__ import annotations

import json
import shutil
import subprocess

import av
import numpy as np
import pytest

from uwmr import api
from uwmr.errors import InputError, ParameterError
from uwmr.video import VideoWriter
from uwmr.video.codecs import (
    choose_decoder,
    choose_encoding,
    cuda_decode_unavailable,
    encoder_options,
    h264_limit,
    nvenc_unavailable,
    pick_codec,
)
from uwmr.video.spherical import read_spherical

from .distributed_util import max_difference, sun_video
from .test_cli import run_cli

NO_NVENC = nvenc_unavailable("h264_nvenc") is not None and nvenc_unavailable("hevc_nvenc") is not None
NO_CUDA = cuda_decode_unavailable() is not None
needs_no_gpu = pytest.mark.skipif(not (NO_NVENC and NO_CUDA), reason="a GPU is present: no fallback to check")


def probe(path) -> dict:
    ffprobe = shutil.which("ffprobe")
    if ffprobe is None:
        pytest.skip("ffprobe is not installed (apt-get install ffmpeg)")
    out = subprocess.run([ffprobe, "-v", "error", "-show_streams", "-select_streams", "v", "-of", "json",
                          str(path)], capture_output=True, text=True, check=True, timeout=30)
    (stream,) = json.loads(out.stdout)["streams"]
    return stream


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return sun_video(tmp_path_factory.mktemp("video") / "sun.mp4", w=96, h=48, frames=8)


def scene_for(video, *overrides, size="64x32"):
    return api.build_scene(video=str(video), size=size, fps=10,
                           overrides=["output.quality=fast", "camera.projection=equirect", *overrides])


# -- item 1: HEVC -----------------------------------------------------------------------------------
@pytest.mark.parametrize("stereo, size, ffprobe_type", [("mono", "64x32", "2D"),
                                                        ("top-bottom", "64x64", "top and bottom")])
def test_hevc_equirect_export_is_hvc1_with_its_360_metadata(ctx, tmp_path, video, stereo, size, ffprobe_type):
    scene = scene_for(video, "output.codec=hevc", f'camera.stereo="{stereo}"', size=size)
    out = api.render_video(scene, tmp_path / "h.mp4", frames=4, ctx=ctx)
    s = probe(out)
    assert (s["codec_name"], s["codec_tag_string"], s["pix_fmt"]) == ("hevc", "hvc1", "yuv420p")
    side = {item["side_data_type"]: item for item in s.get("side_data_list", [])}
    assert side["Spherical Mapping"]["projection"] == "equirectangular"
    assert side["Stereo 3D"]["type"] == ffprobe_type
    meta = read_spherical(out)  # both schemes: the V1 uuid box and the V2 sv3d/st3d boxes
    assert meta["v1"]["StereoMode"] == stereo and meta["v2"]["stereo_mode"] == stereo
    assert int(s["nb_frames"]) == 4 and (s["width"], s["height"]) == tuple(map(int, size.split("x")))


def test_hevc_10_bit_export_decodes_as_10_bit(ctx, tmp_path, video):
    scene = scene_for(video, "output.bit_depth=10")  # codec auto: 10 bits are HEVC
    assert api.encoding_for(scene).codec == "hevc"
    out = api.render_video(scene, tmp_path / "h10.mp4", frames=2, ctx=ctx)
    s = probe(out)
    assert (s["codec_name"], s["pix_fmt"], s["profile"]) == ("hevc", "yuv420p10le", "Main 10")
    with av.open(str(out)) as c:
        frame = next(c.decode(video=0))
        assert frame.format.name == "yuv420p10le"
        y = frame.to_ndarray()[:32]
    assert y.dtype == np.uint16 and y.max() > 255  # 10-bit codes, not 8-bit ones


def test_10_bit_writer_keeps_more_than_8_bits_of_a_16_bit_frame(tmp_path):
    """A grey ramp of 4 x 256 levels in 16 bits: lossless 10-bit HEVC returns 4 distinct codes per
    8-bit step, an 8-bit output 1."""
    w, h = 256, 32
    ramp = np.repeat(np.linspace(16384, 16384 + 255 * 64, w).astype(np.uint16)[None, :], h, 0)
    rgb = np.repeat(ramp[..., None], 3, -1)
    lum = {}
    for depth in (8, 10):
        opts = encoder_options("hevc", "libx265", 0, "ultrafast")
        with VideoWriter(tmp_path / f"r{depth}.mp4", w, h, 10, codec="libx265", options=opts,
                         bit_depth=depth) as writer:
            writer.write(rgb)
        with av.open(str(tmp_path / f"r{depth}.mp4")) as c:
            lum[depth] = next(c.decode(video=0)).to_ndarray()[: h // 2].astype(int)  # the Y plane
    assert len(np.unique(lum[10][4])) > 3 * len(np.unique(lum[8][4]))


def test_crf_and_preset_map_to_x265_and_nvenc():
    assert encoder_options("h264", "libx264", 18, "fast") == {"crf": "18", "preset": "fast"}
    x265 = encoder_options("hevc", "libx265", 18, "fast")
    assert x265["crf"] == "23" and x265["preset"] == "fast" and "lossless" not in x265["x265-params"]
    assert "lossless=1" in encoder_options("hevc", "libx265", 0, "fast")["x265-params"]
    assert encoder_options("hevc", "libx265", 50, "fast")["crf"] == "51"
    assert encoder_options("hevc", "hevc_nvenc", 20, "veryslow") == {"preset": "p7", "rc": "vbr", "cq": "20",
                                                                   "b": "0"}
    assert encoder_options("h264", "h264_nvenc", 0, "fast")["tune"] == "lossless"


def test_hevc_chunks_join_without_reencoding(ctx, tmp_path, video):
    from uwmr.distributed.chunk import render_chunk
    from uwmr.distributed.join import join_chunks
    scene = scene_for(video, "output.codec=hevc", "output.crf=0")
    one = api.render_video(scene, tmp_path / "one.mp4", frames=6, ctx=ctx)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 6)
    parts = [tmp_path / "c0.mp4", tmp_path / "c1.mp4"]
    render_chunk(scene, times, 0, 2, parts[0])
    render_chunk(scene, times, 2, 6, parts[1])
    joined = join_chunks(parts, tmp_path / "joined.mp4", scene.output.fps, spherical="mono")
    assert max_difference(one, joined) <= 1
    s = probe(joined)
    assert (s["codec_name"], s["codec_tag_string"], int(s["nb_frames"])) == ("hevc", "hvc1", 6)
    assert read_spherical(joined)["v2"]["stereo_mode"] == "mono"
    # Remuxed, not re-encoded: the joined packets are the chunks' packets.
    def packets(path):
        with av.open(str(path)) as c:
            return [bytes(p) for p in c.demux(video=0) if p.size]
    assert packets(joined) == packets(parts[0]) + packets(parts[1])


# -- item 2: the limits ------------------------------------------------------------------------------
def test_auto_is_h264_up_to_4096_wide_and_hevc_above():
    assert pick_codec("auto", 4096, 2048, 30) == "h264"
    assert pick_codec("auto", 4100, 2050, 30) == "hevc"
    assert pick_codec("auto", 8192, 4096, 30) == "hevc"
    assert pick_codec("auto", 4096, 4096, 30) == "hevc"   # 65 536 macroblocks: over level 5.2
    assert pick_codec("auto", 1280, 720, 30, bit_depth=10) == "hevc"
    scene = api.build_scene(size="8192x4096", overrides=["camera.projection=equirect"])
    assert api.encoding_for(scene).codec == "hevc"
    assert h264_limit(4096, 2304, 30) is None and h264_limit(4096, 2320, 30)
    assert h264_limit(4096, 2160, 60) is None and h264_limit(4096, 2160, 61)  # 2 073 600 MB/s


def test_h264_at_8192x4096_is_one_line_naming_the_limit_and_the_fix(tmp_path):
    code, out, err = run_cli("render", "--size", "8192x4096", "--set", "output.codec=h264", "--frames", "1",
                             "-o", str(tmp_path / "big.mp4"))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert "output.codec" in lines[0] and "level 5.2" in lines[0] and "36864" in lines[0]
    assert "--set output.codec=hevc" in lines[0]
    assert not list(tmp_path.iterdir())
    with pytest.raises(ParameterError, match="macroblocks a second"):
        choose_encoding("h264", "software", 3840, 2160, 120.0)


def test_sizes_beyond_the_encoders_are_one_line(tmp_path):
    with pytest.raises(ParameterError, match="HEVC level 6.2"):
        choose_encoding("hevc", "software", 8192, 8192, 30)
    with pytest.raises(ParameterError, match="output.bit_depth.*--set output.codec=hevc"):
        choose_encoding("h264", "software", 640, 320, 30, bit_depth=10)
    # An encoder that refuses what it is given, when it is opened (before any frame).
    with pytest.raises(InputError, match="libx265 encoder refuses 64x32") as err:
        VideoWriter(tmp_path / "x.mp4", 64, 32, 10, codec="libx265", options={"preset": "no-such-preset"})
    assert "\n" not in str(err.value)
    assert not list(tmp_path.iterdir())
    code, _, err_text = run_cli("still", "--size", "161x90", "-o", str(tmp_path / "odd.png"))
    assert code == 2 and len(err_text.strip().splitlines()) == 1 and "must be even" in err_text


# -- item 3: GPU where present -----------------------------------------------------------------------
@needs_no_gpu
def test_auto_falls_back_to_software_and_says_why(tmp_path, video):
    e = choose_encoding("hevc", "auto", 64, 32, 10)
    assert e.encoder == "libx265" and not e.hardware and "no working NVENC" in e.describe()
    assert choose_decoder("auto") == ("software", choose_decoder("auto")[1])
    assert "no CUDA decoding" in choose_decoder("auto")[1]
    code, out, err = run_cli("render", "--video", str(video), "--size", "64x36", "--frames", "2",
                             "-o", str(tmp_path / "a.mp4"))
    assert code == 0, err
    note = next(line for line in err.splitlines() if "encode:" in line)
    assert "libx264 (software): no working NVENC" in note and "decode: software: no CUDA decoding" in note


@needs_no_gpu
@pytest.mark.parametrize("flag, key", [("output.encoder=nvenc", "output.encoder"),
                                       ("video.decode=cuda", "video.decode")])
def test_a_forced_gpu_that_is_not_there_is_one_line(tmp_path, video, flag, key):
    code, _, err = run_cli("render", "--video", str(video), "--size", "64x36", "--frames", "2",
                           "--set", flag, "-o", str(tmp_path / "g.mp4"))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert key in lines[0] and "not available" in lines[0] and "=software" in lines[0]
    assert not list(tmp_path.iterdir())


def test_hevc_of_one_or_two_frames_is_written():
    """FFmpeg's libx265 wrapper leaves some short streams' dts uninitialised (about one in three
    here), which the MP4 muxer refuses: the writer mends them, so each of these files decodes."""
    import tempfile
    from pathlib import Path
    with tempfile.TemporaryDirectory() as folder:
        for k in range(12):
            path = Path(folder) / f"s{k}.mp4"
            with VideoWriter(path, 64, 32, 10, codec="libx265", bit_depth=8 + 2 * (k % 2)) as writer:
                for i in range(1 + k % 3 // 2):
                    writer.write(np.full((32, 64, 4), 60 * i, np.uint8))
            with av.open(str(path)) as c:
                assert len(list(c.decode(video=0))) == 1 + k % 3 // 2
