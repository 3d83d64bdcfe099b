"""The parameter schema: TOML scene files, --set overrides and their checks."""

from pathlib import Path

import pytest

from uwmr.errors import InputError, ParameterError
from uwmr.scene import SECTIONS, apply_override, describe, dump_scene, load_scene, scene_from_dict

SCENE_EXAMPLE = '''
[video]
path = "coral.jpg"
layout = "top-bottom"
loop = true
[camera]
yaw = 0.0
pitch = 0.0
fov = 90.0
projection = "perspective"
[lighting]
mode = "underwater"
ambient_intensity = 1.0
detect_sun = true
sun_intensity = 1.0
sun_color = [1.0, 1.0, 1.0]
sun_direction = [0.0, 1.0, 0.0]
shadows = true
ground_height = -1.5
itm = true
[output]
width = 1280
height = 720
fps = 30
exposure = 1.0
tonemap = "none"
[[objects]]
model = "fish.glb"
position = [0.0, 0.0, -2.0]
rotation = [0.0, 90.0, 0.0]
scale = 1.0
animation = "none"
'''


def test_design_example_scene_loads_with_every_name(tmp_path):
    f = tmp_path / "scene.toml"
    f.write_text(SCENE_EXAMPLE)
    s = load_scene(f)
    assert s.video.layout == "top-bottom" and s.camera.fov == 90.0
    assert s.lighting.sun_direction == [0.0, 1.0, 0.0] and s.lighting.ground_height == -1.5
    assert s.output.fps == 30.0 and isinstance(s.output.fps, float)
    assert s.objects[0].rotation == [0.0, 90.0, 0.0]
    assert s.resolve(s.objects[0].model) == tmp_path / "fish.glb"


def test_design_section_names_exist():
    names = {(sec, name) for sec, name, _, _ in describe()}
    for sec, keys in {"fog": "enabled start end darken overexposure",
                      "water": "depth amplitude wavelength steepness speed direction alignment",
                      "caustics": "enabled intensity resolution grid",
                      "godrays": "enabled intensity phase_g steps distance scale",
                      "particles": "enabled count size speed lifetime"}.items():
        for k in keys.split():
            assert (sec, k) in names, f"{sec}.{k} missing from the schema"


def test_every_parameter_has_a_doc():
    for sec, name, default, meta in describe():
        assert meta["doc"], f"{sec}.{name} has no doc"


def test_dump_and_load_round_trip(tmp_path):
    s = scene_from_dict({"objects": [{"model": "a.glb", "animation": "swim"}], "fog": {"end": 30.0}})
    f = tmp_path / "s.toml"
    f.write_text(dump_scene(s))
    back = load_scene(f)
    assert back.to_dict() == s.to_dict()


@pytest.mark.parametrize("text, check", [
    ("lighting.ambient_intensity=1.5", lambda s: s.lighting.ambient_intensity == 1.5),
    ("lighting.sun_direction=[0,1,0]", lambda s: s.lighting.sun_direction == [0.0, 1.0, 0.0]),
    ("lighting.detect_sun=false", lambda s: s.lighting.detect_sun is False),
    ('lighting.mode="naive"', lambda s: s.lighting.mode == "naive"),
    ("lighting.mode=mr360", lambda s: s.lighting.mode == "mr360"),
    ("output.width=640", lambda s: s.output.width == 640),
    ("objects.0.scale=2", lambda s: s.objects[0].scale == 2.0),
])
def test_set_overrides_parse_toml_values(text, check):
    s = scene_from_dict({"objects": [{"model": "a.glb"}]})
    apply_override(s, text)
    assert check(s)


@pytest.mark.parametrize("text, message", [
    ("lighting.nope=1", r"lighting\.nope: unknown parameter"),
    ("nosection.key=1", r"nosection\.key: unknown parameter"),
    ("lighting.ambient_intensity=-1", r"lighting\.ambient_intensity: -1\.0 is out of range \[0\.0, 10\.0\]"),
    ("lighting.ambient_intensity=nan", r"lighting\.ambient_intensity: expected a finite number"),
    ("lighting.detect_sun=3", r"lighting\.detect_sun: expected true or false"),
    ("output.width=12.5", r"output\.width: expected an integer"),
    ("output.width=641", r"must be even"),
    ("lighting.sun_color=[1,1]", r"lighting\.sun_color: expected a list of 3 numbers"),
    ("lighting.mode=fancy", r"lighting\.mode: 'fancy' is not one of naive, mr360, underwater"),
    ("fog.end=1", r"fog\.end: 1\.0 must be greater than fog\.start"),
    ("objects.3.scale=1", r"objects\.3\.scale: the scene has 1 objects"),
    ("justtext", r"expected section\.key=value"),
])
def test_bad_overrides_name_the_parameter(text, message):
    s = scene_from_dict({"objects": [{"model": "a.glb"}]})
    with pytest.raises(ParameterError, match=message):
        apply_override(s, text)


@pytest.mark.parametrize("toml, message", [
    ("[lighting]\nambient_intensity = \"high\"\n", r"lighting\.ambient_intensity: expected a number"),
    ("[lights]\nx = 1\n", r"unknown section \[lights\]"),
    ("[camera]\nroll = 3.0\n", r"camera\.roll: unknown parameter"),
    ("[[objects]]\nposition = [0, 0, -2]\n", r"objects\[0\]\.model: every object needs a model"),
    ("[camera\nfov = 3", r"not a valid TOML scene file"),
])
def test_bad_scene_files_name_the_key(tmp_path, toml, message):
    f = tmp_path / "bad.toml"
    f.write_text(toml)
    with pytest.raises((ParameterError, InputError), match=message) as err:
        load_scene(f)
    assert str(f) in str(err.value)


def test_missing_scene_file():
    with pytest.raises(InputError, match="no such scene file"):
        load_scene(Path("/nonexistent/scene.toml"))


def test_sections_match_design():
    assert set(SECTIONS) | {"objects"} == {"video", "camera", "lighting", "fog", "water", "caustics",
                                           "godrays", "particles", "objects", "output", "camera_match"}
