"""Every view the renderer draws, pinned by a golden each (issue 16: the one-schedule refactor).

The goldens were written by the renderer before its passes were put into one schedule; every view
must stay within one 8-bit level of them (a refactor moves no pixel, beyond floating-point order).
Small sizes, the demo scene in the underwater mode (every effect on), the rigged Quaternius fish in
one view, a stereo-packed source in another.
"""

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.api import ASSETS
from uwmr.render.pipeline import Renderer
from uwmr.scene import apply_override, check_scene, load_scene

#: One 8-bit level: the refactor's tolerance (pixels may not drift beyond floating-point order).
ATOL = 1

T = 1.0


def _scene(sets, base=None):
    scene = api.build_scene(mode="underwater") if base is None else load_scene(base)
    for text in sets:
        apply_override(scene, text, check=False)
    check_scene(scene)
    return scene


def _render(ctx, scene, packed=False, **options):
    with api.open_video(scene, packed=packed) as src:
        r = Renderer(ctx, scene, srgb_target=options.pop("srgb_target", True))
        try:
            if packed:
                r.options.packed_source = scene.video.layout
            for k, v in options.items():
                setattr(r.options, k, v)
            return r.render(src.frame_at(T), T)[..., :3]
        finally:
            r.release()


EQ = ['camera.projection="equirect"']
VIEWS = {
    "view_equirect_mono_256x128": EQ + ["output.width=256", "output.height=128"],
    "view_equirect_tb_256x256": EQ + ['camera.stereo="top-bottom"', "output.width=256",
                                      "output.height=256"],
    "view_equirect_lr_512x128": EQ + ['camera.stereo="left-right"', "output.width=512",
                                      "output.height=128"],
    "view_perspective_lr_320x180": ['camera.stereo="left-right"', "output.width=320",
                                    "output.height=180"],
    "view_perspective_tb_320x180": ['camera.stereo="top-bottom"', "output.width=320",
                                    "output.height=180"],
}


@pytest.mark.parametrize("name", sorted(VIEWS))
def test_view_matches_its_golden(ctx, golden, name):
    golden(name, _render(ctx, _scene(VIEWS[name])), atol=ATOL)


def test_rigged_fish_equirect_stereo_matches_its_golden(ctx, golden):
    scene = _scene(EQ + ['camera.stereo="left-right"', "output.width=512", "output.height=128"],
                   base=ASSETS / "animated_fish.toml")
    golden("view_fish_equirect_lr_512x128", _render(ctx, scene), atol=ATOL)


def test_rigged_fish_perspective_matches_its_golden(ctx, golden):
    scene = _scene(["output.width=320", "output.height=180"], base=ASSETS / "animated_fish.toml")
    golden("view_fish_perspective_320x180", _render(ctx, scene), atol=ATOL)


def test_stereo_source_equirect_matches_its_golden(ctx, golden, tmp_path):
    """A top-bottom stereo source: each eye's background from its own half of the frame."""
    coral = np.asarray(Image.open(ASSETS / "coral_top.jpg").convert("RGB").resize((256, 128)))
    right = np.roll(coral, 24, axis=1)[:, :, ::-1]  # a different right eye (shifted, colours swapped)
    Image.fromarray(np.concatenate([coral, right], axis=0)).save(tmp_path / "tb.png")
    scene = _scene(EQ + ['camera.stereo="top-bottom"', "output.width=256", "output.height=256",
                         f'video.path="{tmp_path / "tb.png"}"', 'video.layout="top-bottom"'])
    golden("view_stereo_source_equirect_tb_256x256", _render(ctx, scene, packed=True), atol=ATOL)


def test_viewer_split_matches_its_golden(ctx, golden):
    """The viewer's path: a plain RGBA8 target encoded in the shader, the before/after split."""
    scene = _scene(["output.width=320", "output.height=180"])
    golden("view_viewer_split_320x180", _render(ctx, scene, srgb_target=False, split=0.4), atol=ATOL)
