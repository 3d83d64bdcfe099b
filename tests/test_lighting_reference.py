"""The frame lighting against the brute-force diffuse-sphere reference (uwmr.analysis.reference).

Figures and the method are in docs/LIGHTING.md; these tests hold the HDR path and the sun direction
to the issue's bounds, the 8-bit default to "never worse than itm = false", and the reference and
the expansion to their formulas. Panoramas are small (256x128 analysis, 256-512 wide skies).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from uwmr.analysis import analyse_frame, downsample_area, sh9_project, sh9_shader_constants
from uwmr.analysis.color import luminance, srgb_to_linear
from uwmr.analysis.equirect import equirect_directions, solid_angles
from uwmr.analysis.itm import brightness_enhancement, expand_highlights
from uwmr.analysis.reference import (
    CURVES,
    TEST_SKIES,
    SkySpec,
    analytic_sky,
    brute_force_irradiance,
    camera_copy,
    direction,
    model_irradiance,
    renderer_irradiance,
    shape_and_level,
    sphere_normals,
    yaw_panorama,
)
from uwmr.errors import InputError, ParameterError

QUARRY = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "hdri" / "quarry_01_1k.hdr"
N = sphere_normals(24)

SKIES = TEST_SKIES


def angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(float(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def ours(lighting) -> np.ndarray:
    s = lighting.sun
    irr = np.asarray(s.color) * s.intensity if s.found else np.zeros(3)
    return model_irradiance(lighting.sh9, s.direction, irr, N)


@pytest.fixture(scope="module")
def skies():
    return {s.name: analytic_sky(s, 512, supersample=2) for s in SKIES}


@pytest.fixture(scope="module")
def quarry():
    if not QUARRY.exists():
        pytest.skip(f"test data not found: {QUARRY}")
    from uwmr.video.reader import VideoSource

    with VideoSource(QUARRY) as src:
        return downsample_area(src.frame_at(0)[..., :3], 512, 256)


# ------------------------------------------------------------------------------- the reference
def test_brute_force_uniform_sky_is_pi_c():
    c = np.array([0.2, 0.5, 1.0])
    e = brute_force_irradiance(np.broadcast_to(c, (32, 64, 3)), N)
    ok = np.isfinite(e[..., 0])
    # Half the sphere is above every normal: E = pi c (exact solid angles, the cosine's sum).
    np.testing.assert_allclose(e[ok], np.broadcast_to(np.pi * c, e[ok].shape), rtol=2e-3)


def test_brute_force_single_texel_follows_the_cosine_law():
    img = np.zeros((64, 128, 3))
    img[20, 40] = 1.0
    w = direction_of_pixel = equirect_directions(128, 64)[20, 40].astype(float)
    omega = solid_angles(128, 64)[20, 0]
    n = np.array([[0, 1, 0], [0, 0, 1], list(w), list(-w)], float)
    e = brute_force_irradiance(img, n)[:, 0]
    np.testing.assert_allclose(e, omega * np.maximum(n @ direction_of_pixel, 0.0), rtol=1e-9, atol=1e-15)


def test_shape_and_level_definitions():
    t = np.arange(1.0, 13.0).reshape(4, 3)
    assert shape_and_level(2.0 * t, t) == pytest.approx((0.0, 2.0))
    o = t.copy()
    o[0, 0] += 1.0
    s = (o.ravel() @ t.ravel()) / (o.ravel() @ o.ravel())
    want = math.sqrt(np.mean((s * o - t) ** 2)) / t.mean()
    assert shape_and_level(o, t) == pytest.approx((want, o.mean() / t.mean()))
    with pytest.raises(InputError, match="differ in shape"):
        shape_and_level(t, t[:2])


def test_sh9_model_agrees_with_brute_force_on_a_smooth_sky():
    # A sky without a sun is smooth: SH9 irradiance is within about 1 % of the reference (R&H 2001).
    sky = analytic_sky(SkySpec("plain", 30, 0, halo=0.0, sun_radiance=0.0), 128, supersample=1)
    k = sh9_shader_constants(sh9_project(sky))
    shape, level = shape_and_level(model_irradiance(k, (0, 1, 0), np.zeros(3), N),
                                   brute_force_irradiance(sky, N))
    assert shape < 0.01 and abs(level - 1.0) < 0.01


def test_analytic_sky_has_the_sun_it_was_given():
    spec = SkySpec("t", 30, 45, sun_radius=2.0, sun_radiance=100.0, halo=0.0, zenith=0.0,
                   horizon=0.0, ground=0.0, sun_color=(1, 1, 1))
    img = analytic_sky(spec, 256, supersample=4)
    y = luminance(img)
    energy = float((y * solid_angles(256, 128)).sum())
    disk = 100.0 * 2 * math.pi * (1 - math.cos(math.radians(2.0)))
    assert energy == pytest.approx(disk, rel=0.03)
    d = (equirect_directions(256, 128) * (y * solid_angles(256, 128))[..., None]).sum((0, 1))
    assert angle_deg(d, direction(30, 45)) < 0.2


def test_camera_copy_exposure_and_curves():
    sky = analytic_sky(SKIES[2], 128, supersample=1)
    img, k = camera_copy(sky, "clip", 98.0)
    assert img.dtype == np.uint8
    y = luminance(srgb_to_linear(img))
    clipped = float((solid_angles(128, 64) * (y >= 0.99)).sum() / (4 * np.pi))
    assert 0.01 < clipped < 0.03  # the brightest ~2 % of the sphere clips
    lin = srgb_to_linear(img).astype(np.float64)
    below = np.all(lin < 0.9, axis=-1)
    np.testing.assert_allclose(lin[below], (k * sky)[below], rtol=0.03, atol=2e-3)  # linear below
    with pytest.raises(ParameterError, match="curve must be one of"):
        camera_copy(sky, "sigmoid")


def test_yaw_panorama_moves_the_sun():
    sky = analytic_sky(SkySpec("t", 20, 90, sun_radius=3.0, halo=0.0), 128, supersample=1)
    rolled = yaw_panorama(sky, 90.0)
    d = equirect_directions(128, 64)[np.unravel_index(np.argmax(luminance(rolled)), (64, 128))]
    assert angle_deg(d, direction(20, 0)) < 3.0


# ------------------------------------------------------------------------------ the expansion
def test_expansion_keeps_the_linear_part_and_reaches_the_gain():
    img = np.full((64, 128, 3), 0.3, np.float32)
    img[5:20, 50:80] = 1.0  # a large saturated patch high in the sky
    g = brightness_enhancement(img, max_gain=8.0, sigma_deg=4.0, evidence=False)
    assert g[12, 65] == pytest.approx(8.0, rel=1e-4)  # inside: the full gain
    assert g[12, 10] == pytest.approx(1.0, abs=1e-4)  # far away: untouched
    assert np.all(g[34:] == 1.0)  # below the horizon blend: never expanded (paper §3.1)
    out = expand_highlights(img, max_gain=8.0, evidence=False)
    np.testing.assert_allclose(out, img * g[..., None], rtol=1e-6)
    flat = np.full((64, 128, 3), 0.85, np.float32)  # below the knee: nothing is expanded
    np.testing.assert_array_equal(expand_highlights(flat), flat)
    with pytest.raises(ParameterError, match="max_gain"):
        brightness_enhancement(img, max_gain=0.5)


def test_expansion_only_where_the_sky_around_says_sun():
    # Issue 18 item 2: a clipped region in a coloured (clear, blue) sky is a sun and is expanded; the
    # same region in a grey (overcast) sky stays as filmed; each region is judged on its own ring.
    blue = np.broadcast_to(np.array([0.15, 0.3, 0.6], np.float32), (64, 128, 3)).copy()
    grey = np.broadcast_to(np.array([0.5, 0.5, 0.5], np.float32), (64, 128, 3)).copy()
    for img in (blue, grey):
        img[8:14, 50:60] = 1.0
    assert brightness_enhancement(blue)[11, 55] == pytest.approx(8.0, rel=1e-3)
    np.testing.assert_array_equal(expand_highlights(grey), grey)
    both = grey.copy()
    both[:, 80:] = blue[:, 80:]
    both[8:14, 100:110] = 1.0
    g = brightness_enhancement(both)
    assert g[11, 55] == 1.0 and g[11, 105] == pytest.approx(8.0, rel=1e-3)


def test_sun_leaves_the_ibl_exactly_once():
    # IBL (brute force of what is left) + the directional sun = the frame's own irradiance.
    sky = downsample_area(analytic_sky(SKIES[3], 512, supersample=2), 256, 128)
    lighting = analyse_frame(sky)
    from uwmr.analysis.frame import split_sun
    from uwmr.analysis.sun import detect_region

    remainder, sun = split_sun(detect_region(sky))
    assert angle_deg(sun.direction, lighting.sun.direction) < 1e-6
    e = brute_force_irradiance(remainder, N) + np.maximum(N @ np.asarray(sun.direction), 0)[..., None] * (
        np.asarray(sun.color) * sun.intensity)
    shape, level = shape_and_level(e, brute_force_irradiance(sky, N))
    assert shape < 0.003 and abs(level - 1.0) < 0.003


# ------------------------------------------------------------------------------- the figures
@pytest.mark.parametrize("name", [s.name for s in SKIES])
def test_hdr_skies_shape_level_and_sun(skies, name):
    sky = skies[name]
    spec = next(s for s in SKIES if s.name == name)
    lighting = analyse_frame(downsample_area(sky, 256, 128))
    shape, level = shape_and_level(ours(lighting), brute_force_irradiance(downsample_area(sky, 256, 128), N))
    print(f"{name}: shape {shape:.2%} level {level:.3f}")
    assert shape <= 0.03 and abs(level - 1.0) <= 0.05
    assert angle_deg(lighting.sun.direction, direction(spec.sun_elevation, spec.sun_azimuth)) <= 2.0


@pytest.mark.parametrize("yaw", [0, 90])
def test_hdr_quarry_shape_and_level(quarry, yaw):
    pano = downsample_area(yaw_panorama(quarry, yaw), 256, 128)
    shape, level = shape_and_level(ours(analyse_frame(pano)), brute_force_irradiance(pano, N))
    print(f"quarry yaw {yaw}: shape {shape:.2%} level {level:.3f}")
    assert shape <= 0.03 and abs(level - 1.0) <= 0.05


@pytest.mark.parametrize("curve", list(CURVES))
def test_8bit_default_never_worse_than_itm_off(skies, curve):
    for name, sky in skies.items():
        truth = brute_force_irradiance(downsample_area(sky, 256, 128), N)
        img, k = camera_copy(sky, curve, 98.0)
        on = shape_and_level(renderer_irradiance(img, N)[0], k * truth)
        off = shape_and_level(renderer_irradiance(img, N, itm=False)[0], k * truth)
        print(f"{name} {curve}: default {on[0]:.1%} ({on[1]:.2f}), itm off {off[0]:.1%} ({off[1]:.2f})")
        assert on[0] <= off[0] + 0.01


@pytest.mark.parametrize("name", ["clear_high", "clear_low", "hazy_sunset"])
def test_sun_direction_from_clipped_copies(skies, name):
    # hazy_high's 8-bit copy is grey around its clipped blob (ring saturation 0.02, as the overcast
    # panorama's): the evidence says "no sun" and it stays as filmed (next test).
    # hazy_sunset's clipped blob is cut by the horizon: its centroid is 6.1 deg too high, the
    # centroid of its white core (every channel clipped) 3.6 deg.
    spec = next(s for s in SKIES if s.name == name)
    img, _ = camera_copy(skies[name], "clip", 98.0)
    est = analyse_frame(img).sun  # the 8-bit path with the default expansion
    assert est.found
    assert angle_deg(est.direction, direction(spec.sun_elevation, spec.sun_azimuth)) <= 4.0


def test_grey_hazy_sky_is_left_as_filmed(skies):
    img, _ = camera_copy(skies["hazy_high"], "clip", 98.0)
    on, _ = renderer_irradiance(img, N)
    off, _ = renderer_irradiance(img, N, itm=False)
    np.testing.assert_allclose(on, off, rtol=1e-6)


def test_sun_direction_from_clipped_quarry(quarry):
    pano = downsample_area(quarry, 256, 128)
    y = luminance(pano)
    peak = equirect_directions(256, 128)[np.unravel_index(np.argmax(y), y.shape)]
    img, _ = camera_copy(quarry, "clip", 98.0)
    est = analyse_frame(img).sun
    assert est.found and angle_deg(est.direction, peak) <= 4.0


def test_sun_direction_is_the_white_core_of_the_region():
    # A region whose channels all clipped only in its lower part (a coloured halo clips in red
    # first): the direction is the white core's centroid; without a white core, the region's.
    from uwmr.analysis.sun import _core_direction

    h, w = 32, 64
    hdr = np.zeros((h, w, 3))
    region = np.zeros((h, w), bool)
    region[8:14, 20:30] = True
    hdr[region] = (1.0, 0.7, 0.4)
    hdr[12:14, 20:30] = 1.0
    yd = luminance(hdr) * solid_angles(w, h)
    d = equirect_directions(w, h).astype(np.float64)
    core = np.zeros_like(region)
    core[12:14, 20:30] = True
    want = (d[core] * yd[core, None]).sum(0)
    got, cored = _core_direction(hdr, yd, region)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert cored
    hdr[12:14, 20:30] = (1.0, 0.7, 0.4)
    want = (d[region] * yd[region, None]).sum(0)
    got, cored = _core_direction(hdr, yd, region)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    assert not cored


def test_hazy_sun_is_found(skies):
    sky = skies["hazy_sunset"]
    y = luminance(sky)
    assert y.max() >= 20.0 * np.percentile(y, 99)  # the "visible hazy sun"
    est = analyse_frame(sky).sun
    assert est.found and angle_deg(est.direction, direction(5, 100)) <= 2.0


def test_small_sun_in_a_bright_hazy_sky_is_found():
    # The case: a sun about 23x the 99th percentile and 60x the median, in a glow and over a
    # bright ground, whose threshold region is only ~3x the median (rejected as "no sun" before).
    d = equirect_directions(512, 256).astype(np.float64)
    s = direction(5, 100)
    th = np.degrees(np.arccos(np.clip(d @ s, -1, 1)))
    up = d[..., 1]
    sky = np.where(up >= 0, 0.8 + 0.6 * (1 - np.clip(up, 0, 1)) ** 3, 0.6)[..., None] * np.array([1, .8, .7])
    sky = sky + ((1.5 * np.exp(-0.5 * (th / 20.0) ** 2)) * (up >= 0))[..., None] * np.array([1, .6, .3])
    p99 = np.percentile(luminance(sky), 99)
    sky = sky + ((th < 0.7) * (up >= 0) * 26 * p99)[..., None] * np.array([1, .8, .6])
    y = luminance(sky)
    assert y.max() >= 20 * np.percentile(y, 99) and y.max() <= 80 * np.median(y)
    lighting = analyse_frame(downsample_area(sky.astype(np.float32), 256, 128))
    assert lighting.sun.found
    assert angle_deg(lighting.sun.direction, s) <= 2.0
    # Only what stands out of the glow becomes the sun: far less than the glow's own light.
    glow_energy = float((luminance(sky) * solid_angles(512, 256) * (th < 30)).sum())
    assert lighting.sun.intensity < 0.2 * glow_energy


def test_gpu_sphere_matches_the_numpy_lighting_model(ctx, tmp_path):
    # The renderer's white rough sphere against model_irradiance with the frame's own SH9 and sun:
    # lib/lighting.glsl + object.frag compute kd E(n) / pi with kd = 1 - F = 0.96, plus a 4 %
    # specular share, so the rendered radiance is ~E/pi to within a few per cent per pixel.
    from uwmr.render.camera import Camera
    from uwmr.scene import ObjectParams

    from .test_render import H, W, env_png, make_scene, render, sphere_model

    def sky(d):
        s = direction(35, 150)  # in front of the sphere, up and to the right behind the camera
        glow = np.exp(-0.5 * (np.degrees(np.arccos(np.clip(d @ s, -1, 1))) / 4.0) ** 2)
        base = np.where(d[..., 1:2] > 0, [70, 110, 160], [60, 50, 40])
        return np.clip(base + 400 * glow[..., None], 0, 255)

    env = env_png(tmp_path / "sky.png", sky, 512, 256)
    model = sphere_model(tmp_path / "sphere.glb", radius=0.5)
    scene = make_scene(tmp_path, env, [ObjectParams(model=str(model), position=[0.0, 0.0, -2.0])],
                       lighting__shadows="false")
    img, r = render(ctx, scene)
    f = r.last_frame
    assert f.sun.found
    cam = Camera(aspect=W / H)
    ys, xs = np.mgrid[0:H, 0:W]
    tx, ty = cam.tan_half()
    d = (cam.forward + ((xs + 0.5) / W * 2 - 1)[..., None] * tx * cam.right
         + (1 - (ys + 0.5) / H * 2)[..., None] * ty * cam.up)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.array([0.0, 0.0, -2.0])
    b = d @ c
    disc = b * b - (c @ c - (0.5 * 0.9) ** 2)  # stay inside the silhouette
    hit = disc > 0
    n = (d[hit] * (b[hit] - np.sqrt(b[hit] ** 2 - (c @ c - 0.25)))[:, None] - c) / 0.5
    want = model_irradiance(f.sh9, f.sun_dir, f.sun_irradiance, n, ambient=f.ambient) / np.pi
    got = srgb_to_linear(img[hit]).astype(np.float64)
    assert want.max() < 1.0  # nothing clips in the output
    shape, level = shape_and_level(got, want)
    print(f"GPU sphere vs numpy model: shape {shape:.2%}, level {level:.3f}")
    assert shape < 0.04 and 0.94 < level < 1.04


@pytest.mark.parametrize("curve", ["clip", "gamma"])
@pytest.mark.parametrize("name", ["hazy_high", "hazy_sunset", "quarry yaw 0", "quarry yaw 90"])
def test_8bit_level_where_the_clipped_sun_is_not_most_of_the_light(skies, request, name, curve):
    # Linear-below-clip copies keep the frame's exposure: the white sphere is as bright as the
    # frame says (within 15 %) wherever the clipped sun is not most of the light. The clear skies
    # (the sun 3/4 of the light, 55-76x the clipped energy) cannot be: see docs/LIGHTING.md.
    if name.startswith("quarry"):
        pano = yaw_panorama(request.getfixturevalue("quarry"), float(name.split()[-1]))
    else:
        pano = skies[name]
    truth = brute_force_irradiance(downsample_area(pano, 256, 128), N)
    img, k = camera_copy(pano, curve, 98.0)
    shape, level = shape_and_level(renderer_irradiance(img, N)[0], k * truth)
    print(f"{name} {curve}: shape {shape:.1%} level {level:.2f}")
    assert abs(level - 1.0) <= 0.15


# ------------------------------------------------- the zenith sun and the sun above half float
def test_downsample_equirect_keeps_every_irradiance():
    from uwmr.analysis.equirect import downsample_equirect

    sky = analytic_sky(SkySpec("z", 89, 150, 0.27, 8e4, 4000, 2.5), 512, supersample=2)
    def e(img):
        return (luminance(img) * solid_angles(img.shape[1], img.shape[0])).sum()
    small = downsample_equirect(sky, 128, 64)
    assert e(small) == pytest.approx(e(sky), rel=1e-4)  # sum L dOmega kept at the pole
    assert abs(e(downsample_area(sky, 128, 64)) / e(sky) - 1) > 0.1  # the plain mean does not


@pytest.mark.parametrize("el", [80, 85, 89])
def test_hdr_zenith_sun_against_brute_force(el):
    from uwmr.analysis.equirect import downsample_equirect

    sky = analytic_sky(SkySpec("z", el, 150, 0.27, 8e4, 4000, 2.5), 512, supersample=2)
    truth = brute_force_irradiance(sky, N)  # full resolution, exact solid angles
    shape, level = shape_and_level(ours(analyse_frame(downsample_equirect(sky, 256, 128))), truth)
    print(f"zenith sun {el} deg: shape {shape:.2%} level {level:.3f}")
    assert shape <= 0.03 and abs(level - 1.0) <= 0.05


def _gpu_white_sphere(ctx, tmp_path, sky):
    """The renderer's white rough sphere (no shadows) over a float HDR frame: (normals, linear
    radiance, the frame's lighting)."""
    from uwmr.render.camera import Camera
    from uwmr.render.pipeline import Renderer
    from uwmr.scene import ObjectParams

    from .test_render import H, W, make_scene, sphere_model

    truth_max = float(brute_force_irradiance(downsample_area(sky, 64, 32), np.array([[0, 1.0, 0]])).max())
    k = 0.7 * np.pi / truth_max  # the output exposure that keeps the sphere below white
    model = sphere_model(tmp_path / "sphere.glb", radius=0.5)
    scene = make_scene(tmp_path, tmp_path / "unused.hdr",
                       [ObjectParams(model=str(model), position=[0.0, 0.0, -2.0])],
                       lighting__shadows="false", output__exposure=f"{k:.6g}")
    r = Renderer(ctx, scene)
    try:
        rgba = np.concatenate([sky, np.ones(sky.shape[:2] + (1,), np.float32)], -1)
        img = r.render(rgba, 0.0)[..., :3]
        f = r.last_frame
    finally:
        r.release()
    cam = Camera(aspect=W / H)
    ys, xs = np.mgrid[0:H, 0:W]
    tx, ty = cam.tan_half()
    d = (cam.forward + ((xs + 0.5) / W * 2 - 1)[..., None] * tx * cam.right
         + (1 - (ys + 0.5) / H * 2)[..., None] * ty * cam.up)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    c = np.array([0.0, 0.0, -2.0])
    b = d @ c
    hit = b * b - (c @ c - 0.45 ** 2) > 0
    n = (d[hit] * (b[hit] - np.sqrt(b[hit] ** 2 - (c @ c - 0.25)))[:, None] - c) / 0.5
    return n, srgb_to_linear(img[hit]).astype(np.float64) / k, f


