"""An animated model in the rendered images (issue 10): its silhouette, its ground shadow and its
image in both eyes of an equirect stereo export follow the posed mesh of the numpy reference, and
change between two times of its clip."""

from __future__ import annotations

import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from PIL import Image, ImageDraw

sys.path.insert(0, str(Path(__file__).parent))
import gltf_factory as gf  # noqa: E402
from uwmr import api  # noqa: E402
from uwmr.model import load_model  # noqa: E402
from uwmr.model.pose import posed_primitives  # noqa: E402
from uwmr.render.camera import Camera  # noqa: E402
from uwmr.scene import scene_from_dict  # noqa: E402

W, H = 240, 136


@pytest.fixture(scope="module")
def strip_model(tmp_path_factory):
    folder = tmp_path_factory.mktemp("anim")
    builder, _ = gf.make_two_bone(np.uint16)
    path = builder.write(folder / "strip.glb")
    Image.new("RGB", (128, 64), (110, 110, 110)).save(folder / "grey.png")
    return path, folder / "grey.png"


def _scene(model, video, position, **extra):
    data = {"video": {"path": str(video)},
            "camera": {"yaw": 0.0, "pitch": 0.0, "fov": 60.0},
            "lighting": {"mode": "mr360", "detect_sun": False, "sun_direction": [0.0, 1.0, 0.0],
                         "manual_sun_irradiance": 2.0},
            "output": {"width": W, "height": H, "quality": "full"},
            # the clean silhouette (camera matching's blur: tests/test_camera_match_*)
            "camera_match": {"mode": "off"},
            "objects": [{"model": str(model), "position": list(position), "rotation": [0.0, 0.0, 0.0]}]}
    for key, value in extra.items():
        section, name = key.split("__")
        data.setdefault(section, {})[name] = value
    return scene_from_dict(data)


