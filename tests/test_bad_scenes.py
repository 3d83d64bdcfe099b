"""A corpus of bad scene files through the command line (``uwmr still SCENE``): each must fail with
exit code 2 and exactly one stderr line ``uwmr: error: ...`` that names the scene file, the key and
what was expected; no traceback, no output file, no partial file.

Decisions: an empty file (or one of comments only) is a valid scene of all the defaults, so it
fails for what the defaults lack, a video (``video.path``). A UTF-8 byte-order mark is accepted.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from uwmr.cli import main

HUGE = "1" + "0" * 400  # a valid TOML integer beyond the float range

#: (id, file text (str: written as UTF-8; bytes: as is), texts the error line must contain). The
#: scene file's path is always required too; "{video}" is replaced by a valid equirect PNG.
CASES = [
    # wrong types
    ("string for a number", '[fog]\nend = "far"\n', ["fog.end", "expected a number", "'far'"]),
    ("number for a bool", "[fog]\nenabled = 1\n", ["fog.enabled", "expected true or false", "1"]),
    ("string for a bool", '[lighting]\nshadows = "yes"\n', ["lighting.shadows", "expected true or false"]),
    ("bool for a number", "[output]\nwidth = true\n", ["output.width", "expected a number", "True"]),
    ("float for an integer", "[output]\nwidth = 640.5\n", ["output.width", "expected an integer", "640.5"]),
    ("table for a value", "[lighting]\nambient_intensity = { value = 1.0 }\n",
     ["lighting.ambient_intensity", "expected a number"]),
    ("sub-table for a list", "[lighting.sun_color]\nr = 1.0\n",
     ["lighting.sun_color", "expected a list of 3 numbers"]),
    ("list of 2 for a 3-vector", "[lighting]\nsun_color = [1.0, 1.0]\n",
     ["lighting.sun_color", "expected a list of 3 numbers", "[1.0, 1.0]"]),
    ("list of 4 for a 3-vector", '[[objects]]\nmodel = "a.glb"\nposition = [0, 0, -2, 1]\n',
     ["objects[0].position", "expected a list of 3 numbers"]),
    ("string for a list", '[lighting]\nsun_color = "white"\n', ["lighting.sun_color", "expected a list of 3"]),
    ("string in a list", '[lighting]\nsun_direction = [0.0, "up", 0.0]\n',
     ["lighting.sun_direction", "expected a number", "'up'"]),
    ("bool in a list", "[lighting]\nsun_direction = [0.0, true, 0.0]\n",
     ["lighting.sun_direction", "expected a number", "True"]),
    ("nested list", "[lighting]\nsun_color = [1.0, [1.0], 1.0]\n", ["lighting.sun_color", "expected a number"]),
    ("list element out of range", "[lighting]\nsun_color = [1.0, 1.0, 11.0]\n",
     ["lighting.sun_color", "11.0 is out of range [0.0, 10.0]"]),
    ("number for a file name", "[video]\npath = 3\n", ["video.path", "expected a string", "3"]),
    ("number for a choice", "[lighting]\nmode = 2\n", ["lighting.mode", "expected a string"]),
    ("unknown choice", '[lighting]\nmode = "bright"\n',
     ["lighting.mode", "'bright' is not one of naive, mr360, underwater"]),
    ("choice in the wrong case", '[camera]\nprojection = "Equirect"\n',
     ["camera.projection", "'Equirect' is not one of perspective, equirect"]),
    ("date for a number", "[video]\nstart = 1979-05-27\n", ["video.start", "expected a number"]),
    ("value for a section", "fog = 3\n", ["fog", "expected a table of parameters"]),
    ("NUL in a file name", '[video]\npath = "a\\u0000b.png"\n', ["video.path", "expected a file name", "NUL"]),
    # unknown names
    ("unknown key", "[camera]\nroll = 3.0\n", ["camera.roll", "unknown parameter", "known ones:", "fov"]),
    ("unknown key of an object", '[[objects]]\nmodel = "a.glb"\ncolour = "red"\n',
     ["objects[0].colour", "unknown parameter"]),
    ("unknown section", "[lights]\nx = 1\n", ["unknown section [lights]", "known:", "lighting"]),
    ("unknown top-level key", "width = 640\n", ["unknown section [width]"]),
    ("misspelt section", "[Camera]\nfov = 60.0\n", ["unknown section [Camera]"]),
    # not finite
    ("nan", "[fog]\nend = nan\n", ["fog.end", "expected a finite number", "nan"]),
    ("inf", "[water]\ndepth = inf\n", ["water.depth", "expected a finite number", "inf"]),
    ("-inf", "[camera]\nyaw = -inf\n", ["camera.yaw", "expected a finite number", "-inf"]),
    ("nan for an integer", "[particles]\ncount = nan\n", ["particles.count", "expected an integer", "nan"]),
    ("nan in a list", '[[objects]]\nmodel = "a.glb"\nposition = [0.0, nan, -2.0]\n',
     ["objects[0].position", "expected a finite number", "nan"]),
    ("integer beyond the float range", f"[fog]\nend = {HUGE}\n", ["fog.end", "expected a finite number"]),
    ("huge integer", f"[output]\nwidth = {HUGE}\n", ["output.width", "is out of range [16, 8192]"]),
    # negative (or zero) where only positive values make sense
    ("negative fog.end", "[fog]\nend = -5.0\n", ["fog.end", "-5.0 is out of range [0.01, 1000.0]"]),
    ("negative output.width", "[output]\nwidth = -1280\n", ["output.width", "-1280 is out of range [16, 8192]"]),
    ("zero output.height", "[output]\nheight = 0\n", ["output.height", "0 is out of range [16, 8192]"]),
    ("negative water.depth", "[water]\ndepth = -3\n", ["water.depth", "-3.0 is out of range [0.1, 1000.0]"]),
    ("negative particles.count", "[particles]\ncount = -10\n",
     ["particles.count", "-10 is out of range [0, 100000]"]),
    ("zero particles.size", "[particles]\nsize = 0.0\n", ["particles.size", "0.0 is out of range"]),
    ("zero output.fps", "[output]\nfps = 0\n", ["output.fps", "0.0 is out of range [1.0, 240.0]"]),
    ("zero godrays.steps", "[godrays]\nsteps = 0\n", ["godrays.steps", "0 is out of range [1, 256]"]),
    ("negative object scale", '[[objects]]\nmodel = "a.glb"\nscale = -1.0\n',
     ["objects[0].scale", "-1.0 is out of range"]),
    ("negative swim extent", '[[objects]]\nmodel = "a.glb"\nswim_extent = [1.0, -0.4, 0.6]\n',
     ["objects[0].swim_extent", "-0.4 is out of range"]),
    ("negative video.start", "[video]\nstart = -1.0\n", ["video.start", "-1.0 is out of range"]),
    ("white point of 1", "[lighting]\nitm_max_luminance = 1.0\n",
     ["lighting.itm_max_luminance", "1.0 is out of range [1.01, 1000.0]"]),
    # checks across fields
    ("fog.end < fog.start", "[fog]\nstart = 20.0\nend = 10.0\n",
     ["fog.end", "10.0 must be greater than fog.start (20.0)"]),
    ("fog.end = fog.start", "[fog]\nstart = 5.0\nend = 5.0\n", ["fog.end", "must be greater than fog.start"]),
    ("fog.start beyond the default end", "[fog]\nstart = 50.0\n",
     ["fog.end", "12.0 must be greater than fog.start (50.0)"]),
    ("odd width", "[output]\nwidth = 641\nheight = 360\n", ["output.width/height", "641x360 must be even"]),
    ("equirect not 2:1", '[camera]\nprojection = "equirect"\n[output]\nwidth = 1280\nheight = 720\n',
     ["output.width/height", "1280x720 is not 2:1"]),
    ("equirect left-right not 4:1",
     '[camera]\nprojection = "equirect"\nstereo = "left-right"\n[output]\nwidth = 2048\nheight = 1024\n',
     ["output.width/height", "is not 4:1"]),
    # files that are not TOML scenes
    ("TOML syntax", "[camera\nfov = 3\n", ["not a valid TOML scene file", "line 1"]),
    ("value without a key", "[fog]\n= 3\n", ["not a valid TOML scene file", "line 2"]),
    ("duplicate key", "[fog]\nend = 20.0\nend = 30.0\n", ["not a valid TOML scene file", "line 3"]),
    ("Windows path in a basic string", '[video]\npath = "C:\\Users\\fish.png"\n',
     ["not a valid TOML scene file", "line 2"]),
    ("UTF-16", "[fog]\nend = 20.0\n".encode("utf-16"), ["not a valid TOML scene file", "expected UTF-8",
                                                         "UTF-16"]),
    ("Latin-1", '[video]\npath = "caf\xe9.png"\n'.encode("latin-1"),
     ["not a valid TOML scene file", "expected UTF-8", "byte 19 (line 2)"]),
    ("binary", bytes(range(256)), ["not a valid TOML scene file"]),
    ("BOM then a bad value", "\ufeff[fog]\nend = -1.0\n", ["fog.end", "-1.0 is out of range"]),
    # objects
    ("object without a model", "[[objects]]\nposition = [0.0, 0.0, -2.0]\n",
     ["objects[0].model", "every object needs a model file"]),
    ("object with an empty model", '[[objects]]\nmodel = ""\n', ["objects[0].model", "every object needs a model"]),
    ("second object without a model", '[[objects]]\nmodel = "a.glb"\n[[objects]]\nscale = 2.0\n',
     ["objects[1].model", "every object needs a model file"]),
    ("objects entry not a table", "objects = [1, 2]\n", ["objects[0]", "expected a table of parameters, got 1"]),
    ("objects entry a string", 'objects = ["fish.glb"]\n', ["objects[0]", "expected a table", "'fish.glb'"]),
    ("objects as one table", '[objects]\nmodel = "a.glb"\n', ["objects must be an array of tables ([[objects]])"]),
    # the scene is valid, its files are not
    ("empty file", "", ["video.path", "the scene has no video"]),
    ("comments only", "# nothing here\n\n", ["video.path", "the scene has no video"]),
    ("empty video path", '[video]\npath = ""\n', ["video.path", "the scene has no video"]),
    ("missing video", '[video]\npath = "nope.mp4"\n', ["nope.mp4", "no such file"]),
    ("missing model", '[video]\npath = "{video}"\n[[objects]]\nmodel = "nope.glb"\n',
     ["nope.glb", "no such model file"]),
]

#: Errors raised after the scene has loaded, by the video reader or the model loader: today they
#: name the missing file but neither the scene file nor the key (see the xfail test below).
LATE = {"empty file", "comments only", "empty video path", "missing video", "missing model"}


def equirect_png(path):
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(30, 200, (64, 128, 3), dtype=np.uint8)).save(path)
    return path


def write_scene(tmp_path, text):
    scene = tmp_path / "scene.toml"
    if isinstance(text, str):
        text = text.replace("{video}", str(equirect_png(tmp_path / "env.png")))
        scene.write_bytes(text.encode("utf-8"))
    else:
        scene.write_bytes(text)
    return scene


#: Cases about the file's own output size: run without --size, which would replace it (the flags are
#: applied before the checks across fields, so a file's size can be fixed on the command line).
OWN_SIZE = {"odd width", "equirect not 2:1", "equirect left-right not 4:1"}


def still(scene, out, capsys, size=True):
    code = main(["still", str(scene), "-o", str(out)] + (["--size", "160x90"] if size else []))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def check_one_line(code, stdout, err, out, expected):
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, f"exit {code}, stderr {err!r}"
    assert "Traceback" not in err, err
    assert len(lines) == 1 and lines[0].startswith("uwmr: error: "), err
    assert stdout == "", stdout
    for text in expected:
        assert text in lines[0], f"{lines[0]!r} does not mention {text!r}"
    assert not out.exists(), f"left {out}"
    assert not list(out.parent.glob("*.part*")), "left a partial file"
    return lines[0]


@pytest.mark.parametrize("name, text, expected", CASES, ids=[c[0] for c in CASES])
def test_bad_scene_file_fails_in_one_line(tmp_path, capsys, name, text, expected):
    scene = write_scene(tmp_path, text)
    out = tmp_path / "out.png"
    code, stdout, err = still(scene, out, capsys, size=name not in OWN_SIZE)
    line = check_one_line(code, stdout, err, out, expected)
    if name not in LATE:
        assert line.startswith(f"uwmr: error: {scene}: "), line
        assert line.count(str(scene)) == 1, line  # named once, not "FILE: FILE: ..."


@pytest.mark.parametrize("name", sorted(LATE))
def test_errors_after_loading_name_the_scene_file_and_key(tmp_path, capsys, name):
    text, expected = next(c[1:] for c in CASES if c[0] == name)
    scene = write_scene(tmp_path, text)
    out = tmp_path / "out.png"
    code, stdout, err = still(scene, out, capsys)
    key = "objects[0].model" if "model" in name else "video.path"
    check_one_line(code, stdout, err, out, [str(scene), key])


def test_size_flag_fixes_an_equirect_scene_file(tmp_path, capsys):
    scene = write_scene(tmp_path, '[video]\npath = "env.png"\n[camera]\nprojection = "equirect"\n')
    equirect_png(tmp_path / "env.png")
    out = tmp_path / "eq.png"
    assert main(["still", str(scene), "-o", str(out), "--size", "256x128"]) == 0, capsys.readouterr().err
    assert out.stat().st_size > 0


def test_bom_scene_is_read(tmp_path):
    from uwmr.scene import load_scene
    scene = write_scene(tmp_path, "\ufeff[fog]\nend = 30.0\n")
    assert load_scene(scene).fog.end == 30.0


def test_scene_path_is_a_folder(tmp_path, capsys):
    out = tmp_path / "out.png"
    code, stdout, err = still(tmp_path, out, capsys)
    check_one_line(code, stdout, err, out, [str(tmp_path), "is a folder, expected a TOML scene file"])


def test_unreadable_scene_file(tmp_path, capsys, monkeypatch):
    from pathlib import Path
    scene = write_scene(tmp_path, "[fog]\nend = 30.0\n")

    def refuse(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", refuse)
    out = tmp_path / "out.png"
    code, stdout, err = still(scene, out, capsys)
    check_one_line(code, stdout, err, out, [str(scene), "cannot read the scene file",
                                                   "Permission denied"])


@pytest.mark.parametrize("name", ["TOML syntax", "UTF-16", "nan", "integer beyond the float range",
                                  "object without a model"])
def test_bad_scene_in_a_real_process(tmp_path, name):
    """As a user runs it: a subprocess, so nothing (a warning, a traceback) hides in the capture."""
    text, expected = next(c[1:] for c in CASES if c[0] == name)
    scene = write_scene(tmp_path, text)
    out = tmp_path / "out.png"
    p = subprocess.run([sys.executable, "-m", "uwmr", "still", str(scene), "-o", str(out), "--size",
                        "160x90"], capture_output=True, text=True, timeout=120)
    check_one_line(p.returncode, p.stdout, p.stderr, out, [str(scene)] + expected)
