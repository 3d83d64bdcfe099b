"""The MR360 pipeline on the GPU (llvmpipe in CI): IBL, differential rendering, projection, goldens."""

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.analysis import srgb_to_linear
from uwmr.analysis.equirect import equirect_directions
from uwmr.render.camera import Camera
from uwmr.render.pipeline import Renderer
from uwmr.scene import ObjectParams, apply_override, scene_from_dict

W, H = 160, 90


def sphere_model(path, radius=0.5, color=(255, 255, 255, 255), metallic=0.0, roughness=1.0):
    import trimesh
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=radius)
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=list(color), metallicFactor=metallic,
                                              roughnessFactor=roughness)
    mesh.visual = trimesh.visual.TextureVisuals(material=mat)
    mesh.export(path)
    return path


def env_png(path, rgb_fn, w=256, h=128):
    """An equirect PNG whose pixel colour is rgb_fn(direction) (uint8)."""
    d = equirect_directions(w, h)
    Image.fromarray(rgb_fn(d).astype(np.uint8)).save(path)
    return path


def make_scene(tmp_path, env, objects=(), **sets):
    """A scene over ``env`` in the MR360 mode (these tests check the paper's §3.1 pipeline; the
    underwater effects are tested in test_effects.py), with ``section__key=value`` overrides."""
    # Camera matching off: these check the clean render's pixels (its tests: test_camera_match_*).
    scene = scene_from_dict({"video": {"path": str(env)}, "output": {"width": W, "height": H},
                             "lighting": {"mode": "mr360"}, "camera_match": {"mode": "off"}},
                            base_dir=tmp_path)
    scene.objects = list(objects)
    for k, v in sets.items():
        apply_override(scene, f"{k.replace('__', '.')}={v}")
    return scene


def render(ctx, scene, t=0.0):
    with api.open_video(scene) as src:
        r = Renderer(ctx, scene)
        try:
            return r.render(src.frame_at(t), t)[..., :3], r
        finally:
            r.release()


def sphere_mask(cam, center, radius, w=W, h=H, shrink=0.85):
    """Pixels whose view ray hits the sphere (shrunk, to stay away from the silhouette)."""
    ys, xs = np.mgrid[0:h, 0:w]
    ndc_x = (xs + 0.5) / w * 2 - 1
    ndc_y = 1 - (ys + 0.5) / h * 2
    tx, ty = cam.tan_half()
    d = cam.forward + ndc_x[..., None] * tx * cam.right + ndc_y[..., None] * ty * cam.up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.asarray(center, float)
    b = d @ c
    disc = b * b - (c @ c - (radius * shrink) ** 2)
    return disc > 0


def test_white_sphere_in_uniform_environment_shows_the_environment_colour(ctx, tmp_path):
    c = np.array([150, 110, 60])
    env = env_png(tmp_path / "uniform.png", lambda d: np.broadcast_to(c, d.shape))
    model = sphere_model(tmp_path / "sphere.glb")
    scene = make_scene(tmp_path, env, [ObjectParams(model=str(model), position=[0.0, 0.0, -2.0])],
                       lighting__itm="false", lighting__mode='"mr360"')
    img, r = render(ctx, scene)
    assert not r.last_frame.sun.found  # nothing stands out in a uniform frame
    mask = sphere_mask(Camera(aspect=W / H), [0, 0, -2], 0.5)
    assert mask.sum() > 200
    got = srgb_to_linear(img[mask]).mean(axis=0)
    want = srgb_to_linear(c.astype(np.uint8))
    np.testing.assert_allclose(got, want, rtol=0.03)


