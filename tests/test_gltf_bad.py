"""Bad rigged glTF files and clip settings (issue 10 item 6): each is one line naming the file and
what is wrong — an error, or a warning saying what is used instead — and never a traceback."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import gltf_factory as gf  # noqa: E402
from test_bad_inputs import grey_png, run  # noqa: E402
from uwmr.model import load_model  # noqa: E402
from uwmr.model.pose import posed_primitives  # noqa: E402
from uwmr.model.rig import MAX_JOINTS  # noqa: E402


def _accessor(b, *path):
    """The accessor index at ``path`` in the builder's document, e.g. ("skins", 0, "inverseBindMatrices")."""
    node = b.doc
    for key in path:
        node = node[key]
    return node


def _weights_accessor(b):
    return b.doc["meshes"][0]["primitives"][0]["attributes"]["WEIGHTS_0"]


def _bad_skin_node(b):
    b.doc["skins"][0]["joints"][1] = 99


def _joint_past_skin(b):
    b.doc["skins"][0]["joints"] = b.doc["skins"][0]["joints"][:1]


def _too_many_joints(b):
    b.doc["skins"][0]["joints"] = [0] * (MAX_JOINTS + 1)
    del b.doc["skins"][0]["inverseBindMatrices"]


def _times_back(b):
    b.overwrite(_accessor(b, "animations", 0, "samplers", 0, "input"), np.array([1.0, 0.5], np.float32))


def _nan_keys(b):
    q = np.array([[0, 0, 0, 1], [0, 0, np.nan, 1]], np.float32)
    b.overwrite(_accessor(b, "animations", 0, "samplers", 0, "output"), q)


def _nan_ibm(b):
    m = np.tile(np.eye(4, dtype=np.float32).ravel(), (3, 1))
    m[1, 5] = np.inf
    b.overwrite(_accessor(b, "skins", 0, "inverseBindMatrices"), m)


REFUSED = [
    ("skin names a missing node", _bad_skin_node, ["skin 0", "names joint node 99, which does not exist"]),
    ("joint index past the skin", _joint_past_skin, ["refers to joint 1", "has 1 joints (indices 0..0)"]),
    ("more joints than the limit", _too_many_joints,
     [f"has {MAX_JOINTS + 1} joints; at most {MAX_JOINTS} joints per skin are supported"]),
    ("keyframe times that do not increase", _times_back,
     ["animation 'bend' sampler 0 has keyframe times that do not increase (time 1 is 0.5 s after 1 s)"]),
    ("NaN in keyframes", _nan_keys, ["animation 'bend' sampler 0 has NaN or infinite keyframe values"]),
    ("Inf in inverse bind matrices", _nan_ibm, ["NaN or infinite values in its inverse bind matrices"]),
]


def _quiet_load(path):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load_model(path)


def _cli(capsys, tmp_path, model, *extra):
    out = tmp_path / "out" / "o.png"
    out.parent.mkdir(exist_ok=True)
    code, stdout, err, notes = run(capsys, "still", "--video", grey_png(tmp_path / "p.png"), "--model", model,
                                   "-o", out, "--size", "64x36", *extra)
    assert "Traceback" not in stdout + err
    return code, err, notes, out


@pytest.mark.parametrize("name,damage,phrases", REFUSED, ids=[r[0] for r in REFUSED])
def test_bad_rig_is_one_line(capsys, tmp_path, name, damage, phrases):
    b, _ = gf.make_two_bone(np.uint8)
    damage(b)
    model = b.write(tmp_path / "fish.glb")
    code, err, _, out = _cli(capsys, tmp_path, model)
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith(f"uwmr: error: {model}: "), err
    for phrase in phrases:
        assert phrase in lines[0], f"{lines[0]!r} does not say {phrase!r}"
    assert not out.exists() and not list(out.parent.iterdir())


def test_all_zero_weights_keep_the_rest_position(capsys, tmp_path):
    b, _ = gf.make_two_bone(np.uint16)  # float weights
    acc = _weights_accessor(b)
    x = gf.strip()[0][:, 0]
    w1 = np.clip(x - 0.75, 0.0, 0.5) / 0.5
    w = np.stack([1 - w1, w1, 0 * x, 0 * x], axis=1).astype(np.float32)
    w[-2:] = 0.0  # the two vertices at the far end of the strip (on the bending bone) have no weights
    b.overwrite(acc, w)
    path = b.write(tmp_path / "fish.glb")
    code, err, notes, out = _cli(capsys, tmp_path, path)
    assert code == 0 and out.exists(), err
    assert notes == [f"{path}: 2 vertices of mesh 0 primitive 0 have all-zero skin weights; they keep their "
                     "rest position"]
    bent = posed_primitives(_quiet_load(path), 0, 0.9)[0][0]
    source = gf.strip()[0]
    np.testing.assert_allclose(bent[-2:], source[-2:], atol=1e-6)  # the strip's node is at the origin
    assert np.abs(bent[-4:-2] - source[-4:-2]).max() > 0.1  # their neighbours on bone 1 bend up


def test_channel_on_a_missing_node_is_ignored_with_a_warning(capsys, tmp_path):
    b, _ = gf.make_step_cubic()
    b.doc["animations"][0]["channels"][0]["target"]["node"] = 42
    path = b.write(tmp_path / "tri.gltf")
    code, err, notes, out = _cli(capsys, tmp_path, path)
    assert code == 0 and out.exists(), err
    assert notes == [f"{path}: animation 'move' channel 0 targets node 42, which does not exist (the file has "
                     "1 nodes); the channel is ignored"]
    assert [c.path for c in _quiet_load(path).rig.clips[0].channels] == ["rotation"]


@pytest.mark.parametrize("clip,phrase", [
    ("Nope", "objects[0].clip: 'Nope' is not a clip of fish.glb; its clips: 'bend'"),
    ("3", "objects[0].clip: clip index 3 is out of range; the model has 1 clip(s): 'bend'"),
])
def test_unknown_clip_lists_the_models_clips(capsys, tmp_path, clip, phrase):
    b, _ = gf.make_two_bone(np.uint8)
    path = b.write(tmp_path / "fish.glb")
    code, err, _, out = _cli(capsys, tmp_path, path, "--set", f"objects.0.clip={clip}")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0] == f"uwmr: error: {phrase}", err
    assert not out.exists()


def test_a_clip_on_a_static_model_is_refused(capsys, tmp_path):
    from uwmr.api import ASSETS
    model = ASSETS / "red_finned_fish" / "scene.gltf"
    code, err, _, _ = _cli(capsys, tmp_path, model, "--set", "objects.0.clip=Swim")
    assert code == 2 and err.strip() == ("uwmr: error: objects[0].clip: 'Swim' is not a clip of scene.gltf: "
                                         "it has no animation clips"), err