@pytest.mark.parametrize("el,radiance", [(85, 8e4), (89, 8e4), (55, 1.6e5)])
def test_gpu_path_zenith_sun_and_sun_above_half_float(ctx, tmp_path, el, radiance):
    # Issue 18: the GPU path made an 85 deg sun 23-37 % too bright (the sun's mip-averaged glossy
    # reflection, weighted by 1/cos(latitude)) and a sun above 65 504 black or dark (half-float
    # textures): the frame's light must match the brute force and the image the model.
    sky = analytic_sky(SkySpec("z", el, 150, 0.27, radiance, 4000, 2.5), 512, supersample=2)
    assert radiance < 1e5 or sky.max() > 65504  # some texel is above half float
    n, got, f = _gpu_white_sphere(ctx, tmp_path, sky)
    truth = brute_force_irradiance(sky, n) / np.pi
    light = model_irradiance(f.sh9, f.sun_dir, f.sun_irradiance, n, ambient=f.ambient) / np.pi
    s_l, l_l = shape_and_level(light, truth)
    s_g, l_g = shape_and_level(got, truth)
    print(f"el {el} L {radiance:g}: GPU light {s_l:.2%} / {l_l:.3f}, GPU image {s_g:.2%} / {l_g:.3f}")
    assert s_l <= 0.03 and abs(l_l - 1.0) <= 0.05
    assert s_g <= 0.04 and abs(l_g - 1.0) <= 0.05  # plus the 4 % Fresnel share of the image


