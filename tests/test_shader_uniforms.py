"""Shaders: a uniform name no shader declares fails loudly in the tests; fog is one chunk."""

from importlib import resources

import pytest

from uwmr.gl import shaders
from uwmr.gl.utils import set_uniform, strict_uniforms


def test_the_suite_runs_with_strict_uniforms():
    assert strict_uniforms()


def test_a_misspelt_uniform_raises_and_a_compiled_out_one_is_skipped(ctx):
    prog = shaders.program(ctx, "fullscreen.vert", "output.frag", {"GODRAYS_ON": 0, "SPLIT_ON": 0,
                                                                   "ENCODE_SRGB": 1, "GODRAYS_BILATERAL": 1})
    try:
        assert "u_split" not in prog          # declared, but the SPLIT_ON 0 variant does not use it
        set_uniform(prog, "u_split", 0.5)     # skipped: not a typo
        set_uniform(prog, "u_exposure", 1.0)  # used: set
        with pytest.raises(KeyError, match="u_exposre"):
            set_uniform(prog, "u_exposre", 1.0)
    finally:
        prog.release()


def test_fog_is_one_chunk_included_by_the_background_and_object_shaders():
    for name in ("background.frag", "object.frag"):
        src = shaders.compose(name)
        assert src.count("uniform vec2 u_fog_range;") == 1, name
        assert "float fog_amount(float dist)" in src, name
    shader_dir = resources.files("uwmr").joinpath("shaders")
    own = [p.name for p in shader_dir.iterdir() if p.name.endswith((".frag", ".vert"))
           and "u_fog_range" in p.read_text() and "#include \"lib/fog.glsl\"" not in p.read_text()]
    assert not own, f"{own} declare the fog uniforms themselves instead of including lib/fog.glsl"
