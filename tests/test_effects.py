"""The underwater effects in the rendered image (paper §3.2): god rays, fog, caustics, particles,
the comparison modes, and the per-frame textures of ``uwmr textures``."""

import json

import numpy as np
import pytest

from uwmr import api
from uwmr.analysis import srgb_to_linear
from uwmr.analysis.fog import fog_color, fog_texture
from uwmr.cli import main
from uwmr.render.camera import Camera
from uwmr.scene import ObjectParams, apply_override
from uwmr.video import VideoSource

from .test_render import H, W, env_png, make_scene, render, sphere_mask, sphere_model

EFFECTS = ("caustics", "godrays", "fog", "particles")


def underwater(tmp_path, env, objects=(), only=EFFECTS, **sets):
    """A scene in the underwater mode with only the effects in ``only`` switched on."""
    flags = {f"{e}__enabled": str(e in only).lower() for e in EFFECTS}
    return make_scene(tmp_path, env, objects, lighting__mode='"underwater"', **flags, **sets)


def manual_sun(direction, irradiance=4.0):
    d = np.asarray(direction, float)
    d /= np.linalg.norm(d)
    return dict(lighting__detect_sun="false", lighting__sun_direction=f"[{d[0]},{d[1]},{d[2]}]",
                lighting__manual_sun_irradiance=irradiance, lighting__itm="false")


def godray_light(ctx, tmp_path, env, **sets):
    """Linear light the god rays add to the image (god rays on minus off)."""
    on, _ = render(ctx, underwater(tmp_path, env, only=("godrays",), **sets))
    off, _ = render(ctx, underwater(tmp_path, env, only=(), **sets))
    return srgb_to_linear(on) - srgb_to_linear(off)


def test_godrays_are_brighter_towards_the_sun_and_follow_it(ctx, tmp_path):
    env = env_png(tmp_path / "grey.png", lambda d: np.full(d.shape, 60))
    sun = manual_sun([0.0, 0.8, -0.6])  # up and ahead (-Z)
    towards = godray_light(ctx, tmp_path, env, camera__pitch=53, **sun)
    away = godray_light(ctx, tmp_path, env, camera__pitch=-53, camera__yaw=180, **sun)
    assert towards.min() >= -1e-3 and towards.mean() > 0.01
    assert towards.mean() > 5 * away.mean()

    # Moving the sun to the left or right of the view moves the brightest god rays with it.
    cols = np.arange(W)
    centroids = []
    for x in (-0.6, 0.6):
        light = godray_light(ctx, tmp_path, env, camera__pitch=40, **manual_sun([x, 0.8, -0.6])).sum(-1)
        centroids.append((light.sum(0) * cols).sum() / light.sum())
    assert centroids[0] < W / 2 - 10 and centroids[1] > W / 2 + 10


@pytest.mark.parametrize("quality", ["full", "fast"])  # depth-aware (bilateral) or bilinear upsampling
def test_godrays_stop_at_objects(ctx, tmp_path, quality):
    env = env_png(tmp_path / "grey.png", lambda d: np.full(d.shape, 60))
    model = sphere_model(tmp_path / "ball.glb", radius=0.3, color=(0, 0, 0, 255))
    sun = dict(manual_sun([0.0, 0.8, -0.6]), output__quality=f'"{quality}"')
    ball = [ObjectParams(model=str(model), position=[0.0, 0.0, -1.0])]
    on, _ = render(ctx, underwater(tmp_path, env, ball, only=("godrays",), lighting__shadows="false", **sun))
    off, _ = render(ctx, underwater(tmp_path, env, ball, only=(), lighting__shadows="false", **sun))
    light = srgb_to_linear(on) - srgb_to_linear(off)
    mask = sphere_mask(Camera(aspect=W / H), [0, 0, -1.0], 0.3, shrink=0.8)
    # In front of the ball the ray is 0.7 m long instead of 10 m: far less scattered light.
    assert light[mask].mean() < 0.25 * light[~sphere_mask(Camera(aspect=W / H), [0, 0, -1], 0.3, shrink=1.3)].mean()


def smooth_water_env(d):
    """A dark, directional water colour (below the over-exposure threshold everywhere)."""
    return np.stack([40 + 30 * d[..., 0], 100 + 70 * d[..., 1], 120 + 70 * d[..., 2]], -1)


