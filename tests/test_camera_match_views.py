"""Camera matching in every view the schedule draws: equirect mono and stereo, perspective stereo,
the viewer's split; the background untouched away from the objects, the eyes' grain independent."""

import numpy as np
import pytest
from scipy import ndimage

from .test_views_golden import _render, _scene

VIEWS = {
    "equirect_mono": ["camera.projection=equirect", "output.width=256", "output.height=128"],
    "equirect_tb": ["camera.projection=equirect", "camera.stereo=top-bottom", "output.width=256",
                    "output.height=256"],
    "perspective_lr": ["camera.stereo=left-right", "output.width=320", "output.height=90"],
    "perspective": ["output.width=320", "output.height=180"],
}


def _pair(ctx, sets, **options):
    base = ["lighting.mode=mr360", *sets]  # no particles: the background away from objects is exact
    off = _render(ctx, _scene(base), **options).astype(int)
    hidden = _render(ctx, _scene(base + [f"objects.{i}.visible=false" for i in range(4)]), **options).astype(int)
    on = _render(ctx, _scene(base + ["camera_match.mode=manual", "camera_match.noise=4",
                                     "camera_match.blur=1.5"]), **options).astype(int)
    return off, hidden, on


@pytest.mark.parametrize("view", list(VIEWS))
def test_only_the_objects_change(ctx, view):
    off, hidden, on = _pair(ctx, VIEWS[view])
    objects = np.abs(off - hidden).max(axis=2) > 0
    changed = np.abs(on - off).max(axis=2) > 0
    assert changed.sum() > 0.3 * objects.sum()
    assert not (changed & ~ndimage.binary_dilation(objects, iterations=12)).any()


def test_viewer_split_keeps_the_video_left_of_it(ctx):
    off, hidden, on = _pair(ctx, VIEWS["perspective"], split=0.5)
    left = slice(0, 150)
    assert np.array_equal(on[:, left], hidden[:, left])


def test_stereo_eyes_get_independent_grain(ctx):
    sets = VIEWS["equirect_tb"] + ["lighting.mode=mr360", "output.width=512", "output.height=512"]
    off = _render(ctx, _scene(sets)).astype(float)
    # Blur 0 leaves only the grain (the cube faces' own resampling is taken off, nothing added).
    on = _render(ctx, _scene(sets + ["camera_match.mode=manual", "camera_match.noise=6",
                                     "camera_match.blur=0"])).astype(float)
    g = (on - off).mean(axis=2)
    h = g.shape[0] // 2
    top, bottom = g[:h], g[h:]
    both = (np.abs(top) > 0) & (np.abs(bottom) > 0)
    assert both.sum() > 200
    assert abs(np.corrcoef(top[both], bottom[both])[0, 1]) < 0.2


def test_perspective_stereo_eyes_get_independent_grain(ctx):
    """A perspective stereo pair (the headset's eyes, the side-by-side preview): each eye is its own
    target with the same pixel grid, and its grain is its own (keyed by the eye), not the other
    eye's pattern again. With the eyes 0 m apart both see the same directions at the same pixels,
    so only the eye's key can tell their grain apart (the same pattern correlates 1.0)."""
    sets = VIEWS["perspective_lr"] + ["lighting.mode=mr360", "output.width=640", "output.height=180",
                                      "camera.ipd=0", "camera_match.mode=manual", "camera_match.blur=0"]
    # The baseline is camera matching without grain: the layer's compositing is the same in both.
    clean = _render(ctx, _scene(sets + ["camera_match.noise=0"])).astype(float)
    on = _render(ctx, _scene(sets + ["camera_match.noise=6"])).astype(float)
    g = (on - clean).mean(axis=2)
    w = g.shape[1] // 2
    left, right = g[:, :w], g[:, w:]
    both = (np.abs(left) > 0) & (np.abs(right) > 0)
    assert both.sum() > 200
    assert abs(np.corrcoef(left[both], right[both])[0, 1]) < 0.2


@pytest.mark.parametrize("view", ["equirect_tb", "perspective_lr"])
def test_the_objects_rectangle_loses_nothing(ctx, monkeypatch, view):
    """The passes run only over the objects' bounding rectangle: the same image as over the whole eye."""
    from uwmr.render import camera_match as cm
    sets = ["lighting.mode=underwater", "camera_match.mode=manual", "camera_match.noise=4",
            "camera_match.blur=2", *VIEWS[view]]
    a = _render(ctx, _scene(sets))
    monkeypatch.setattr(cm, "perspective_rect", lambda spheres, camera, size, margin: (0, 0) + tuple(size))
    monkeypatch.setattr(cm, "equirect_rect", lambda spheres, vp, margin, ipd=0.0: tuple(vp))
    b = _render(ctx, _scene(sets))
    assert np.array_equal(a, b)
