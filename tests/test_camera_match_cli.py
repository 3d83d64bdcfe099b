"""``uwmr camera`` and the camera_match parameters: estimates printed, bad values one line."""

from __future__ import annotations

import json

import pytest
from PIL import Image

from uwmr.errors import ParameterError
from uwmr.scene import Scene, apply_override, overridden

from .camera_footage import footage
from .test_cli import run_cli


@pytest.fixture(scope="module")
def noisy_png(tmp_path_factory):
    path = tmp_path_factory.mktemp("cm") / "noisy.png"
    Image.fromarray(footage(256, 512, 1.0, 5.0, False, 2)).save(path)
    return path


def test_camera_prints_noise_and_blur(noisy_png):
    code, out, err = run_cli("camera", noisy_png, "--json")
    assert code == 0, err
    d = json.loads(out)
    assert set(d["noise_at"]) == {"64", "128", "192"}
    assert abs(d["noise_at"]["128"]["rgb"][1] / 5.0 - 1) < 0.2
    assert abs(d["blur"] / 1.0 - 1) < 0.2 and d["blur_top"] and d["blur_bottom"]
    assert d["blur_from"] in ("top", "bottom") and "both halves have evidence" in d["blur_why"]
    code, out, _ = run_cli("camera", noisy_png)
    assert code == 0 and "noise (luma σ" in out and "blur (Gaussian σ" in out and "top half" in out
    assert f"blur from: {d['blur_from']} (both halves have evidence" in out


def test_camera_on_the_coral_photo_says_which_half_and_why(shared_data):
    """The coral photo's top eye: the line says which half's blur is used and why (the reef's few
    edges agree on a small σ; the hazy cave rim above reads softer from hundreds)."""
    code, out, err = run_cli("camera", shared_data / "panoramas" / "coral.jpg", "--set", "video.layout=top-bottom")
    assert code == 0, err
    line = next(x for x in out.splitlines() if x.startswith("blur from:"))
    assert line.startswith("blur from: bottom (both halves have evidence; the sharper kept: bottom half"), line
    assert "over top half" in line and "edges" in line


@pytest.mark.parametrize("args, message", [
    (("--set", "lighting.itm=false"), "--set lighting.itm: camera reads only video.layout"),
    (("--time", "-1"), "--time"),
])
def test_camera_bad_arguments_one_line(noisy_png, args, message):
    code, out, err = run_cli("camera", noisy_png, *args)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and message in err


def test_camera_missing_file_one_line(tmp_path):
    code, _, err = run_cli("camera", tmp_path / "none.mp4")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "none.mp4" in err


@pytest.mark.parametrize("text, message", [
    ("camera_match.mode=sometimes", "camera_match.mode: 'sometimes' is not one of auto, manual, off"),
    ("camera_match.strength=3", "camera_match.strength: 3.0 is out of range [0.0, 2.0]"),
    ("camera_match.noise=-1", "camera_match.noise"),
    ("camera_match.blur=abc", "camera_match.blur"),
    ("camera_match.refresh=0", "camera_match.refresh"),
])
def test_bad_camera_match_values(text, message):
    with pytest.raises(ParameterError, match=message.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        apply_override(Scene(), text)


def test_bad_value_on_the_command_line_is_one_line(tmp_path):
    code, _, err = run_cli("still", "--set", "camera_match.strength=3", "-o", tmp_path / "x.png")
    assert code == 2 and err.strip() == "uwmr: error: camera_match.strength: 3.0 is out of range [0.0, 2.0]"
    assert not (tmp_path / "x.png").exists()


def test_manual_values_warn_in_auto_mode():
    s = Scene()
    apply_override(s, "camera_match.noise=3")
    s.given["camera_match.noise"] = "command line"
    assert any("camera_match.noise has no effect while camera_match.mode = \"auto\"" in m for m in overridden(s))


def test_panel_shows_the_estimate():
    from types import SimpleNamespace

    from uwmr.render.camera_match import manual_estimate
    from uwmr.viewer.panel import camera_match_lines
    lines = camera_match_lines(SimpleNamespace(last_frame=SimpleNamespace(camera_match=manual_estimate(2.0, 1.5))))
    assert "1.34@128" in lines[0]  # luma of σ 2 in each channel and lines[1].startswith("blur sigma: 1.50 src px")
    assert "off" in camera_match_lines(SimpleNamespace(last_frame=None))[0]
