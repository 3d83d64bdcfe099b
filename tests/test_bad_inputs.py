"""A corpus of bad inputs, each generated small in tmp_path, run through the CLI (``uwmr still`` /
``uwmr render``) in-process: each is either refused with one line that names the file and what was
expected (exit 2, no output, no ``.part`` file), or handled as documented in uwmr.video.reader and
uwmr.model (corrupt frames, a cut-off MP4, NaN/Inf pixels, 16-bit and off-by-one frames,
missing or huge textures)."""

from __future__ import annotations

import json
import re
import struct
import subprocess
import sys
import warnings
import zlib

import av
import numpy as np
import pytest
from PIL import Image

from tests.test_video import write_image
from uwmr.cli import main
from uwmr.errors import InputError, InputWarning
from uwmr.model import load_model
from uwmr.video import VideoSource

FPS = 10


# ----------------------------------------------------------------------------------- generators
def noise_mp4(path, n=12, w=64, h=32, faststart=False):
    """An H.264 MP4 of n frames of random noise (every frame distinct, one keyframe)."""
    rng = np.random.default_rng(0)
    options = {"movflags": "faststart"} if faststart else {}
    with av.open(str(path), "w", options=options) as c:
        s = c.add_stream("libx264", rate=FPS, options={"g": "100", "preset": "ultrafast"})
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        for _ in range(n):
            c.mux(s.encode(av.VideoFrame.from_ndarray(rng.integers(0, 256, (h, w, 3), dtype=np.uint8),
                                                      format="rgb24")))
        c.mux(s.encode(None))
    return path


def corrupt_mp4(path):
    """`noise_mp4` with 2 KB of random bytes written over the middle of its mdat (packet 5 on)."""
    noise_mp4(path)
    with av.open(str(path)) as c:
        packets = [p for p in c.demux(video=0) if p.size]
    start = packets[5].pos + 16  # past the NAL header
    data = bytearray(path.read_bytes())
    data[start:start + 2048] = np.random.default_rng(0).bytes(2048)
    path.write_bytes(bytes(data))
    return path


def put(path, data):
    """Write ``data`` (bytes or text) to ``path``; return the path."""
    path.write_bytes(data) if isinstance(data, bytes) else path.write_text(data)
    return path


def grey_png(path, w=64, h=32, level=128):
    Image.new("L", (w, h), level).save(path)
    return path