# -------------------------------------------------------------- the sun's energy from shadows
@pytest.mark.parametrize("spec", [SKIES[0], SKIES[1], SkySpec("mid", 35, 150, 0.27, 8e4, 4000, 2.5)],
                         ids=lambda s: s.name)
def test_sun_from_shadows_on_a_generated_scene(spec):
    from uwmr.analysis.equirect import downsample_equirect
    from uwmr.analysis.reference import shadow_scene
    from uwmr.analysis.shadows import sun_from_shadows

    img, e_sun = shadow_scene(spec, caster=True)
    lit = analyse_frame(downsample_equirect(img, 256, 128))
    est = sun_from_shadows(img, lit.sun.direction, lit.sun.color, lit.sh9)
    assert est.source == "shadows" and est.pairs >= 20
    # From the HDR the ratio law holds: E_sun within 10 % of the truth.
    assert np.mean(est.irradiance) / np.mean(e_sun) == pytest.approx(1.0, abs=0.1)
    # The 8-bit copy: shadows give far more of the clipped sun than the expansion does (its sky
    # light near the sun is clipped too, so E_sky and the estimate are low: docs/LIGHTING.md).
    u8, k = camera_copy(img, "clip", 98.0)
    lin = srgb_to_linear(u8)
    lit8 = analyse_frame(expand_highlights(downsample_equirect(lin, 256, 128)))
    est8 = sun_from_shadows(lin, lit8.sun.direction, lit8.sun.color, lit8.sh9)
    ratio = np.mean(est8.irradiance) / (k * np.mean(e_sun))
    print(f"{spec.name}: HDR {np.mean(est.irradiance) / np.mean(e_sun):.3f}, 8-bit {ratio:.3f} "
          f"({est8.pairs} pairs), expansion {lit8.sun.intensity / (k * np.mean(e_sun)):.3f}")
    assert est8.source == "shadows" and ratio > 2.5 * lit8.sun.intensity / (k * np.mean(e_sun))
    # Without the caster nothing straddles a shadow edge: it abstains.
    bare, _ = shadow_scene(spec, caster=False)
    none = sun_from_shadows(bare, lit.sun.direction, lit.sun.color, lit.sh9)
    assert none.source == "none" and none.irradiance is None and none.pairs < 20