def test_object_beyond_fog_end_takes_the_fog_colour_of_its_direction(ctx, tmp_path):
    env = env_png(tmp_path / "water.png", smooth_water_env, 512, 256)
    model = sphere_model(tmp_path / "big.glb", radius=3.0, color=(255, 255, 255, 255))
    with VideoSource(env) as src:
        fog_ref = fog_texture(src.frame_at(0.0))
    cam = Camera(aspect=W / H)
    means = []
    for direction in ([0.35, 0.1, -1.0], [-0.5, -0.3, -1.0]):
        direction = np.asarray(direction) / np.linalg.norm(direction)
        center = direction * 30.0
        scene = underwater(tmp_path, env, [ObjectParams(model=str(model), position=center.tolist())],
                           only=("fog",), fog__start=1.0, fog__end=10.0, lighting__ambient_intensity=3.0)
        img, _ = render(ctx, scene)
        mask = sphere_mask(cam, center, 3.0, shrink=0.85)
        assert mask.sum() > 40
        ys, xs = np.nonzero(mask)
        ndc_x, ndc_y = (xs + 0.5) / W * 2 - 1, 1 - (ys + 0.5) / H * 2
        tx, ty = cam.tan_half()
        d = cam.forward + ndc_x[:, None] * tx * cam.right + ndc_y[:, None] * ty * cam.up
        want = fog_color(fog_ref, d)
        got = srgb_to_linear(img[ys, xs])
        assert np.abs(got - want).max() < 0.01
        means.append(want.mean(0))
    # Directional fog (§3.2, Fig. 5): the two objects take different colours.
    assert np.abs(means[0] - means[1]).max() > 0.01


def test_fog_texture_of_the_frame_is_eq2_within_one_level(tmp_path):
    out = tmp_path / "tex"
    assert main(["textures", "--size", "160x90", "-o", str(out)]) == 0
    fog = np.load(out / "fog.npy")
    assert fog.shape == (8, 16, 3) and fog.dtype == np.float32
    scene = api.demo_scene()
    with api.open_video(scene) as src:
        frame = src.frame_at(0.0)
    ref = fog_texture(frame, darken=1.7, overexposure=0.5)
    assert np.abs(fog - ref).max() <= 1 / 255
    # The sun's opening in the cave is over-exposed (4 texels of this frame) and filled in from its
    # neighbours: those texels are darker than eq. 2 alone would make them.
    from uwmr.analysis.equirect import downsample_area
    raw = downsample_area(srgb_to_linear(frame[..., :3]), 16, 8)
    over = raw @ np.array([0.3, 0.59, 0.11]) > 0.5
    assert over.sum() >= 2
    assert (fog[over].sum(-1) < (np.tanh(raw[over]) / 1.7).sum(-1) - 0.05).all()


def test_textures_command_writes_every_texture(tmp_path):
    out = tmp_path / "tex"
    assert main(["textures", "--size", "160x90", "-o", str(out), "--time", "0.5",
                 "--set", "output.quality=full"]) == 0
    shapes = {"ibl_radiance": (32, 64, 3), "fog": (8, 16, 3), "water_height": (256, 256),
              "water_normal": (256, 256, 3), "caustics": (512, 512)}
    for name, shape in shapes.items():
        a = np.load(out / f"{name}.npy")
        assert a.shape == shape and a.dtype == np.float32, name
        assert np.isfinite(a).all(), name
        assert (out / f"{name}.png").stat().st_size > 0
    sun = json.loads((out / "sun.json").read_text())
    assert sun["found"] and 30 < sun["elevation_deg"] < 55
    c = np.load(out / "caustics.npy")
    assert abs(c.mean() - 1) <= 0.03 and c.min() >= 0 and c.std() / c.mean() >= 0.2
    n = np.load(out / "water_normal.npy")
    assert np.allclose(np.linalg.norm(n, axis=-1), 1, atol=1e-4)


def test_flat_water_caustics_from_the_command(tmp_path):
    out = tmp_path / "flat"
    assert main(["textures", "--size", "160x90", "-o", str(out), "--set", "water.amplitude=0",
                 "--set", "water.detail_strength=0"]) == 0
    c = np.load(out / "caustics.npy")
    assert np.abs(c - 1).max() <= 0.01
    assert np.abs(np.load(out / "water_height.npy")).max() == 0