def solid_png(path, w, h, rgb, rows=64):
    """A solid-colour RGB PNG of any size in a fraction of a second: one deflate block of `rows`
    scanlines compressed once (a full flush makes every repeat identical) and repeated."""
    block = (b"\x00" + bytes(rgb) * w) * rows
    co = zlib.compressobj(9)
    first = co.compress(block) + co.flush(zlib.Z_FULL_FLUSH)  # with the zlib header
    again = co.compress(block) + co.flush(zlib.Z_FULL_FLUSH)
    adler = 1
    for _ in range(h // rows):
        adler = zlib.adler32(block, adler)
    idat = first + again * (h // rows - 1) + b"\x03\x00" + struct.pack(">I", adler)

    def chunk(kind, body):
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                     + chunk(b"IDAT", idat) + chunk(b"IEND", b""))
    return path


def quad_gltf(folder, texture=None, write_bin=True):
    """A 2 m square facing +Z, base colour factor (1, 0.5, 0.25), with an external buffer
    ``quad.bin`` and (with ``texture`` = (w, h, rgb)) a base-colour texture ``tex.png``; with
    texture=False the glTF refers to tex.png but it is not written."""
    folder.mkdir(exist_ok=True)
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = pos.tobytes() + uv.tobytes() + idx.tobytes()
    material = {"pbrMetallicRoughness": {"baseColorFactor": [1, 0.5, 0.25, 1], "metallicFactor": 0}}
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2,
                                    "material": 0}]}],
        "materials": [material],
        "buffers": [{"uri": "quad.bin", "byteLength": len(blob)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": 48},
                        {"buffer": 0, "byteOffset": 48, "byteLength": 32},
                        {"buffer": 0, "byteOffset": 80, "byteLength": 12}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [-1, -1, 0], "max": [1, 1, 0]},
                      {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
                      {"bufferView": 2, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    }
    if texture is not None:
        material["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
        doc["textures"], doc["images"] = [{"source": 0}], [{"uri": "tex.png"}]
        if texture:
            solid_png(folder / "tex.png", *texture)
    if write_bin:
        (folder / "quad.bin").write_bytes(blob)
    path = folder / "quad.gltf"
    path.write_text(json.dumps(doc))
    return path


def radiance(path, w, h, rgbe):
    """A flat (uncompressed) Radiance .hdr whose every pixel is the RGBE bytes ``rgbe``."""
    path.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y %d +X %d\n" % (h, w) + bytes(rgbe) * (w * h))
    return path


# ----------------------------------------------------------------------------------- running
WARNING = "uwmr: warning: "


def run(capsys, *argv):
    """``uwmr ARGV`` in-process: (exit code, stdout, stderr, the InputWarning messages it issued,
    whether as Python warnings or as ``uwmr: warning:`` lines on stderr)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        code = main([str(a) for a in argv])
    captured = capsys.readouterr()
    notes = [str(w.message) for w in caught if issubclass(w.category, InputWarning)]
    notes += [line[len(WARNING):] for line in captured.err.splitlines() if line.startswith(WARNING)]
    return code, captured.out, captured.err, notes


def command(kind, out_dir):
    """The argv tail and output path of a still or a 3-frame render at 160x90."""
    if kind == "still":
        out = out_dir / "out.png"
        return ["-o", out, "--size", "160x90"], out
    out = out_dir / "out.mp4"
    return ["-o", out, "--size", "160x90", "--frames", "3", "-q"], out


def assert_refused(capsys, kind, tmp_path, argv, *phrases):
    out_dir = tmp_path / "out"
    out_dir.mkdir(exist_ok=True)
    tail, out = command(kind, out_dir)
    code, stdout, err, notes = run(capsys, kind, *argv, *tail)
    lines = err.strip().splitlines()
    assert code == 2, f"exit {code}: {err}"
    assert not notes, "a refused file warns of nothing more"
    assert "Traceback" not in stdout + err
    assert len(lines) == 1 and lines[0].startswith("uwmr: error: "), err
    for phrase in phrases:
        assert phrase in lines[0], f"{lines[0]!r} does not say {phrase!r}"
    assert not out.exists() and not list(out_dir.iterdir()), "left output or a .part file"
    return lines[0]


# ----------------------------------------------------------------------------------- refused
def _truncated(tmp_path):
    full = noise_mp4(tmp_path / "full.mp4")  # the index (moov) is written last, so it is cut off
    cut = tmp_path / "trunc.mp4"
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.4)])
    return cut


def _renamed(src_maker, name):
    def make(tmp_path):
        src = src_maker(tmp_path)
        dst = tmp_path / name
        src.rename(dst)
        return dst
    return make


VIDEO_CASES = [
    ("zero bytes", lambda t: put(t / "empty.mp4", b""),
     ["empty.mp4: file is empty (0 bytes)"]),
    ("first 40% of an mp4", _truncated, ["trunc.mp4: cannot be read as a video"]),
    # An MP4 named .txt plays (containers by content: test_source_files.py); text under any name does not.
    ("text named .dat", lambda t: put(t / "notes.dat", b"hello, not a video\n"),
     ["notes.dat: unsupported file type '.dat'", "or another container FFmpeg opens"]),
    ("jpeg named .mp4", _renamed(lambda t: Image.new("RGB", (64, 32)).save(t / "a.jpg") or t / "a.jpg", "photo.mp4"),
     ["photo.mp4: the content is a JPEG or PNG image, but the name ends in .mp4", "rename it to .jpg"]),
    ("exr named .png", lambda t: write_image(t / "sky.png", "exr", np.ones((32, 64, 3), np.float32), "gbrpf32le"),
     ["sky.png: the content is an OpenEXR image", "rename it to .exr"]),
    # An eye of any aspect is the whole sphere (issue 24), but not one under 64 px high.
    ("640x40", lambda t: grey_png(t / "wide.png", 640, 40),
     ["wide.png: each eye is 640x40", "under 64 pixels high"]),
    ("140x62", lambda t: grey_png(t / "off.png", 140, 62), ["off.png: each eye is 140x62", "64 px high (or 2:1)"]),
    ("1x1", lambda t: grey_png(t / "dot.png", 1, 1), ["dot.png: frame is 1x1", "expected at least 16x8 pixels"]),
    ("2x1", lambda t: grey_png(t / "tiny.png", 2, 1), ["tiny.png: frame is 2x1", "expected at least 16x8 pixels"]),
    ("tiny exr with NaN", lambda t: write_image(t / "nan.exr", "exr", np.full((2, 4, 3), np.nan, np.float32), "gbrpf32le"),
     ["nan.exr: frame is 4x2", "expected at least 16x8 pixels"]),
    ("2x2 video", lambda t: noise_mp4(t / "tiny.mp4", n=2, w=2, h=2), ["tiny.mp4: frame is 2x2"]),
]


@pytest.mark.parametrize("kind", ["still", "render"])
@pytest.mark.parametrize("name, make, phrases", VIDEO_CASES, ids=[c[0] for c in VIDEO_CASES])
def test_bad_video_is_one_line(capsys, tmp_path, kind, name, make, phrases):
    assert_refused(capsys, kind, tmp_path, ["--video", make(tmp_path)], *phrases)


def _damaged_gltf(damage):
    """`quad_gltf` with its buffer changed by ``damage(bytes) -> bytes``."""
    def make(tmp_path):
        path = quad_gltf(tmp_path / "m")
        bin_path = tmp_path / "m" / "quad.bin"
        bin_path.write_bytes(damage(bin_path.read_bytes()))
        return path
    return make


MODEL_CASES = [
    ("missing .bin", lambda t: quad_gltf(t / "m", write_bin=False),
     ["quad.gltf: its buffer file 'quad.bin' is missing (expected", "quad.bin)"]),
    ("a folder", lambda t: (t / "fish.glb").mkdir() or t / "fish.glb", ["fish.glb: is a folder, expected a model file"]),
    ("empty", lambda t: put(t / "e.glb", b""),
     ["e.glb: file is empty (0 bytes), expected a binary glTF (GLB) model"]),
    ("garbage obj", lambda t: put(t / "g.obj", "hello\nv 1 2\nf a b c\n"),
     ["g.obj: cannot load the model", "expected a valid Wavefront OBJ file"]),
    ("index past the vertices", _damaged_gltf(lambda b: b[:80] + np.array([0, 1, 9, 0, 2, 3], np.uint16).tobytes()),
     ["quad.gltf: the model's meshes are inconsistent (index 9 is out of bounds", "expected a valid glTF"]),
    ("buffer too short", _damaged_gltf(lambda b: b[:50]), ["quad.gltf: cannot load the model", "expected a valid glTF"]),
    ("broken json", lambda t: put(t / "b.gltf", '{"asset": '),
     ["b.gltf: cannot load the model", "expected a valid glTF (JSON) file"]),
]


@pytest.mark.parametrize("kind", ["still", "render"])
@pytest.mark.parametrize("name, make, phrases", MODEL_CASES, ids=[c[0] for c in MODEL_CASES])
def test_bad_model_is_one_line(capsys, tmp_path, kind, name, make, phrases):
    video = grey_png(tmp_path / "pano.png")
    assert_refused(capsys, kind, tmp_path, ["--video", video, "--model", make(tmp_path)], *phrases)


# ----------------------------------------------------------------------------------- handled: video
def test_corrupt_frames_are_replaced_by_the_previous_frame_and_counted(tmp_path):
    path = corrupt_mp4(tmp_path / "corrupt.mp4")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        source = VideoSource(path)
        frames = [source.frame_at(i / FPS) for i in range(12)]
        held = [i for i in range(1, 12) if frames[i] is frames[i - 1]]
        assert source.replaced_frames >= 1 and len(held) == source.replaced_frames
        assert all(i >= 5 for i in held)  # frames before the damage are all distinct and good
        source.frame_at(0.0)  # a seek back and decoding the damage again counts nothing twice
        for i in range(12):
            source.frame_at(i / FPS)
        assert source.seek_count == 1 and len(held) == source.replaced_frames
        source.close()
        source.close()
    [warning] = [w.message for w in caught]
    assert isinstance(warning, InputWarning) and warning.count == len(held)
    assert str(warning) == f"{path}: {len(held)} corrupt frames replaced by the previous frame"


def test_corrupt_video_renders_with_one_warning(capsys, tmp_path):
    path = corrupt_mp4(tmp_path / "corrupt.mp4")
    out = tmp_path / "out.mp4"
    code, stdout, err, notes = run(capsys, "render", "--video", path, "-o", out, "--size", "160x90",
                                    "--fps", FPS, "--frames", 12, "-q")
    assert code == 0, err
    [note] = notes
    assert re.fullmatch(rf"{re.escape(str(path))}: [1-9]\d* corrupt frames replaced by the previous frame", note)
    with av.open(str(out)) as c:
        assert sum(1 for _ in c.decode(video=0)) == 12
    assert not list(tmp_path.glob("*.part*"))


def _warning_cases(tmp_path):
    """(argv, phrases of the one warning line) for inputs that are handled with a warning."""
    corrupt = corrupt_mp4(tmp_path / "corrupt.mp4")
    pixels = np.full((32, 64, 3), 0.5, np.float32)
    pixels[1, 1] = (np.nan, np.inf, 0.5)
    exr = write_image(tmp_path / "nan.exr", "exr", pixels, "gbrpf32le")
    model = quad_gltf(tmp_path / "m", texture=False)
    return {
        "corrupt frames": (["render", "--video", corrupt, "--fps", FPS, "--frames", 12, "-q"],
                           [f"{corrupt}: ", "corrupt frames replaced by the previous frame"]),
        "NaN pixels": (["still", "--video", exr], [f"{exr}: 2 NaN/Inf values replaced"]),
        "missing texture": (["still", "--video", grey_png(tmp_path / "p.png"), "--model", model],
                            [f"{model}: 1 texture image(s) missing", "tex.png (no such file)"]),
    }


@pytest.mark.parametrize("case", ["corrupt frames", "NaN pixels", "missing texture"])
def test_a_handled_input_prints_one_warning_line(capsys, tmp_path, case):
    argv, phrases = _warning_cases(tmp_path)[case]
    out = tmp_path / ("out.mp4" if argv[0] == "render" else "out.png")
    code, _, err, _ = run(capsys, *argv, "-o", out, "--size", "160x90")
    assert code == 0 and out.exists(), err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uwmr: warning: "), err
    for phrase in phrases:
        assert phrase in lines[0]


def test_corrupt_video_through_the_command_line_has_no_traceback(tmp_path):
    path = corrupt_mp4(tmp_path / "corrupt.mp4")
    p = subprocess.run([sys.executable, "-m", "uwmr", "still", "--video", str(path), "--time", "1.1",
                        "-o", str(tmp_path / "s.png"), "--size", "160x90"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "Traceback" not in p.stderr and "corrupt frames replaced by the previous frame" in p.stderr
    assert (tmp_path / "s.png").exists()


def test_cut_off_mp4_with_its_index_first_holds_its_last_frame(tmp_path):
    full = noise_mp4(tmp_path / "full.mp4", faststart=True)
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(full.read_bytes()[: int(full.stat().st_size * 0.4)])
    with pytest.warns(InputWarning, match=r"cut\.mp4: the video ends at 0\.\d0 s, before the 1\.20 s its index"):
        with VideoSource(cut) as source:
            frames = [source.frame_at(i / FPS) for i in range(12)]
            last = max(i for i in range(12) if i == 0 or frames[i] is not frames[i - 1])
            assert 1 <= last <= 4 and all(f is frames[last] for f in frames[last:])
            assert source.truncated_at == pytest.approx(last / FPS)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a whole video warns of nothing
        with VideoSource(full) as source:
            [source.frame_at(i / FPS) for i in range(12)]
            assert source.truncated_at is None and source.replaced_frames == 0


def test_content_sniffing_within_a_kind(tmp_path):
    """A PNG named .jpg is still an 8-bit image (Pillow reads it by its content); a 16-bit PNG is
    recognised by its content too."""
    grey_png(tmp_path / "a.png")
    (tmp_path / "a.png").rename(tmp_path / "a.jpg")
    assert VideoSource(tmp_path / "a.jpg").frame_at(0)[0, 0, 0] == 128
    Image.fromarray(np.full((32, 64), 40000, np.uint16)).save(tmp_path / "b.png")
    (tmp_path / "b.png").rename(tmp_path / "b.jpeg")
    assert VideoSource(tmp_path / "b.jpeg").frame_at(0)[0, 0, 0] == 156


def test_frames_within_one_pixel_of_2_to_1_are_accepted(capsys, tmp_path):
    """The height within one pixel of half the width: 3841x1920, 3840x1921, 3842x1920 (half the
    width is 1921); further off (3843x1920, 3840x1918) too, as eyes of any aspect (issue 24), and a
    small 2:1 eye under 64 px high; not an eye under 64 px high that is not 2:1."""
    for w, h in [(3841, 1920), (3840, 1921), (3842, 1920), (3840, 1919), (3843, 1920), (3840, 1918), (60, 30)]:
        with VideoSource(grey_png(tmp_path / f"{w}x{h}.png", w, h)) as source:
            assert (source.width, source.height) == (w, h)
    for w, h in [(200, 63), (64, 40)]:
        with pytest.raises(InputError, match=rf"each eye is {w}x{h} \(layout 'mono': the frame's aspect"):
            VideoSource(grey_png(tmp_path / f"{w}x{h}.png", w, h), layout="auto")
    out = tmp_path / "odd.png"
    code, _, err, _ = run(capsys, "still", "--video", grey_png(tmp_path / "odd_in.png", 129, 64), "-o", out,
                          "--size", "160x90", "--mode", "naive")
    assert code == 0, err
    assert abs(float(np.median(np.asarray(Image.open(out)))) - 128) <= 3
    with VideoSource(grey_png(tmp_path / "min.png", 16, 8)) as source:  # the smallest accepted
        assert (source.width, source.height) == (16, 8)


def test_16bit_png_renders_mid_grey(capsys, tmp_path):
    grey = tmp_path / "grey16.png"
    Image.fromarray(np.full((32, 64), 128 * 257, np.uint16)).save(grey)  # 16-bit mid-grey
    assert Image.open(grey).mode.startswith("I;16")
    out = tmp_path / "out.png"
    code, _, err, notes = run(capsys, "still", "--video", grey, "-o", out, "--size", "160x90", "--mode", "naive")
    assert code == 0 and not notes, err
    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    assert abs(float(np.median(image)) - 128) <= 3  # not black, not clipped to white
    assert abs(image.mean() - 128) <= 6  # the demo fish cover a little of it


def test_exr_with_nan_and_inf_is_made_finite(capsys, tmp_path):
    pixels = np.full((32, 64, 3), 0.5, np.float32)
    pixels[3, 4] = (np.inf, np.nan, -np.inf)
    pixels[20, 30] = np.nan
    pixels[10, 40] = np.inf
    path = write_image(tmp_path / "bad.exr", "exr", pixels, "gbrpf32le")
    with pytest.warns(InputWarning, match=r"bad\.exr: 9 NaN/Inf values replaced \(NaN and -Inf by 0, \+Inf by 0\.5\)"):
        source = VideoSource(path)
    frame = source.frame_at(0)
    assert source.non_finite_values == 9 and np.isfinite(frame).all()
    np.testing.assert_array_equal(frame[3, 4], (0.5, 0.0, 0.0, 1.0))  # +Inf: the largest finite value
    np.testing.assert_array_equal(frame[10, 40, :3], 0.5)

    code, _, err, notes = run(capsys, "textures", "--video", path, "-o", tmp_path / "tex")
    assert code == 0, err
    assert notes == [f"{path}: 9 NaN/Inf values replaced (NaN and -Inf by 0, +Inf by 0.5)"]
    for name in ("ibl_radiance", "fog", "caustics", "water_height", "water_normal"):
        assert np.isfinite(np.load(tmp_path / "tex" / f"{name}.npy")).all(), name
    out = tmp_path / "out.png"
    code, _, err, _ = run(capsys, "still", "--video", path, "-o", out, "--size", "160x90")
    assert code == 0, err
    image = np.asarray(Image.open(out)).astype(int)
    assert 120 < np.median(image) < 230  # linear 0.5 is sRGB 188: neither black nor white


def test_radiance_hdr_with_huge_values_is_clamped(capsys, tmp_path):
    """RGBE cannot hold NaN or Inf, but its largest exponent gives 1e38: clamped to HDR_MAX (1e9)."""
    path = radiance(tmp_path / "huge.hdr", 64, 32, (200, 100, 50, 255))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # clamping is silent
        with VideoSource(path) as source:
            frame = source.frame_at(0)
    assert source.clamped_values == 64 * 32 * 3 and source.non_finite_values == 0
    assert frame[..., :3].max() == 1.0e9
    code, _, err, _ = run(capsys, "textures", "--video", path, "-o", tmp_path / "tex")
    assert code == 0, err
    for name in ("ibl_radiance", "fog"):
        assert np.isfinite(np.load(tmp_path / "tex" / f"{name}.npy")).all(), name


# ----------------------------------------------------------------------------------- handled: models
def test_missing_texture_renders_with_the_base_colour(capsys, tmp_path):
    model = quad_gltf(tmp_path / "m", texture=False)
    with pytest.warns(InputWarning, match=r"quad\.gltf: 1 texture image\(s\) missing or unreadable, rendered "
                                          r"with the base colour: tex\.png \(no such file\)"):
        loaded = load_model(model)
    assert loaded.missing_textures == ["tex.png (no such file)"]
    assert loaded.primitives[0].material.base_color_texture is None
    assert loaded.primitives[0].material.base_color == pytest.approx((1.0, 0.5, 0.25, 1.0), abs=1 / 255)
    out = tmp_path / "out.png"
    code, _, err, notes = run(capsys, "still", "--video", grey_png(tmp_path / "pano.png"), "--model", model,
                               "-o", out, "--size", "160x90", "--mode", "naive", "--yaw", "0", "--pitch", "0")
    assert code == 0, err
    assert notes == [f"{model}: 1 texture image(s) missing or unreadable, rendered with the base colour: "
                      "tex.png (no such file)"]
    r, g, b = np.asarray(Image.open(out))[45, 80, :3].astype(int)
    assert r > g > b, (r, g, b)  # the quad in the middle is orange (1, 0.5, 0.25), not black or white


def test_unreadable_texture_renders_with_the_base_colour(tmp_path):
    model = quad_gltf(tmp_path / "m", texture=(64, 64, (0, 0, 255)))
    png = tmp_path / "m" / "tex.png"
    png.write_bytes(png.read_bytes()[:60])  # the header survives, the pixels do not
    with pytest.warns(InputWarning, match=r"quad\.gltf: 1 texture image\(s\) missing or unreadable"):
        loaded = load_model(model)
    assert len(loaded.missing_textures) == 1 and loaded.primitives[0].material.base_color_texture is None


def test_huge_texture_is_downscaled_on_load(tmp_path, ctx):
    """An 8192² texture is reduced to max_texture (1024²) on load (the speed of that is the
    soak benchmark's business, not a timed test's)."""
    from uwmr.render.meshes import GpuModel
    model = quad_gltf(tmp_path / "m", texture=(8192, 8192, (200, 30, 30)))
    assert (tmp_path / "m" / "tex.png").stat().st_size < 400_000
    loaded = load_model(model)
    texture = loaded.primitives[0].material.base_color_texture
    assert texture.shape == (1024, 1024, 4)
    assert np.all(texture[::97, ::89] == (200, 30, 30, 255))
    gpu = GpuModel(ctx, loaded)
    try:
        assert gpu.primitives[0].base_tex.size == (1024, 1024)
    finally:
        gpu.release()


def test_texture_alpha_keeps_the_block_maximum():
    from uwmr.model.textures import texture_array
    alpha = np.zeros((64, 64), np.uint8)
    alpha[::4, ::4] = 255  # one opaque texel in every 4x4 block
    img = Image.fromarray(np.dstack([np.full((64, 64, 3), 90, np.uint8), alpha]), "RGBA")
    out = texture_array(img, 16)
    assert out.shape == (16, 16, 4) and np.all(out[..., 3] == 255) and np.all(out[..., :3] == 90)


# ----------------------------------------------------------------------------------- GL
def test_no_gl_is_one_line_naming_the_packages(capsys, tmp_path, monkeypatch):
    import moderngl

    def fail(**kwargs):
        raise Exception("eglGetDisplay failed\nmore detail")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    video = grey_png(tmp_path / "pano.png")
    for kind in ("still", "render"):
        line = assert_refused(capsys, kind, tmp_path, ["--video", video],
                              "no OpenGL 4.3 context (eglGetDisplay failed)", "libegl1 libegl-mesa0 libgl1-mesa-dri")
        assert "more detail" not in line


@pytest.mark.parametrize("kind", ["still", "render"])
def test_lost_context_during_a_render_is_one_line(capsys, tmp_path, monkeypatch, kind):
    import moderngl

    from uwmr.render.pipeline import Renderer
    render = Renderer.render
    calls = []

    def lose_context(self, *args, **kwargs):
        calls.append(1)
        if kind == "render" and len(calls) == 1:  # the video fails on its second frame, mid-file
            return render(self, *args, **kwargs)
        raise moderngl.Error("GL_CONTEXT_LOST: the context was reset")

    monkeypatch.setattr(Renderer, "render", lose_context)
    assert_refused(capsys, kind, tmp_path, ["--video", grey_png(tmp_path / "pano.png")],
                   "OpenGL failed while rendering (GL_CONTEXT_LOST: the context was reset)")


def test_an_old_gl_driver_says_which_version_it_has(monkeypatch):
    import moderngl

    from uwmr.errors import GLUnavailableError
    from uwmr.gl.context import create_context

    def old(**kwargs):
        raise ValueError("Requested OpenGL version 430, got version 330")

    monkeypatch.setattr(moderngl, "create_standalone_context", old)
    with pytest.raises(GLUnavailableError, match=r"^no OpenGL 4\.3 context \(the driver offers only OpenGL 3\.3\); "
                                                 r"install .*libegl1 libegl-mesa0 libgl1-mesa-dri"):
        create_context()


@pytest.mark.parametrize("kind", ["still", "textures"])
def test_lost_context_while_setting_up_is_one_line(capsys, tmp_path, monkeypatch, kind):
    import moderngl

    from uwmr.render.pipeline import Renderer

    def lose_context(self, *args, **kwargs):
        raise moderngl.Error("GL_OUT_OF_MEMORY")

    monkeypatch.setattr(Renderer, "__init__" if kind == "still" else "render", lose_context)
    monkeypatch.setattr(Renderer, "release", lambda self: None)
    out = tmp_path / ("out.png" if kind == "still" else "tex")
    code, _, err, _ = run(capsys, kind, "--video", grey_png(tmp_path / "pano.png"), "-o", out)
    assert code == 2 and err.startswith("uwmr: error: OpenGL failed") and len(err.strip().splitlines()) == 1
    assert not out.exists()
