"""``uwmr still`` of a headset eye (camera.fov_angles, camera.position, camera.orientation), no
runtime needed: the background is the numpy lookup through that pose and asymmetric field of
view, and an object sits where the eye's projection puts it."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.errors import ParameterError
from uwmr.scene import apply_override
from uwmr.xr.views import EyeView

from .xr_util import ROOT, equirect_lookup, stereo_panorama

FISH = ROOT / "src" / "uwmr" / "assets" / "quaternius" / "Clownfish.glb"
FOV = (-0.9, 0.6, 0.5, -0.8)                   # strongly off-centre: left and down wider
Q = (0.08, -0.25, 0.05, 0.96)                  # turned left, tilted a little


def eye_scene(photo, fov=FOV, q=Q, position=(0.0, 0.0, 0.0), layout="mono", eye="left", model=True):
    sets = [f"camera.fov_angles={list(fov)}", f"camera.orientation={list(q)}",
            f"camera.position={list(position)}", "lighting.mode=mr360", "lighting.shadows=false",
            f"video.layout={layout}", f"video.eye={eye}",
            "camera_match.mode=off"]  # the geometry as drawn; camera matching has its own tests
    if model:  # 1.2 m ahead of the eye's frustum centre, a little left and down
        d = EyeView(position, q, fov).directions(5, 5)[3, 1]
        sets.append(f"objects.0.position={[round(float(v), 4) for v in np.asarray(position) + 1.2 * d]}")
    scene = api.build_scene(None, photo, [FISH] if model else [], sets, size="192x128")
    if not model:
        scene.objects = []  # not the demo's fish either
    return scene


@pytest.fixture(scope="module")
def photo(tmp_path_factory):
    path = tmp_path_factory.mktemp("still") / "pano.png"
    image = stereo_panorama(path)
    return path, image


def test_an_eyes_still_is_the_lookup_through_its_pose_and_asymmetric_fov(ctx, photo):
    path, image = photo
    mono = image[: image.shape[0] // 2]
    mono_path = path.with_name("mono.png")
    Image.fromarray(mono).save(mono_path)
    still = api.render_still(eye_scene(mono_path, model=False), None, ctx=ctx)[..., :3].astype(int)
    eye = EyeView((0, 0, 0), Q, FOV)
    want = equirect_lookup(mono, eye.directions(192, 128))
    assert np.abs(still - want).mean() <= 3.0  # the bound; the mip chain blurs a little
    # The same image through the symmetric yaw/pitch camera differs: the angles are used.
    flat = api.render_still(api.build_scene(None, mono_path, [], ["lighting.mode=mr360"], size="192x128"),
                            None, ctx=ctx)[..., :3].astype(int)
    assert np.abs(flat - want).mean() > 15


def test_the_object_sits_where_the_eyes_projection_puts_it(ctx, photo):
    """camera.position moves the eye: the fish's image moves by the parallax the projection gives."""
    from uwmr.animation import object_pose
    from uwmr.model import load_model
    path, image = photo
    bounds = load_model(FISH, textures=False).bounds
    centres = []
    placed = eye_scene(path).objects[0].position  # the fish stays where it is for both eyes
    for position in ((0.0, 0.0, 0.0), (0.15, 0.1, 0.0)):
        scene = eye_scene(path, position=position, layout="top-bottom")
        scene.objects[0].position = list(placed)
        still = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
        bare = api.render_still(eye_scene(path, position=position, layout="top-bottom", model=False),
                                None, ctx=ctx)[..., :3].astype(int)
        ys, xs = np.nonzero(np.abs(still - bare).max(-1) > 12)
        assert len(xs) > 100
        eye = EyeView(position, Q, FOV)
        centre = object_pose(scene.objects[0], 0.0, 0, bounds).position
        want = eye.project([centre], 192, 128)[0]
        assert abs(xs.mean() - want[0]) < 3 and abs(ys.mean() - want[1]) < 3, (xs.mean(), ys.mean(), want)
        centres.append((xs.mean(), ys.mean()))
    # Moving the eye right and up moves the fish left and down in the image.
    assert centres[1][0] < centres[0][0] - 5 and centres[1][1] > centres[0][1] + 3


def test_a_stereo_sources_eye_gets_its_half(ctx, photo):
    path, image = photo
    h = image.shape[0] // 2
    eye = EyeView((0, 0, 0), Q, FOV)
    for name, half in (("left", image[:h]), ("right", image[h:])):
        still = api.render_still(eye_scene(path, layout="top-bottom", eye=name, model=False), None,
                                 ctx=ctx)[..., :3].astype(int)
        assert np.abs(still - equirect_lookup(half, eye.directions(192, 128))).mean() <= 3.0


@pytest.mark.parametrize("value, needle", [
    ("[0.5, -0.5, 0.5, -0.5]", "needs left < right and down < up"),
    ("[-0.5, 0.5, -0.5, 0.5]", "needs left < right and down < up"),
    ("[-0.5, 0.5, 0.5]", "expected a list of 4 numbers"),
    ("[-2.0, 0.5, 0.5, -0.5]", "out of range"),
])
def test_bad_fov_angles_are_one_line(value, needle):
    scene = api.build_scene(None, None, [], [])
    with pytest.raises(ParameterError, match=needle) as info:
        apply_override(scene, f"camera.fov_angles={value}")
    assert str(info.value).startswith("camera.fov_angles") and "\n" not in str(info.value)


def test_the_per_frame_work_is_done_once_for_both_eyes(ctx):
    """draw_eyes: one upload, one analysis and one run of each per-frame pass (water, caustic
    map, shadow map) for the two eyes; the per-camera and per-surface passes once per eye."""
    from collections import Counter

    from uwmr.render.eyes import draw_eyes
    from uwmr.xr.swapchain import EyeRect
    scene = api.demo_scene()
    scene.video.path = str(ROOT / "src" / "uwmr" / "assets" / "coral_top.jpg")
    renderer = api.make_renderer(ctx, scene)
    calls = Counter()

    def counted(name, fn):
        def wrapper(*a, **k):
            calls[name] += 1
            return fn(*a, **k)
        return wrapper
    for p in renderer.schedule.passes:
        p.render = counted(p.name, p.render)
    renderer.upload = counted("upload", renderer.upload)
    renderer.analysis.analysis_image = counted("analysis", renderer.analysis.analysis_image)
    tex = ctx.texture((128, 64), 4)
    fbo = ctx.framebuffer([tex])
    eyes = [EyeView((-0.032, 0, 0), (0, 0, 0, 1), (-0.7, 0.7, 0.6, -0.6)),
            EyeView((0.032, 0, 0), (0, 0, 0, 1), (-0.7, 0.7, 0.6, -0.6))]
    from uwmr.video import VideoSource
    with VideoSource(scene.video.path) as src:
        image = src.frame_at(0.0)
    try:
        draw_eyes(renderer, image, 0.0, 0, eyes, fbo, [EyeRect(0, 0, 64, 64), EyeRect(64, 0, 64, 64)])
    finally:
        renderer.release()
    assert calls["upload"] == 1 and calls["analysis"] == 1
    assert calls["water"] == calls["caustics"] == calls["shadow"] == 1
    assert calls["background"] == calls["objects"] == calls["output"] == 2
    out = np.frombuffer(fbo.read(components=3), np.uint8).reshape(64, 128, 3)
    assert out[:, :64].std() > 5 and np.abs(out[:, :64].astype(int) - out[:, 64:]).max() > 0
    fbo.release()
    tex.release()
