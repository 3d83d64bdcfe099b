"""The GPU water surface and caustic map against the numpy references (paper §3.2)."""

import math

import numpy as np
import pytest

from uwmr.scene import CausticsParams, WaterParams
from uwmr.water.caustics import (
    ETA,
    MAX_ZENITH,
    CausticPass,
    caustic_light,
    caustic_offsets,
    caustic_uv,
    refract,
    vertex_intensity,
)
from uwmr.water.detail import detail_slopes
from uwmr.water.gerstner import height_field, make_waves
from uwmr.water.surface import WaterPass

RES = 128


@pytest.fixture(scope="module")
def water(ctx):
    p = WaterPass(ctx, RES)
    yield p
    p.release()


@pytest.fixture(scope="module")
def caustics(ctx):
    p = CausticPass(ctx, 256, 128)
    yield p
    p.release()


def caustic_map(water, caustics, t=0.0, sun=(0.0, 1.0, 0.0), resolution=256, grid=128,
                normalize=True, **kw):
    wp = WaterParams(resolution=RES, **kw)
    cp = CausticsParams(resolution=resolution, grid=grid)
    s = np.asarray(sun, float) / np.linalg.norm(sun)
    caustics.draw(water.draw(wp, t), wp, cp, s, normalize=normalize)
    return caustics.read()


@pytest.mark.parametrize("params", [{}, {"amplitude": 3.0, "steepness": 2.0}, {"steepness": 0.0},
                                    {"wavelength": 1.6, "speed": 0.5, "direction": 30.0, "alignment": 0.8,
                                     "seed": 5, "tile_size": 6.0}])
def test_gpu_height_matches_the_reference_at_three_times(water, params):
    wp = WaterParams(resolution=RES, detail_strength=0.0, **params)
    waves = make_waves(wp)
    amplitude = max(w.amplitude for w in waves)
    for t in (0.0, 2.5, 600.25):
        water.draw(wp, t)
        height, normal = water.read()
        ref_h, ref_n = height_field(waves, wp.tile_size, RES, t)
        assert np.abs(height - ref_h).max() < 1e-3 * amplitude, t
        assert np.abs(normal - ref_n).max() < 1e-3, t


def test_detail_maps_tilt_the_normals_only(water):
    base = WaterParams(resolution=RES, detail_strength=0.0)
    detail = WaterParams(resolution=RES, detail_strength=0.5)
    water.draw(base, 1.0)
    h0, n0 = water.read()
    water.draw(detail, 1.0)
    h1, n1 = water.read()
    assert np.array_equal(h0, h1)
    tilt = np.degrees(np.arccos(np.clip((n0 * n1).sum(-1), -1, 1)))
    assert 0.5 < tilt.mean() < 10
    # They scroll: the normals change with time even without Gerstner waves.
    still = WaterParams(resolution=RES, amplitude=0.0, detail_strength=0.5)
    water.draw(still, 0.0)
    a = water.read()[1]
    water.draw(still, 1.0)
    b = water.read()[1]
    assert np.abs(a - b).max() > 0.01


def test_detail_map_repeats_exactly():
    s = detail_slopes(64)
    inner = np.abs(np.diff(s, axis=1)).mean()
    assert np.abs(s[:, 0] - s[:, -1]).mean() < 1.5 * inner
    assert np.allclose(np.sqrt((s ** 2).mean(axis=(0, 1))), 1.0)


def test_refraction_round_trip_and_critical_angle():
    sun = np.array([0.4, 0.8, -0.3])
    sun /= np.linalg.norm(sun)
    light, air = caustic_light(sun)
    assert np.allclose(light, sun)
    # The air direction refracted through flat water is the detected (under-water) direction.
    assert np.allclose(refract(air, np.array([0.0, 1.0, 0.0]), ETA), -sun, atol=1e-9)
    # Snell: sin(air) = 1.33 sin(water).
    assert math.isclose(math.hypot(air[0], air[2]), 1.33 * math.hypot(sun[0], sun[2]), rel_tol=1e-9)
    low, _ = caustic_light([1.0, 0.2, 0.0])
    assert math.isclose(math.degrees(math.acos(low[1])), MAX_ZENITH, abs_tol=1e-6)
    down, _ = caustic_light([0.0, -1.0, 0.0])
    assert np.allclose(down, [0, 1, 0])


def test_caustic_uv_follows_the_light_up_to_the_surface():
    light = np.array([0.3, 0.9, 0.1])
    light /= np.linalg.norm(light)
    p = np.array([1.0, -2.0, 0.5])
    uv = caustic_uv(p, light, water_depth=5.0, tile_size=8.0)
    surface = p + light * (7.0 / light[1])
    assert np.allclose(uv, surface[[0, 2]] / 8.0)
    # Points on one light ray share their uv.
    assert np.allclose(caustic_uv(p + 1.7 * light, light, 5.0, 8.0), uv)


