"""The command line: outputs, detect-sun on real data, and one-line errors for bad input."""

import json
import subprocess
import sys

import av
import numpy as np
import pytest
from PIL import Image

from uwmr.cli import main


def run_cli(*args, cwd=None):
    """Run ``uwmr`` in a subprocess (as a user would); returns (exit code, stdout, stderr)."""
    p = subprocess.run([sys.executable, "-m", "uwmr", *map(str, args)], capture_output=True, text=True,
                       cwd=cwd, timeout=300)
    return p.returncode, p.stdout, p.stderr


def equirect_png(path, w=128, h=64):
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(30, 200, (h, w, 3), dtype=np.uint8)).save(path)
    return path


def tiny_mp4(path, w=128, h=64, frames=10):
    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=10)
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        for i in range(frames):
            img = np.full((h, w, 3), 20 * i, np.uint8)
            for pkt in s.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)
    return path


def test_help_explains_every_command():
    code, out, _ = run_cli("--help")
    assert code == 0
    for cmd in ("render", "still", "textures", "detect-sun", "demo", "bench"):
        assert cmd in out
    code, out, _ = run_cli("render", "--help")
    assert code == 0 and "--set" in out and "--frames" in out and "--duration" in out


def test_render_writes_an_h264_mp4(tmp_path):
    out = tmp_path / "out.mp4"
    code, stdout, err = run_cli("render", "--frames", "6", "--size", "160x90", "-q", "-o", out)
    assert code == 0, err
    assert f"wrote {out}" in stdout
    with av.open(str(out)) as c:
        s = c.streams.video[0]
        assert s.codec_context.name == "h264" and s.codec_context.pix_fmt == "yuv420p"
        assert (s.width, s.height) == (160, 90)
        assert sum(1 for _ in c.decode(video=0)) == 6
    assert not list(tmp_path.glob("*.part*"))


def test_render_of_a_video_with_a_model(tmp_path, ctx):
    from tests.test_render import sphere_model
    video = tiny_mp4(tmp_path / "in.mp4")
    model = sphere_model(tmp_path / "ball.glb", radius=0.3)
    out = tmp_path / "o.mp4"
    assert main(["render", "--video", str(video), "--model", str(model), "--size", "64x36",
                 "--duration", "0.5", "--fps", "10", "-q", "-o", str(out)]) == 0
    with av.open(str(out)) as c:
        assert c.streams.video[0].frames == 5 or sum(1 for _ in c.decode(video=0)) == 5


def test_still_writes_a_png(tmp_path):
    out = tmp_path / "s.png"
    code, _, err = run_cli("still", "--size", "160x90", "--time", "0.5", "-o", out)
    assert code == 0, err
    assert Image.open(out).size == (160, 90)


def test_detect_sun_on_the_quarry_hdr(shared_data):
    code, out, err = run_cli("detect-sun", shared_data / "hdri" / "quarry_01_1k.hdr", "--json")
    assert code == 0, err
    sun = json.loads(out)
    assert sun["found"]
    assert abs(sun["elevation_deg"] - 10.0) <= 2.0
    assert abs(sun["azimuth_deg"] - 36.0) <= 2.0
    assert abs(np.linalg.norm(sun["direction"]) - 1) < 1e-6