def test_sphere_is_lit_on_the_bright_side_of_the_environment(ctx, tmp_path):
    # Bright where x > 0 (right of the frame centre), dark elsewhere.
    env = env_png(tmp_path / "half.png", lambda d: np.where(d[..., :1] > 0, 230, 20) * np.ones(3))
    model = sphere_model(tmp_path / "sphere.glb")
    scene = make_scene(tmp_path, env, [ObjectParams(model=str(model), position=[0.0, 0.0, -2.0])],
                       lighting__itm="false", lighting__detect_sun="false", lighting__sun_intensity=0)
    img, _ = render(ctx, scene)
    mask = sphere_mask(Camera(aspect=W / H), [0, 0, -2], 0.5)
    lum = img.astype(float).mean(axis=2)
    cols = np.where(mask.any(axis=0))[0]
    left = lum[:, cols[:len(cols) // 3]][mask[:, cols[:len(cols) // 3]]].mean()
    right = lum[:, cols[-len(cols) // 3:]][mask[:, cols[-len(cols) // 3:]]].mean()
    assert right > left + 60


def bilinear_equirect(img, d):
    """Numpy reference of the background view: bilinear lookup of directions d in the frame."""
    h, w = img.shape[:2]
    phi = np.arctan2(d[..., 0], -d[..., 2])
    theta = np.arcsin(np.clip(d[..., 1], -1, 1))
    x = (0.5 + phi / (2 * np.pi)) * w - 0.5
    y = np.clip((0.5 - theta / np.pi) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    lin = srgb_to_linear(img)
    def at(yy, xx):
        return lin[np.clip(yy, 0, h - 1), xx % w]
    top = at(y0, x0) * (1 - fx) + at(y0, x0 + 1) * fx
    bot = at(y0 + 1, x0) * (1 - fx) + at(y0 + 1, x0 + 1) * fx
    return top * (1 - fy) + bot * fy


def smooth_env(d):
    return np.stack([128 + 100 * d[..., 0], 128 + 90 * d[..., 1], 128 + 80 * np.sin(2 * d[..., 2])], -1)


@pytest.mark.parametrize("yaw, pitch, fov", [(0, 0, 90), (60, 20, 50), (-150, -20, 110)])
def test_background_view_matches_the_equirect_reference(ctx, tmp_path, yaw, pitch, fov):
    env = env_png(tmp_path / "smooth.png", smooth_env, 512, 256)
    scene = make_scene(tmp_path, env, camera__yaw=yaw, camera__pitch=pitch, camera__fov=fov, lighting__itm="false")
    img, _ = render(ctx, scene)
    cam = Camera(yaw, pitch, fov, W / H)
    ys, xs = np.mgrid[0:H, 0:W]
    ndc_x, ndc_y = (xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2
    tx, ty = cam.tan_half()
    d = cam.forward + ndc_x[..., None] * tx * cam.right + ndc_y[..., None] * ty * cam.up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    ref = np.asarray(Image.open(env).convert("RGB"))
    want = bilinear_equirect(ref, d)
    got = srgb_to_linear(img)
    assert np.abs(got - want).max() < 0.02


def test_hidden_objects_leave_the_background_untouched_and_shadows_darken_only_the_ground(ctx, tmp_path):
    env = env_png(tmp_path / "smooth.png", smooth_env, 512, 256)
    model = sphere_model(tmp_path / "sphere.glb", radius=0.5)
    center = np.array([0.0, -0.7, -2.2])
    sun = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    common = dict(camera__pitch=-30, lighting__itm="false", lighting__detect_sun="false",
                  lighting__sun_direction=f"[{sun[0]},{sun[1]},{sun[2]}]", lighting__sun_intensity=3,
                  lighting__ground_height=-1.5, lighting__mode='"mr360"')
    bg, _ = render(ctx, make_scene(tmp_path, env, **common))
    obj = ObjectParams(model=str(model), position=center.tolist())
    hidden = ObjectParams(model=str(model), position=center.tolist(), visible=False)
    with_hidden, _ = render(ctx, make_scene(tmp_path, env, [hidden], **common))
    assert np.abs(with_hidden.astype(int) - bg).max() <= 1

    with_obj, _ = render(ctx, make_scene(tmp_path, env, [obj], **common))
    cam = Camera(0.0, -30.0, 90.0, W / H)
    on_sphere = sphere_mask(cam, center, 0.5, shrink=1.05)
    # Predicted shadow: ground points whose ray towards the sun hits the sphere.
    ys, xs = np.mgrid[0:H, 0:W]
    ndc_x, ndc_y = (xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2
    tx, ty = cam.tan_half()
    d = cam.forward + ndc_x[..., None] * tx * cam.right + ndc_y[..., None] * ty * cam.up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    ground = d * (-1.5 / np.minimum(d[..., 1:2], -1e-6))
    oc = ground - center
    b = oc @ sun
    dist2 = (oc * oc).sum(-1) - b * b
    shadow = (d[..., 1] < 0) & (b < 0) & (dist2 < 0.5 ** 2)
    diff = with_obj.astype(int).sum(-1) - bg.astype(int).sum(-1)
    darker = (diff < -6) & ~on_sphere
    assert shadow.sum() > 100 and darker.sum() > 100
    # Everything that darkened lies in the predicted shadow (1 px of slack for the filter) ...
    from scipy.ndimage import binary_dilation
    assert not (darker & ~binary_dilation(shadow, iterations=2)).any()
    # ... most of the predicted shadow darkened, and nothing brightened off the sphere.
    assert (darker & shadow).sum() > 0.8 * (shadow & ~on_sphere).sum()
    assert not ((diff > 3) & ~on_sphere).any()


def test_naive_mode_ignores_the_environment_light(ctx, tmp_path):
    model = sphere_model(tmp_path / "sphere.glb", color=(200, 200, 200, 255))
    imgs = []
    for value in (60, 220):
        env = env_png(tmp_path / f"u{value}.png", lambda d, v=value: np.full(d.shape, v))
        scene = make_scene(tmp_path, env, [ObjectParams(model=str(model), position=[0.0, 0.0, -2.0])],
                           lighting__mode='"naive"')
        imgs.append(render(ctx, scene)[0])
    mask = sphere_mask(Camera(aspect=W / H), [0, 0, -2], 0.5)
    assert np.abs(imgs[0][mask].astype(int) - imgs[1][mask]).max() <= 1
    assert np.abs(imgs[0][~mask].astype(int) - imgs[1][~mask]).mean() > 100


def test_swimming_objects_move(ctx):
    scene = api.demo_scene()
    apply_override(scene, "output.width=160")
    apply_override(scene, "output.height=90")
    a, _ = render(ctx, scene, 0.0)
    b, _ = render(ctx, scene, 1.0)
    assert (np.abs(a.astype(int) - b).max(axis=2) > 20).mean() > 0.005


@pytest.mark.parametrize("mode", ["naive", "mr360"])
def test_demo_still_matches_golden(ctx, golden, mode):
    # Pinned with camera matching off: the golden is the clean render (issue 19 adds grain on top).
    scene = api.build_scene(size="320x180", mode=mode, overrides=["camera_match.mode=off"])
    img, _ = render(ctx, scene, 1.0)
    golden(f"demo_{mode}_320x180", img)