def _world_triangles(scene, t):
    """The posed triangles (m, 3, 3) in world space of object 0 of ``scene`` at time ``t``."""
    from uwmr.animation import object_pose

    obj = scene.objects[0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_model(scene.resolve(obj.model))
    m = object_pose(obj, t, bounds=model.bounds).model_matrix
    clip = model.rig.clip_index(obj.clip)
    out = []
    for prim, (pos, _) in zip(model.primitives, posed_primitives(model, clip, model.rig.clip_time(clip, t))):
        world = pos @ m[:3, :3].T + m[:3, 3]
        out.append(world[prim.indices.reshape(-1, 3)])
    return np.concatenate(out)


def _raster(polys, w, h) -> np.ndarray:
    img = Image.new("L", (w, h), 0)
    d = ImageDraw.Draw(img)
    for p in polys:
        d.polygon([tuple(v) for v in p], fill=255)
    return np.asarray(img) > 0


def _project(scene, pts):
    c = scene.camera
    vp = Camera(c.yaw, c.pitch, c.fov, W / H).view_proj()
    h = np.concatenate([pts, np.ones((len(pts), 1))], axis=1) @ vp.T
    ndc = h[:, :2] / h[:, 3:4]
    return np.stack([(ndc[:, 0] + 1) / 2 * W, (1 - ndc[:, 1]) / 2 * H], axis=1)


def _still(scene, t):
    return api.render_still(scene, None, t=t)[..., :3].astype(int)


def _iou(a, b) -> float:  # noqa: D103
    return float((a & b).sum() / max((a | b).sum(), 1))


def test_the_silhouette_follows_the_clip(strip_model):
    model, video = strip_model
    scene = _scene(model, video, [-1.0, -0.6, -3.5], lighting__mode="naive")  # white on grey
    empty = scene.copy()
    empty.objects[0].visible = False
    bg = _still(empty, 0.0)
    masks = {}
    for t in (0.1, 0.8):
        rendered = np.abs(_still(scene, t) - bg).max(axis=2) > 8
        tris = _world_triangles(scene, t)
        want = _raster([_project(scene, tri) for tri in tris], W, H)
        assert _iou(rendered, want) > 0.8, (t, _iou(rendered, want))
        masks[t] = rendered
    assert _iou(masks[0.1], masks[0.8]) < 0.7  # the bend moves a good part of the strip


def test_the_ground_shadow_is_posed(strip_model):
    """The strip stands behind the camera; the sun behind it throws its shadow onto the ground in
    front, where the camera looks: the darkened ground matches the posed strip projected along the
    sun onto the plane."""
    model, video = strip_model
    sun = np.array([0.0, 0.6, 0.8])
    ground = -1.5
    scene = _scene(model, video, [-1.0, -0.2, 1.2], camera__pitch=-55.0, lighting__sun_direction=sun.tolist(),
                   lighting__ground_height=ground, lighting__ambient_intensity=0.5)
    no_shadow = scene.copy()
    no_shadow.lighting.shadows = False
    base = _still(no_shadow, 0.0)
    masks = {}
    for t in (0.1, 0.8):
        dark = (base - _still(scene, t)).max(axis=2) > 6
        tris = _world_triangles(scene, t)
        on_ground = tris - sun * ((tris[..., 1:2] - ground) / sun[1])
        want = _raster([_project(scene, tri) for tri in on_ground], W, H)
        assert dark.sum() > 100, "no shadow in view"
        assert _iou(dark, want) > 0.75, (t, _iou(dark, want))
        masks[t] = dark
    assert _iou(masks[0.1], masks[0.8]) < 0.75


def _equirect_pixels(tris, w, h):
    """Equirect pixel coordinates (ARCHITECTURE convention) of world points seen from the origin."""
    d = tris / np.linalg.norm(tris, axis=-1, keepdims=True)
    phi = np.arctan2(d[..., 0], -d[..., 2])
    theta = np.arcsin(np.clip(d[..., 1], -1, 1))
    return np.stack([(0.5 + phi / (2 * math.pi)) * w, (0.5 - theta / math.pi) * h], axis=-1)


def test_both_eyes_of_an_equirect_stereo_export_are_posed(strip_model, tmp_path):
    import av

    model, video = strip_model
    scene = _scene(model, video, [-1.0, -0.4, -2.5], camera__projection="equirect", camera__stereo="top-bottom",
                   output__width=256, output__height=256, output__fps=2.0, lighting__mode="naive")
    out = api.render_video(scene, tmp_path / "s.mp4", frames=2)
    with av.open(str(out)) as f:
        frames = [fr.to_ndarray(format="gray").astype(int) for fr in f.decode(video=0)]
    empty = scene.copy()
    empty.objects[0].visible = False
    bg = api.render_still(empty, None, t=0.0)[..., :3].astype(int).mean(axis=2)
    eyes_h = 128
    masks = []
    for i, t in enumerate((0.0, 0.5)):
        tris = _world_triangles(scene, t)
        want = _raster([_equirect_pixels(tri, 256, eyes_h) for tri in tris], 256, eyes_h)
        diff = np.abs(frames[i] - bg) > 12
        for eye in (0, 1):
            got = diff[eye * eyes_h:(eye + 1) * eyes_h]
            assert _iou(got, want) > 0.7, (t, eye, _iou(got, want))
        masks.append(diff)
    assert _iou(masks[0], masks[1]) < 0.7


@pytest.mark.parametrize("fish", ["BlueTang", "Manta_ray"])
def test_a_quaternius_fish_with_model_is_half_a_metre_in_view_and_posed(fish, shared_data, tmp_path, capsys):
    """``uwmr still --model FISH.glb``: about 0.5 m long, in the middle of the view, posed by its swim
    clip (``--set objects.0.clip=none`` shows another, the rest, pose)."""
    from uwmr.cli import main

    path = shared_data / "models" / "quaternius" / f"{fish}.glb"
    Image.new("RGB", (256, 128), (200, 200, 200)).save(tmp_path / "light.png")  # dark fish on light water
    common = ["--video", str(tmp_path / "light.png"), "--model", str(path), "--size", "320x180", "--time", "0.4",
              "--set", "lighting.mode=naive"]
    assert main(["still", "-o", str(tmp_path / "empty.png"), *common, "--set", "objects.0.visible=false"]) == 0
    assert main(["still", "-o", str(tmp_path / "clip.png"), *common]) == 0
    assert main(["still", "-o", str(tmp_path / "rest.png"), *common, "--set", "objects.0.clip=none"]) == 0
    capsys.readouterr()
    empty, clip, rest = (np.asarray(Image.open(tmp_path / f"{n}.png")).astype(int) for n in ("empty", "clip", "rest"))
    scene = api.build_scene(models=[path], size="320x180")
    obj = scene.objects[0]
    assert obj.fit == 0.5 and obj.rotation == [0.0, 90.0, 0.0]  # nose along +Z turned side-on
    mask = np.abs(clip - empty).max(axis=2) > 25
    ys, xs = np.nonzero(mask)
    # 0.5 m at 2 m with a 90° vertical fov at 16:9 (horizontal tan 1.78): 320 / (2·2·1.78) · 0.5 = 22 px.
    assert 15 < xs.max() - xs.min() < 30, (xs.min(), xs.max())
    assert abs(xs.mean() - 160) < 25 and abs(ys.mean() - 90) < 25, (xs.mean(), ys.mean())
    pose_change = (np.abs(clip - rest).max(axis=2) > 25).sum()
    assert pose_change > 0.1 * mask.sum(), (pose_change, mask.sum())


def test_clip_offset_and_speed_set_the_clip_time_in_the_image(strip_model):
    """offset 0.5 at t = 0 draws what offset 0 draws at t = 0.5, and speed 2 at t = 0.25 the same:
    the clip plays at t · clip_speed + clip_offset."""
    model, video = strip_model
    scene = _scene(model, video, [-1.0, -0.6, -3.5], lighting__mode="naive")
    ref = _still(scene, 0.5)
    offset = scene.copy()
    offset.objects[0].clip_offset = 0.5
    speed = scene.copy()
    speed.objects[0].clip_speed = 2.0
    np.testing.assert_array_equal(_still(offset, 0.0), ref)
    np.testing.assert_array_equal(_still(speed, 0.25), ref)
    assert np.abs(_still(scene, 0.0) - ref).max() > 50  # and the clip time does change the image