@pytest.mark.parametrize("spec", [SKIES[0], SkySpec("mid", 35, 150, 0.27, 8e4, 4000, 2.5)],
                         ids=lambda s: s.name)
def test_sun_from_shadows_on_textured_ground(spec):
    """Pebbles (a 20 % per-pixel texture): the box's shadow edge is still found, texture alone is not."""
    from uwmr.analysis.equirect import downsample_equirect
    from uwmr.analysis.reference import shadow_scene
    from uwmr.analysis.shadows import sun_from_shadows

    for caster in (True, False):
        img, e_sun = shadow_scene(spec, caster=caster, texture=0.2)
        lit = analyse_frame(downsample_equirect(img, 256, 128))
        est = sun_from_shadows(img, lit.sun.direction, lit.sun.color, lit.sh9)
        if caster:  # measured 0.94-1.02
            assert est.source == "shadows"
            assert np.mean(est.irradiance) / np.mean(e_sun) == pytest.approx(1.0, abs=0.15)
        else:
            assert est.source == "none" and est.pairs == 0 and "shadow edges" in est.reason


def test_sun_from_shadows_abstains_for_a_low_sun():
    from uwmr.analysis.shadows import sun_from_shadows

    img = np.full((64, 128, 3), 0.3)
    est = sun_from_shadows(img, direction(3, 0), (1, 1, 1), np.eye(9, 3))
    assert est.source == "none" and "too low" in est.reason


