"""The one pass list: every view runs the passes of ``schedule.PASSES`` in that order, the
per-frame ones once per frame however many cameras the view has."""

import pytest

from uwmr import api
from uwmr.render.pipeline import Renderer
from uwmr.render.schedule import PASSES
from uwmr.scene import apply_override, check_scene

VIEWS = {  # sets, then the render calls expected per pass (None: not run)
    "perspective": ([], dict(shadow=1, background=1, objects=1, particles=1, composite=0, output=1)),
    "perspective left-right": (['camera.stereo="left-right"'],
                               dict(shadow=1, background=2, objects=2, particles=2, composite=0, output=2)),
    "equirect mono": (['camera.projection="equirect"', "output.width=128", "output.height=64"],
                      dict(shadow=1, background=0, objects=6, particles=6, composite=1, output=1)),
    "equirect top-bottom": (['camera.projection="equirect"', 'camera.stereo="top-bottom"',
                             "output.width=128", "output.height=128"],
                            dict(shadow=1, background=0, objects=12, particles=12, composite=2, output=1)),
}


# The order of the design (ARCHITECTURE.md "A frame, pass by pass"), written out: the frame's
# passes once, then per surface its eyes' cameras (the six cube faces of an equirect eye), the eye's
# passes, the surface's. Perspective surfaces have a background pass; an equirect eye's composite
# draws the video instead.
FRAME = ["water", "caustics", "shadow"]
PERSPECTIVE_SURFACE = ["background", "objects", "particles", "camera_match", "godrays", "output"]
EQUIRECT_EYE = ["objects", "particles"] * 6 + ["composite", "camera_match"]
SEQUENCES = {
    "perspective": FRAME + PERSPECTIVE_SURFACE,
    "perspective left-right": FRAME + PERSPECTIVE_SURFACE * 2,
    "equirect mono": FRAME + EQUIRECT_EYE + ["godrays", "output"],
    "equirect top-bottom": FRAME + EQUIRECT_EYE * 2 + ["godrays", "output"],
}


@pytest.mark.parametrize("name", sorted(VIEWS))
def test_every_view_runs_the_one_pass_list_in_order(ctx, name):
    sets, want = VIEWS[name]
    scene = api.build_scene(mode="underwater", size="160x90")
    for s in sets:
        apply_override(scene, s, check=False)
    check_scene(scene)
    calls = []
    with api.open_video(scene) as src:
        r = Renderer(ctx, scene)
        try:
            for p in r.schedule.passes:
                p.render = (lambda f, name=p.name: lambda frame, targets: (calls.append(name),
                                                                           f(frame, targets))[1])(p.render)
            r.render(src.frame_at(1.0), 1.0)
        finally:
            r.release()
    for pass_name, n in want.items():
        assert calls.count(pass_name) == n, (pass_name, calls)
    assert calls.count("water") == calls.count("caustics") == 1  # the first frame draws the water
    first = sorted(set(calls), key=calls.index)
    assert first == [p for p in PASSES if p in first], first
    assert calls == SEQUENCES[name]  # the order itself, not only PASSES' own