@pytest.mark.parametrize("focus_depth", [6.0, 2.5])  # the offsets grow with the receiver's depth
def test_gpu_ray_offsets_match_the_reference(water, caustics, focus_depth):
    wp = WaterParams(resolution=RES)
    sun = np.array([0.3, 0.85, -0.2])
    sun /= np.linalg.norm(sun)
    cp = CausticsParams(resolution=256, grid=RES, focus_depth=focus_depth)
    caustics.draw(water.draw(wp, 0.7), wp, cp, sun)
    height, normal = water.read()
    light, air = caustic_light(sun)
    # Grid point k samples the water at uv = k / grid; with grid == resolution that is the
    # bilinear midpoint of four texels.
    n = (normal + np.roll(normal, 1, 0) + np.roll(normal, 1, 1) + np.roll(np.roll(normal, 1, 0), 1, 1)) / 4
    h = (height + np.roll(height, 1, 0) + np.roll(height, 1, 1) + np.roll(np.roll(height, 1, 0), 1, 1)) / 4
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    ref = caustic_offsets(n, h, light, air, cp.focus_depth, max_offset=1e9)
    got = caustics.read_offsets()
    assert np.abs(got - ref).max() < 2e-3 * cp.focus_depth
    assert np.abs(ref).max() > 0.05  # the waves do bend the rays


def test_vertex_intensity_reference():
    g, h = 16, 0.5
    assert np.allclose(vertex_intensity(np.zeros((g, g, 2)), h), 1.0)
    # Spreading the rays uniformly by s in both directions dims the light by 1/s²: offsets that grow
    # linearly with position (a uniform stretch) - periodic except at the wrap, so test inside.
    jj, ii = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    stretch = np.stack([ii * h * 0.25, jj * h * 0.25], -1)
    inner = vertex_intensity(stretch, h)[2:-2, 2:-2]
    assert np.allclose(inner, 1 / 1.25 ** 2)


def test_flat_water_gives_a_map_of_one(water, caustics):
    for sun in ((0, 1, 0), (0.5, 0.8, -0.3)):
        for normalize in (False, True):
            m = caustic_map(water, caustics, sun=sun, amplitude=0.0, detail_strength=0.0,
                            normalize=normalize)
            assert np.abs(m - 1.0).max() <= 0.01


def seam_and_inner_steps(m):
    inner = (np.abs(np.diff(m, axis=1)).mean() + np.abs(np.diff(m, axis=0)).mean()) / 2
    seam = (np.abs(m[:, 0] - m[:, -1]).mean() + np.abs(m[0] - m[-1]).mean()) / 2
    return seam, inner


def test_default_waves_move_light_without_creating_it_and_tile(water, caustics):
    seams, inners = [], []
    for t in (0.0, 1.3, 2.9, 4.4):
        for sun in ((0, 1, 0), (0.4, 0.67, -0.62)):
            m = caustic_map(water, caustics, t=t, sun=sun)
            # Divided by its own mean (the top mip level): 1 up to float rounding, so the
            # division is seen apart from the triangles' own 1-3 % (checked raw below).
            assert abs(m.mean() - 1.0) <= 1e-3, (t, sun, m.mean())
            assert m.min() >= 0.0
            assert m.std() / m.mean() >= 0.2
            s, i = seam_and_inner_steps(m)
            seams.append(s)
            inners.append(i)
    # Before the division by the mean, the caustic triangles alone conserve the light to 3 % at the
    # default grid (256 rays a side over the 8 m tile).
    for sun in ((0, 1, 0), (0.4, 0.67, -0.62)):
        raw = caustic_map(water, caustics, t=1.3, sun=sun, resolution=512, grid=256, normalize=False)
        assert abs(raw.mean() - 1.0) <= 0.03
    # A single seam column is one draw from a heavy-tailed distribution (a bright caustic line
    # across it or not), so the seam is judged over eight maps.
    assert np.mean(seams) <= 1.5 * np.mean(inners)


def orientation(m):
    """Dominant gradient direction of a map (structure tensor), degrees in (-90, 90]."""
    gx = np.roll(m, -1, 1) - np.roll(m, 1, 1)
    gz = np.roll(m, -1, 0) - np.roll(m, 1, 0)
    jxx, jzz, jxz = (gx * gx).mean(), (gz * gz).mean(), (gx * gz).mean()
    return 0.5 * math.degrees(math.atan2(2 * jxz, jxx - jzz))


def test_water_direction_rotates_the_pattern(water, caustics):
    # All waves along one direction: the caustic stripes vary along it only.
    along_x = caustic_map(water, caustics, alignment=0.0, direction=0.0, detail_strength=0.0)
    along_z = caustic_map(water, caustics, alignment=0.0, direction=90.0, detail_strength=0.0)
    assert np.abs(np.diff(along_x, axis=1)).mean() > 20 * np.abs(np.diff(along_x, axis=0)).mean()
    assert np.abs(np.diff(along_z, axis=0)).mean() > 20 * np.abs(np.diff(along_z, axis=1)).mean()
    # The default spread of directions: the pattern's orientation turns with water.direction.
    a0 = orientation(caustic_map(water, caustics, direction=0.0, detail_strength=0.0))
    a90 = orientation(caustic_map(water, caustics, direction=90.0, detail_strength=0.0))
    turn = (a90 - a0) % 180.0
    assert 60.0 <= turn <= 120.0
