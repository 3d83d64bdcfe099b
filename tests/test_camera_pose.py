"""The general camera (issue 16): a pose (position, quaternion) and an asymmetric field of view as
OpenXR gives a headset eye, against numpy references and through every pass."""

import math

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.render.camera import Camera
from uwmr.render.pipeline import Renderer
from uwmr.render.view import Eye, View

from .test_render import bilinear_equirect, env_png, make_scene, smooth_env

W, H = 160, 120


def yaw_pitch_quat(yaw, pitch):
    """(x, y, z, w) of the yaw/pitch camera's orientation: yaw right is a turn of -yaw about +Y,
    then pitch up a turn of +pitch about the camera's +X."""
    a, b = math.radians(-yaw) / 2, math.radians(pitch) / 2
    qy = np.array([0.0, math.sin(a), 0.0, math.cos(a)])
    qx = np.array([math.sin(b), 0.0, 0.0, math.cos(b)])
    x1, y1, z1, w1 = qy
    x2, y2, z2, w2 = qx
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def test_a_pose_equal_to_yaw_and_pitch_gives_the_same_camera():
    ref = Camera(35.0, -20.0, 70.0, 4 / 3)
    t = math.tan(math.radians(35.0))
    half_x = math.atan(t * 4 / 3)
    cam = Camera.from_pose((0, 0, 0), yaw_pitch_quat(35.0, -20.0),
                           (-half_x, half_x, math.radians(35.0), -math.radians(35.0)))
    for name in ("forward", "right", "up"):
        np.testing.assert_allclose(getattr(cam, name), getattr(ref, name), atol=1e-12)
    np.testing.assert_allclose(cam.view(), ref.view(), atol=1e-12)
    np.testing.assert_allclose(cam.projection(), ref.projection(), atol=1e-12)
    assert cam.tan_center() == pytest.approx((0.0, 0.0), abs=1e-12)


def test_an_asymmetric_frustum_maps_its_edges_to_the_viewport_edges():
    fov = (-0.9, 0.6, 0.7, -0.8)  # left, right, up, down (rad)
    cam = Camera.from_pose((0.1, -0.2, 0.3), (0.1, 0.3, -0.2, 0.9), fov, near=0.1, far=50.0)
    for (ax, ay), want in (((fov[0], fov[2]), (-1, 1)), ((fov[1], fov[3]), (1, -1))):
        # A point 2 m along the view axis, at the edge angles, in camera space, then in the world.
        local = np.array([2.0 * math.tan(ax), 2.0 * math.tan(ay), -2.0])
        world = np.asarray(cam.position) + local[0] * cam.right + local[1] * cam.up - local[2] * cam.forward
        clip = cam.view_proj() @ np.append(world, 1.0)
        np.testing.assert_allclose(clip[:2] / clip[3], want, atol=1e-12)
    # The rays the shaders rebuild go through the same edges.
    d = cam.rays(np.array([-1.0, 1.0]), np.array([1.0, -1.0]))
    x, y, z = d @ cam.right, d @ cam.up, d @ cam.forward
    np.testing.assert_allclose(x / z, np.tan([fov[0], fov[1]]), atol=1e-12)
    np.testing.assert_allclose(y / z, np.tan([fov[2], fov[3]]), atol=1e-12)


@pytest.mark.parametrize("bad", [(0.5, -0.5, 0.5, -0.5), (-0.5, 0.5, -0.1, 0.2), (-2.0, 0.5, 0.5, -0.5)])
def test_a_bad_field_of_view_is_refused(bad):
    with pytest.raises(ValueError, match="fov_angles"):
        Camera.from_pose((0, 0, 0), (0, 0, 0, 1), bad)


def other_env(d):
    return np.stack([128 - 100 * d[..., 2], 128 + 60 * np.cos(3 * d[..., 0]), 128 - 90 * d[..., 1]], -1)


def srgb8(linear):
    c = np.clip(linear, 0, 1)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055) * 255


def test_an_asymmetric_posed_camera_sees_the_video_through_its_frustum(ctx, tmp_path):
    """Two headset-like eyes side by side in one target, each with its own pose and asymmetric
    field of view and its own half of a top-bottom stereo source, against a numpy lookup."""
    top = env_png(tmp_path / "a.png", smooth_env, 512, 256)
    bottom = env_png(tmp_path / "b.png", other_env, 512, 256)
    packed = np.concatenate([np.asarray(Image.open(top)), np.asarray(Image.open(bottom))], axis=0)
    Image.fromarray(packed).save(tmp_path / "tb.png")
    scene = make_scene(tmp_path, tmp_path / "tb.png", lighting__itm="false", output__width=2 * W,
                       output__height=H)
    scene.video.layout = "top-bottom"
    eyes = [Eye(Camera.from_pose((-0.03, 0, 0), (0.1, 0.35, 0.05, 0.93), (-0.95, 0.7, 0.75, -0.85)),
                (0, 0, W, H), 0),
            Eye(Camera.from_pose((0.03, 0, 0), (-0.2, -0.4, 0.1, 0.89), (-0.7, 0.95, 0.6, -0.9)),
                (W, 0, W, H), 1)]
    with api.open_video(scene, packed=True) as src:
        r = Renderer(ctx, scene)
        try:
            r.options.packed_source = "top-bottom"
            r.draw(r.prepare(src.frame_at(0.0), 0.0), View(eyes))
            img = r.read()[..., :3].astype(float)
        finally:
            r.release()
    ys, xs = np.mgrid[0:H, 0:W]
    ndc_x, ndc_y = (xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2
    for k, (eye, env) in enumerate(zip(eyes, (top, bottom))):
        d = eye.camera.rays(ndc_x, ndc_y)
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        want = srgb8(bilinear_equirect(np.asarray(Image.open(env).convert("RGB")), d))
        got = img[:, k * W:(k + 1) * W]
        assert np.abs(got - want).mean() <= 1.0, k
        assert np.abs(got - want).max() <= 3, k


@pytest.mark.parametrize("godrays", [True, False])
def test_half_a_frustum_draws_half_the_view_through_every_pass(ctx, godrays):
    """An eye whose asymmetric frustum is the right half of the scene camera's draws the right half
    of the scene's image: objects, shadows, caustics, fog, particles and god rays alike (these are
    marched at a fifth of the resolution, on a grid that the half view shifts: within a few levels)."""
    scene = api.build_scene(mode="underwater", size="320x180")
    scene.godrays.enabled = godrays
    scene.camera_match.mode = "off"  # its blur and grain are tested per view in test_camera_match_views
    c = scene.camera
    full = Camera(c.yaw, c.pitch, c.fov, 320 / 180)
    tx, ty = full.tan_half()
    half = Camera.from_pose((0, 0, 0), yaw_pitch_quat(c.yaw, c.pitch),
                            (0.0, math.atan(tx), math.atan(ty), -math.atan(ty)), full.near, full.far)
    with api.open_video(scene) as src:
        r = Renderer(ctx, scene)
        try:
            image = src.frame_at(1.0)
            whole = r.render(image, 1.0)[..., :3].astype(int)
            r.draw(r.prepare(image, 1.0), View([Eye(half, (0, 0, 160, 180))]))
            part = r.read()[:, :160, :3].astype(int)
        finally:
            r.release()
    diff = np.abs(part - whole[:, 160:]).max(-1)
    if godrays:
        assert diff.mean() <= 1.0
        assert (diff > 8).mean() <= 0.002
    else:
        assert diff.max() <= 1
    # and it is not the left half
    assert np.abs(part - whole[:, :160]).max(-1).mean() > 10
