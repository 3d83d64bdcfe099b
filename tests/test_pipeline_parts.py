"""Pieces of the pipeline that need no video: GL context errors, shader includes, swim paths."""

import numpy as np
import pytest

from uwmr.animation import SwimPath, euler_xyz, heading, object_pose
from uwmr.errors import GLUnavailableError
from uwmr.gl import shaders
from uwmr.scene import ObjectParams


def test_no_gl_names_the_packages(monkeypatch):
    import moderngl

    from uwmr.gl import context

    def fail(**kwargs):
        raise Exception("eglGetDisplay failed")

    monkeypatch.setattr(moderngl, "create_standalone_context", fail)
    with pytest.raises(GLUnavailableError, match=r"no OpenGL 4\.3 context \(eglGetDisplay failed\).*"
                                                 r"libegl1 libegl-mesa0 libgl1-mesa-dri"):
        context.create_context()


def test_shader_includes_expand_once_and_cycles_are_named(monkeypatch):
    files = {"a.glsl": '#include "lib/b.glsl"\n#include "lib/b.glsl"\nvoid main() {}\n',
             "lib/b.glsl": "float b;\n",
             "c.glsl": '#include "lib/d.glsl"\n', "lib/d.glsl": '#include "c.glsl"\n'}
    monkeypatch.setattr(shaders, "_read", lambda name: files[name])
    src = shaders.compose("a.glsl", {"USE_X": 1})
    assert src.startswith("#version 430 core\n#define USE_X 1\n")
    assert src.count("float b;") == 1
    with pytest.raises(ValueError, match=r"c\.glsl -> lib/d\.glsl -> c\.glsl"):
        shaders.compose("c.glsl")


def test_every_shipped_shader_compiles(ctx):
    for vert, frag in [("fullscreen.vert", "background.frag"), ("fullscreen.vert", "output.frag"),
                       ("fullscreen.vert", "downsample.frag"), ("object.vert", "object.frag"),
                       ("shadow.vert", "shadow.frag")]:
        shaders.program(ctx, vert, frag).release()
    # An equirect stereo eye's objects: tessellated (ODS 1), skinned and with vertex colours too.
    for flags in ({"ODS": 1}, {"ODS": 1, "SKINNED": 1, "VERTEX_COLORS": 1, "EMISSIVE_TEX": 1}):
        shaders.program(ctx, "object.vert", "object.frag", flags).release()
        shaders.program(ctx, "object.vert", "object.frag", {**flags, "TESS": 1},
                        ("object.tesc", "object.tese")).release()


def test_euler_xyz_applies_x_then_y_then_z():
    r = euler_xyz([90, 90, 0])
    # X first takes +Y to +Z, then Y takes +Z to +X.
    np.testing.assert_allclose(r @ [0, 1, 0], [1, 0, 0], atol=1e-12)


def test_swim_path_is_smooth_seeded_and_stays_in_its_volume():
    path = SwimPath(np.array([0.0, 0.0, -3.0]), np.array([1.0, 0.3, 0.5]), 0.3, seed=5)
    t = np.linspace(0, 120, 4001)
    pos = np.array([path.position(x) for x in t])
    assert np.all(np.abs(pos - path.center) <= path.extent + 1e-9)
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.diff(t)
    assert 0.1 < speed.mean() < 0.6                      # about the asked-for 0.3 m/s
    # velocity() is the derivative of position()
    np.testing.assert_allclose(path.velocity(10.0), (path.position(10.001) - path.position(9.999)) / 0.002,
                               rtol=1e-4, atol=1e-6)
    other = SwimPath(path.center, path.extent, 0.3, seed=6)
    assert np.linalg.norm(other.position(3.0) - path.position(3.0)) > 1e-3


def test_swimming_object_heads_along_its_velocity():
    obj = ObjectParams(model="x.glb", animation="swim", position=[0, 0, -3], swim_extent=[1, 0.1, 0.5],
                       seed=3)
    for t in (0.5, 4.0, 9.0):
        m = object_pose(obj, t).model_matrix
        fwd = m[:3, :3] @ [1.0, 0, 0]
        path = SwimPath(np.array(obj.position, float), np.array(obj.swim_extent), obj.swim_speed, 3 * 7919)
        v = path.velocity(t)
        assert np.dot(fwd / np.linalg.norm(fwd), v / np.linalg.norm(v)) > 0.8
    np.testing.assert_allclose(heading([0, 0, -1.0]) @ [1, 0, 0], [0, 0, -1], atol=1e-12)
