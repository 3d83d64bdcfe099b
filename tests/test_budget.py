"""The software-renderer budget (output.quality) and the caustic map's update rate."""

from uwmr import api
from uwmr.render.budget import SOFTWARE_BUDGET, budgeted, is_software
from uwmr.render.pipeline import Renderer
from uwmr.scene import apply_override


def test_budget_caps_costly_passes_and_never_raises_a_value():
    scene = api.demo_scene()
    assert budgeted(scene, software=False) is scene            # auto on a GPU: as written
    apply_override(scene, "caustics.grid=64")                  # the user's cheaper value stays
    cheap = budgeted(scene, software=True)
    assert cheap is not scene and cheap.caustics.grid == 64
    for section, key, cap in SOFTWARE_BUDGET:
        assert getattr(getattr(cheap, section), key) <= cap
    assert cheap.water.resolution == 128 and cheap.lighting.shadow_map_size == 1024
    assert cheap.caustics.update_every == 2
    assert not cheap.lighting.soft_shadows and not cheap.godrays.bilateral
    assert scene.water.resolution == 256                       # the user's scene is not touched
    apply_override(scene, 'output.quality="full"')
    assert budgeted(scene, software=True) is scene
    apply_override(scene, 'output.quality="fast"')
    assert budgeted(scene, software=False).caustics.update_every == 2


def test_software_renderer_names():
    assert is_software("llvmpipe (LLVM 15.0.6, 256 bits)") and is_software("softpipe")
    assert not is_software("NVIDIA H100 80GB HBM3/PCIe/SSE2")


def test_caustic_map_updates_every_n_frames(ctx):
    scene = api.build_scene(size="160x90")
    apply_override(scene, "caustics.update_every=3")
    apply_override(scene, 'output.quality="full"')
    with api.open_video(scene) as src:
        image = src.frame_at(0.0)
    r = Renderer(ctx, scene)
    calls = []
    original = r.water.draw
    r.water.draw = lambda water, t: (calls.append(round(t * 30)), original(water, t))[1]
    try:
        for i in range(7):
            r.render(image, i / 30, i)
        assert calls == [0, 3, 6]
        # A change shows at once, with the water of the frame's slot (frames 6, 7, 8 share frame
        # 6's): the water is a function of the frame's time, whatever came before.
        apply_override(scene, "water.amplitude=2")
        r.render(image, 7 / 30, 7)
        assert calls[-1] == 6
        r.render(image, 0.0, 8)                               # going back in time renders again
        assert calls[-1] == 0
    finally:
        r.release()
    # A renderer that starts inside a slot (a chunk of a split render) draws the slot's water.
    r = Renderer(ctx, scene)
    fresh = r.water.draw
    r.water.draw = lambda water, t: (calls.append(round(t * 30)), fresh(water, t))[1]
    try:
        calls.clear()
        for i in range(4, 8):
            r.render(image, i / 30, i)
        assert calls == [3, 6]
    finally:
        r.release()


def test_the_budget_is_applied_when_the_scene_changes_not_each_frame(ctx):
    """The renderer keeps the user's scene (no swap during a frame) and makes its budgeted copy
    again only when a value changes."""
    scene = api.build_scene(size="160x90")
    apply_override(scene, 'output.quality="fast"')
    with api.open_video(scene) as src:
        image = src.frame_at(0.0)
    r = Renderer(ctx, scene)
    seen = []
    r.options.pose_hook = lambda i, obj, pose, t: (seen.append(r.scene), pose)[1]
    try:
        r.render(image, 0.0, 0)
        first = r.last_frame.scene
        r.render(image, 1 / 30, 1)
        assert r.last_frame.scene is first                   # the same copy: nothing changed
        assert first is not scene and first.water.resolution == 128
        assert seen and all(s is scene for s in seen)        # the user's scene, never swapped
        apply_override(scene, "water.resolution=64")
        r.render(image, 2 / 30, 2)
        assert r.last_frame.scene is not first and r.last_frame.scene.water.resolution == 64
        assert r.water.resolution == 64
    finally:
        r.release()