def test_detect_sun_json_reports_the_energy_source(tmp_path):
    import json

    from PIL import Image

    from uwmr.analysis.reference import shadow_scene

    from .test_cli import run_cli

    spec = SkySpec("mid", 35, 150, 0.27, 8e4, 4000, 2.5)
    for caster, want in ((True, "shadows"), (False, "expansion")):
        img, _ = shadow_scene(spec, caster=caster)
        u8, _ = camera_copy(img, "clip", 98.0)
        path = tmp_path / f"scene_{caster}.png"
        Image.fromarray(u8).save(path)
        code, out, err = run_cli("detect-sun", path, "--json")
        assert code == 0, err
        energy = json.loads(out)["energy"]
        assert energy["source"] == want
        assert (energy["pairs"] >= 20) == caster and (energy["irradiance"] is not None) == caster


def test_debug_view_draws_the_pairs():
    from uwmr.analysis.equirect import downsample_equirect
    from uwmr.analysis.reference import shadow_scene
    from uwmr.analysis.shadows import sun_from_shadows
    from uwmr.viewer.debug import draw_pairs

    img, _ = shadow_scene(SkySpec("mid", 35, 150, 0.27, 8e4, 4000, 2.5), caster=True)
    small = downsample_equirect(img, 256, 128)
    lit = analyse_frame(small)
    est = sun_from_shadows(small, lit.sun.direction, lit.sun.color, lit.sh9)
    out = draw_pairs(np.clip(small, 0, 1), est)
    assert out.shape == (128, 256, 4) and est.pairs >= 20
    lit_px, shadow_px = est.pixels[:, 0], est.pixels[:, 1]
    assert np.all(out[shadow_px[:, 1], shadow_px[:, 0], :3] == (255, 0, 0))
    green = np.all(out[..., :3] == (0, 255, 0), axis=-1)
    assert green[lit_px[:, 1], lit_px[:, 0]].sum() >= len(lit_px) // 2  # unless also a shadow pixel