def test_textures_bad_output(tmp_path, capsys):
    f = tmp_path / "file.txt"
    f.write_text("x")
    assert main(["textures", "-o", str(f)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not a folder" in err[0]


def demo(mode="underwater", only=EFFECTS, size="160x90"):
    scene = api.build_scene(size=size, mode=mode)
    for e in EFFECTS:
        apply_override(scene, f"{e}.enabled={str(e in only).lower()}")
    return scene


def test_each_effect_alone_changes_the_still(ctx):
    base, _ = render(ctx, demo(only=()), 1.0)
    mr360, _ = render(ctx, demo(mode="mr360"), 1.0)
    # With every effect off, the underwater mode is MR360.
    assert np.array_equal(base, mr360)
    for effect in EFFECTS:
        img, _ = render(ctx, demo(only=(effect,)), 1.0)
        changed = (np.abs(img.astype(int) - base).max(-1) > 2).sum()
        assert changed >= 10, effect  # particles are specks: a dozen pixels at 160x90


def test_modes_differ(ctx):
    naive, _ = render(ctx, demo(mode="naive"), 1.0)
    mr360, _ = render(ctx, demo(mode="mr360"), 1.0)
    uw, _ = render(ctx, demo(mode="underwater"), 1.0)
    for a, b in ((naive, mr360), (naive, uw), (mr360, uw)):
        assert (np.abs(a.astype(int) - b).max(-1) > 2).mean() > 0.005


def test_underwater_demo_still_matches_golden(ctx, golden):
    # Pinned with camera matching off: the golden is the clean render (issue 19 adds grain on top).
    img, _ = render(ctx, api.build_scene(size="320x180", mode="underwater",
                                         overrides=["camera_match.mode=off"]), 1.0)
    golden("demo_underwater_320x180", img)


def plane_model(path, size=4.0):
    """A horizontal white square, facing up, ``size`` metres a side, centred on the origin."""
    import trimesh
    h = size / 2
    mesh = trimesh.Trimesh(vertices=[[-h, 0, -h], [h, 0, -h], [h, 0, h], [-h, 0, h]],
                           faces=[[0, 2, 1], [0, 3, 2]], process=False)
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[255, 255, 255, 255], metallicFactor=0.0,
                                              roughnessFactor=1.0)
    mesh.visual = trimesh.visual.TextureVisuals(material=mat)
    mesh.export(path)
    return path


def test_caustics_on_an_object_follow_the_shared_uv_mapping(ctx, tmp_path):
    """A sunlit floor seen from above shows the caustic map where caustic_uv says it should."""
    from scipy.ndimage import uniform_filter

    from uwmr.water.caustics import caustic_uv

    env = env_png(tmp_path / "black.png", lambda d: np.zeros(d.shape))
    floor = [ObjectParams(model=str(plane_model(tmp_path / "floor.glb")), position=[0.0, -1.0, 0.0])]
    sun = np.array([0.3, 0.9, 0.2])
    sun /= np.linalg.norm(sun)
    # Not the default depth and tile: the prediction below reads them from the scene.
    sets = dict(camera__pitch=-90, lighting__ambient_intensity=0, lighting__shadows="false",
                output__width=320, output__height=180, output__exposure=0.5, water__depth=3.5,
                water__tile_size=6.0, **manual_sun(sun, 1.0))
    on, r = render(ctx, underwater(tmp_path, env, floor, only=("caustics",), **sets))
    off, _ = render(ctx, underwater(tmp_path, env, floor, only=(), **sets))
    ratio = srgb_to_linear(on)[..., 1] / np.maximum(srgb_to_linear(off)[..., 1], 1e-6)

    # The map of this frame, and the floor point under each pixel.
    scene = underwater(tmp_path, env, floor, only=("caustics",), **sets)
    with api.open_video(scene) as src:
        from uwmr.render.pipeline import Renderer
        renderer = Renderer(ctx, scene)
        renderer.render(src.frame_at(0.0), 0.0)
        cmap = renderer.textures()["caustics"]
        light = renderer.last_frame.caustic_light
        renderer.release()
    cam = Camera(0.0, -90.0, 90.0, 320 / 180)
    ys, xs = np.mgrid[0:180, 0:320]
    ndc_x, ndc_y = (xs + 0.5) / 320 * 2 - 1, 1 - (ys + 0.5) / 180 * 2
    tx, ty = cam.tan_half()
    d = cam.forward + ndc_x[..., None] * tx * cam.right + ndc_y[..., None] * ty * cam.up
    p = d * (-1.0 / d[..., 1:2])
    uv = caustic_uv(p, light, scene.water.depth, scene.water.tile_size) % 1.0
    n = cmap.shape[0]
    want = cmap[(uv[..., 1] * n).astype(int) % n, (uv[..., 0] * n).astype(int) % n]
    lit = srgb_to_linear(off)[..., 1] > 0.05
    assert lit.mean() > 0.9
    a, b = uniform_filter(ratio, 5)[lit], uniform_filter(want, 5)[lit]
    assert np.corrcoef(a, b)[0, 1] > 0.9
    # A floor seen from above is faced towards the light: the pattern is there.
    assert ratio[lit].std() > 0.2


def test_no_caustics_on_faces_turned_away_from_the_light(ctx, tmp_path):
    env = env_png(tmp_path / "grey.png", lambda d: np.full(d.shape, 90))
    model = sphere_model(tmp_path / "ball.glb", radius=0.5)
    ball = [ObjectParams(model=str(model), position=[0.0, 0.0, -1.6])]
    sets = dict(lighting__shadows="false", **manual_sun([0.0, 0.0, 1.0], 3.0))  # light from behind the camera
    on, _ = render(ctx, underwater(tmp_path, env, ball, only=("caustics",), **sets))
    off, _ = render(ctx, underwater(tmp_path, env, ball, only=(), **sets))
    # The sun's direction is limited to 48° from the zenith for the caustics, but the shading uses
    # the sun as given: from behind the camera every visible face of the ball is lit ...
    assert (np.abs(on.astype(int) - off).max(-1) > 2).mean() > 0.01
    # ... and lit from straight below, none is.
    sets = dict(lighting__shadows="false", **manual_sun([0.0, -1.0, 0.0], 3.0))
    on, _ = render(ctx, underwater(tmp_path, env, ball, only=("caustics",), **sets))
    off, _ = render(ctx, underwater(tmp_path, env, ball, only=(), **sets))
    mask = sphere_mask(Camera(aspect=W / H), [0, 0, -1.6], 0.5)
    upper = mask & (np.mgrid[0:H, 0:W][0] < H / 2 - 2)
    assert upper.sum() > 100
    assert np.array_equal(on[upper], off[upper])