def test_detect_sun_on_a_clipped_8bit_copy(shared_data, tmp_path):
    from uwmr.analysis import linear_to_srgb
    from uwmr.video import VideoSource
    with VideoSource(shared_data / "hdri" / "quarry_01_1k.hdr") as src:
        hdr = src.frame_at(0)[..., :3]
    lum = hdr @ np.array([0.3, 0.59, 0.11])
    ldr = np.clip(hdr * (0.18 / np.median(lum[: lum.shape[0] // 2])), 0, 1)  # clipped, no tone curve
    path = tmp_path / "quarry_8bit.png"
    Image.fromarray((linear_to_srgb(ldr) * 255 + 0.5).astype(np.uint8)).save(path)
    code, out, err = run_cli("detect-sun", path, "--json")
    sun = json.loads(out)
    assert code == 0 and sun["found"], err
    # Within 4 degrees of the sun (issue 11's bound for clipped copies): the clipped blob is cut by
    # the horizon, so the centroid of what is left sits a few degrees high (measured 3.9 deg).
    from uwmr.analysis import detect_sun
    truth = np.array(detect_sun(hdr).direction)  # the HDR's own sun (within 0.3 deg, issue 11)
    assert np.degrees(np.arccos(np.clip(np.dot(sun["direction"], truth), -1, 1))) <= 4.0


def test_detect_sun_reports_no_sun_on_a_flat_panorama(tmp_path):
    d = np.linspace(0, 1, 64)[:, None, None] * np.ones((64, 128, 3))
    path = tmp_path / "grey.png"
    Image.fromarray((60 + 80 * d).astype(np.uint8)).save(path)
    code, out, _ = run_cli("detect-sun", path)
    assert code == 0 and out.startswith("no sun")


def bad_cases(tmp_path):
    """(name, argv, expected text in the error): each must fail in one line, naming the problem."""
    good = equirect_png(tmp_path / "good.png")
    (tmp_path / "empty.mp4").write_bytes(b"")
    trunc = tiny_mp4(tmp_path / "full.mp4")
    (tmp_path / "trunc.mp4").write_bytes(trunc.read_bytes()[:600])
    Image.new("RGB", (160, 50)).save(tmp_path / "wide.png")  # any aspect is a sphere, but not 50 px high
    (tmp_path / "broken.gltf").write_text("{ not json")
    (tmp_path / "modeldir").mkdir()
    (tmp_path / "notes.txt").write_text("hello")
    return [
        ("missing video", ["--video", tmp_path / "nope.mp4"], "nope.mp4: no such file"),
        ("empty video", ["--video", tmp_path / "empty.mp4"], "empty.mp4"),
        ("truncated video", ["--video", tmp_path / "trunc.mp4"], "trunc.mp4"),
        ("not 2:1, under 64 px high", ["--video", tmp_path / "wide.png"], "under 64 pixels high"),
        ("wrong extension", ["--video", tmp_path / "notes.txt"], "notes.txt"),
        ("unknown --set key", ["--set", "lighting.sunshine=2"], "lighting.sunshine: unknown parameter"),
        ("out of range", ["--set", "lighting.ambient_intensity=-3"], "lighting.ambient_intensity"),
        ("bad size", ["--size", "big"], "--size"),
        ("broken model", ["--video", good, "--model", tmp_path / "broken.gltf"], "broken.gltf"),
        ("model is a folder", ["--video", good, "--model", tmp_path / "modeldir"], "is a folder"),
        ("missing model", ["--video", good, "--model", tmp_path / "fish.glb"], "fish.glb: no such model"),
        ("missing scene", [tmp_path / "scene.toml"], "scene.toml: no such scene file"),
    ]


@pytest.mark.parametrize("command, suffix", [("render", ".mp4"), ("still", ".png")])
def test_bad_input_gets_one_line_and_no_output(tmp_path, command, suffix):
    for name, argv, expected in bad_cases(tmp_path):
        out = tmp_path / f"out{suffix}"
        extra = ["--frames", "2"] if command == "render" else []
        code, _, err = run_cli(command, *argv, *extra, "--size", "64x32", "-o", out) \
            if name != "bad size" else run_cli(command, *argv, "-o", out)
        lines = [line for line in err.strip().splitlines() if line.strip()]
        assert code == 2, f"{name}: exit {code}, stderr {err}"
        assert "Traceback" not in err, f"{name}: {err}"
        assert len(lines) == 1 and lines[0].startswith("uwmr: error: "), f"{name}: {err}"
        assert expected in lines[0], f"{name}: {lines[0]!r} does not mention {expected!r}"
        assert not out.exists(), f"{name}: left {out}"
        assert not list(tmp_path.glob("*.part*")), f"{name}: left a partial file"


def test_output_in_a_missing_folder_is_refused_before_rendering(tmp_path):
    code, _, err = run_cli("render", "--frames", "2", "-o", tmp_path / "no" / "dir" / "x.mp4")
    assert code == 2 and "does not exist" in err


def test_wrong_output_suffix(tmp_path):
    code, _, err = run_cli("still", "-o", tmp_path / "x.jpg")
    assert code == 2 and "output must end in .png" in err


def test_bench_json_reports_the_table1_rows_per_grid():
    import json
    code, out, err = run_cli("bench", "--json", "--frames", "1", "--size", "160x90", "--grids", "32,16",
                             "--models", "2", "--triangles", "800")
    assert code == 0, err
    result = json.loads(out)
    assert result["video"] == "3840x1920"
    assert [(r["models"], r["caustic_grid"]) for r in result["runs"]] == [(2, 32), (2, 16)]
    assert 700 <= result["triangles_per_model"] <= 900
    for run in result["runs"]:
        rows = run["table1_ms"]
        assert set(rows) == {"ibl_textures", "caustic_map", "god_rays", "fog_texture", "total"}
        assert all(v > 0 for v in rows.values())
        assert rows["total"] == sum(v for k, v in rows.items() if k != "total")
        assert rows["caustic_map"] == run["passes_ms"]["water"] + run["passes_ms"]["caustics"]
        assert set(run["rows_ms"]) == {"ibl", "water", "shadow", "objects", "composite", "particles"}
        assert run["rows_ms"]["ibl"] == run["passes_ms"]["ibl"]
        # the perspective background, or an equirect view's composite (the same work)
        assert run["rows_ms"]["composite"] == run["passes_ms"]["background"] + run["passes_ms"]["composite"]
        assert run["frame_ms"] > 0 and run["fps"] > 0
    assert result["paper_table1_ms"]["total"] == 0.429


def test_bench_times_a_stereo_equirect_view():
    """--projection/--stereo (issue 25: the ODS before/after at 3840x3840 in docs/PERFORMANCE.md):
    the equirect composite runs, the perspective background does not; a frame of the wrong shape
    is one line naming the size."""
    import json
    code, out, err = run_cli("bench", "--json", "--frames", "1", "--size", "128x128", "--grids", "16",
                             "--models", "1", "--triangles", "800", "--projection", "equirect",
                             "--stereo", "top-bottom")
    assert code == 0, err
    result = json.loads(out)
    assert result["view"] == ["camera.projection=equirect", "camera.stereo=top-bottom"]
    (run,) = result["runs"]
    assert run["passes_ms"]["composite"] > 0
    # The perspective background is not drawn in an equirect view (its profile entry times a
    # no-op: comparing milliseconds failed under load, so the pass's own rule is checked).
    from types import SimpleNamespace

    from uwmr.render.passes import BackgroundPass
    assert not BackgroundPass.enabled(None, SimpleNamespace(projection="equirect"))
    assert BackgroundPass.enabled(None, SimpleNamespace(projection="perspective"))
    code, _, err = run_cli("bench", "--frames", "1", "--size", "160x90", "--projection", "equirect",
                           "--stereo", "top-bottom")
    assert code == 2 and "output.width/height" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, needle", [(["--grids", "a,b"], "--grids"), (["--frames", "0"], "--frames"),
                                          (["--models", "-1"], "--models"), (["--triangles", "5"], "--triangles"),
                                          (["--size", "axb"], "size")])
def test_bench_bad_arguments(args, needle):
    code, _, err = run_cli("bench", *args)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args, needle", [
    (["still", "--time", "nan", "-o", "x.png"], "--time nan"),
    (["still", "--time", "-1", "-o", "x.png"], "--time -1.0"),
    (["still", "--time", "1e11", "-o", "x.png"], "--time 100000000000.0"),
    (["render", "--duration", "inf", "-o", "x.mp4"], "--duration inf"),
    (["render", "--duration", "0", "-o", "x.mp4"], "--duration 0.0"),
    (["render", "--fps", "0", "--frames", "2", "-o", "x.mp4"], "--fps 0.0"),
])
def test_time_flags_are_checked(tmp_path, args, needle):
    args = [a if not a.startswith("x.") else str(tmp_path / a) for a in args]
    code, _, err = run_cli(*args)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and needle in lines[0] and "Traceback" not in err, err
    assert not list(tmp_path.iterdir())