@pytest.mark.parametrize("width", [512, 1024, 2048], ids=["2-taps", "4-taps", "8-taps"])
@pytest.mark.parametrize("el", [30, 85])
def test_gpu_texel_taps_of_an_hdr_frame_are_the_solid_angle_average(ctx, width, el):
    """The GPU's analysis input from a linear HDR frame (one tap per texel, each weighing its solid
    angle) is the numpy solid-angle weighted area average, at 2, 4 and 8 texels per output pixel,
    for a sun high and near the zenith: pixel by pixel, and the sphere's sum L dΩ (issue 27)."""
    from uwmr.analysis.equirect import downsample_equirect
    from uwmr.render.passes import AnalysisPass

    sky = analytic_sky(SkySpec("t", el, 150, 0.27, 8e4, 4000, 2.5), width, supersample=1)
    h, w = sky.shape[:2]
    rgba = np.concatenate([sky, np.ones((h, w, 1))], axis=2).astype(np.float32)
    tex = ctx.texture((w, h), 4, data=rgba.tobytes(), dtype="f4")
    tex.repeat_x, tex.repeat_y = True, False
    analysis = AnalysisPass(ctx, 256, 128)
    try:
        got = analysis.render(tex, mipmapped=False, texel_taps=True)
    finally:
        analysis.release()
        tex.release()
    want = downsample_equirect(sky, 256, 128)
    def energy(img):
        return float((luminance(img) * solid_angles(256, 128)).sum())
    assert energy(got) == pytest.approx(energy(want), rel=2e-3)
    scale = np.abs(want).max()
    np.testing.assert_allclose(got, want, atol=2e-3 * scale, rtol=1e-3)
