"""Tests for the numpy water references: Gerstner waves (paper §3.2, eq. 1) and the HG phase."""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwmr.errors import ParameterError
from uwmr.scene import WaterParams
from uwmr.water import (
    Wave,
    displace,
    height_field,
    henyey_greenstein,
    make_waves,
    single_wave_height,
    sun_phase,
)

RNG = np.random.default_rng(1234)


def _random_points(n=200):
    x = RNG.uniform(-20.0, 20.0, n)
    z = RNG.uniform(-20.0, 20.0, n)
    t = RNG.uniform(0.0, 100.0, n)
    return x, z, t


# --- eq. 1 -------------------------------------------------------------------------------------

def test_single_sine_wave_matches_eq1_height_by_hand():
    (wave,) = make_waves(WaterParams(steepness=0.0, seed=7), count=1)
    assert wave.steepness == 0.0
    x, z, t = _random_points()
    w = 2.0 * math.pi / wave.wavelength
    for xi, zi, ti in zip(x[:20], z[:20], t[:20]):
        pos, _ = displace([wave], xi, zi, ti)
        expected = single_wave_height(xi, zi, ti, wave.amplitude, w, wave.speed * w, wave.direction)
        assert pos[1] == pytest.approx(float(expected), abs=1e-12)
        # Q = 0: no horizontal displacement.
        assert pos[0] == pytest.approx(xi, abs=1e-12)
        assert pos[2] == pytest.approx(zi, abs=1e-12)
    # Vectorised call agrees with the scalar oracle too.
    pos, _ = displace([wave], x, z, 3.25)
    np.testing.assert_allclose(
        pos[:, 1], single_wave_height(x, z, 3.25, wave.amplitude, w, wave.speed * w, wave.direction),
        atol=1e-12)


def test_single_steep_wave_horizontal_rows_by_hand():
    a = math.radians(37.0)
    D = (math.cos(a), math.sin(a))
    A, lam, Q, c = 0.2, 3.0, 0.7, 1.9
    wave = Wave(direction=D, wavelength=lam, amplitude=A, steepness=Q, speed=c)
    w = 2.0 * math.pi / lam
    phi = c * w
    x, z, t = _random_points()
    pos, _ = displace([wave], x, z, t)
    theta = w * (D[0] * x + D[1] * z) + phi * t
    np.testing.assert_allclose(pos[:, 0], x + Q * A * D[0] * np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(pos[:, 2], z + Q * A * D[1] * np.cos(theta), atol=1e-12)
    np.testing.assert_allclose(pos[:, 1], A * np.sin(theta), atol=1e-12)


def test_wave_moves_at_its_phase_speed():
    wave = Wave(direction=(0.0, 1.0), wavelength=4.0, amplitude=0.1, steepness=0.0, speed=2.5)
    z = np.linspace(0.0, 4.0, 9)
    p0, _ = displace([wave], 0.0, z, 0.0)
    p1, _ = displace([wave], 0.0, z + 2.5 * 0.8, 0.8)  # the crest has moved speed * t along D
    np.testing.assert_allclose(p1[:, 1], p0[:, 1], atol=1e-12)


@pytest.mark.parametrize("params", [WaterParams(), WaterParams(amplitude=3.0, steepness=2.0, seed=5)])
def test_normals_unit_and_perpendicular_to_surface(params):
    waves = make_waves(params)
    x, z, _ = _random_points(300)
    t = 2.7
    _, n = displace(waves, x, z, t)
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-12)
    assert np.all(n[:, 1] > 0)
    h = 1e-5
    tx = (displace(waves, x + h, z, t)[0] - displace(waves, x - h, z, t)[0]) / (2 * h)
    tz = (displace(waves, x, z + h, t)[0] - displace(waves, x, z - h, t)[0]) / (2 * h)
    tx /= np.linalg.norm(tx, axis=-1, keepdims=True)
    tz /= np.linalg.norm(tz, axis=-1, keepdims=True)
    assert np.max(np.abs(np.sum(n * tx, axis=-1))) < 1e-6
    assert np.max(np.abs(np.sum(n * tz, axis=-1))) < 1e-6


def test_gpugems_normals_exact_for_one_wave_first_order_for_many():
    wave = Wave(direction=(0.6, 0.8), wavelength=2.0, amplitude=0.1, steepness=0.8, speed=1.0)
    x, z, t = _random_points()
    _, ne = displace([wave], x, z, t)
    _, ng = displace([wave], x, z, t, normal_model="gpugems")
    np.testing.assert_allclose(ng, ne, atol=1e-12)
    waves = make_waves(WaterParams())
    _, ne = displace(waves, x, z, 1.0)
    _, ng = displace(waves, x, z, 1.0, normal_model="gpugems")
    angle = np.degrees(np.arccos(np.clip(np.sum(ne * ng, axis=-1), -1.0, 1.0)))
    assert angle.max() < 5.0
    with pytest.raises(ParameterError):
        displace(waves, x, z, 1.0, normal_model="bogus")


def test_zero_amplitude_is_flat():
    waves = make_waves(WaterParams(amplitude=0.0))
    x, z, t = _random_points()
    pos, n = displace(waves, x, z, t)
    np.testing.assert_array_equal(pos[:, 1], 0.0)
    np.testing.assert_allclose(pos[:, 0], x, atol=0)
    np.testing.assert_allclose(pos[:, 2], z, atol=0)
    np.testing.assert_array_equal(n, np.broadcast_to([0.0, 1.0, 0.0], n.shape))
    hf, nf = height_field(waves, 8.0, 32, 1.0)
    assert np.all(hf == 0.0)
    np.testing.assert_array_equal(nf, np.broadcast_to(np.float32([0, 1, 0]), nf.shape))


# --- wave generation (§3.2) --------------------------------------------------------------------

def test_ten_waves_roughly_equal():
    waves = make_waves(WaterParams())
    assert len(waves) == 10
    lam = np.array([w.wavelength for w in waves])
    amp = np.array([w.amplitude for w in waves])
    q = np.array([w.steepness for w in waves])
    assert np.all((lam >= 2.5 * 0.8) & (lam <= 2.5 * 1.2))
    assert np.all((amp >= 0.03 * 0.8) & (amp <= 0.03 * 1.2))
    assert np.all((q >= 0.5 * 0.8) & (q <= 0.5 * 1.2))
    assert len(set(lam)) == 10  # varied, not identical
    for w in waves:
        assert math.hypot(*w.direction) == pytest.approx(1.0)
        k = 2 * math.pi / w.wavelength
        assert w.speed == pytest.approx(math.sqrt(9.81 / k))  # deep-water phase speed


def test_global_multipliers():
    base = make_waves(WaterParams())
    scaled = make_waves(WaterParams(amplitude=2.0, wavelength=1.5, speed=3.0, steepness=0.5))
    for b, s in zip(base, scaled):
        assert s.amplitude == pytest.approx(2.0 * b.amplitude)
        assert s.wavelength == pytest.approx(1.5 * b.wavelength)
        assert s.steepness == pytest.approx(0.5 * b.steepness)
        assert s.speed == pytest.approx(3.0 * math.sqrt(1.5) * b.speed)  # dispersion, then x speed
        assert s.direction == pytest.approx(b.direction)


def test_steepness_clamped_against_loops():
    waves = make_waves(WaterParams(amplitude=10.0, wavelength=0.5, steepness=2.0))
    total = sum(w.steepness * (2 * math.pi / w.wavelength) * w.amplitude for w in waves)
    assert total <= 1.0 + 1e-9
    assert all(0.0 <= w.steepness <= 1.0 for w in waves)


def test_alignment_zero_aligns_every_wave_to_direction():
    waves = make_waves(WaterParams(alignment=0.0, direction=30.0))
    for w in waves:
        assert w.direction == pytest.approx((math.cos(math.radians(30)), math.sin(math.radians(30))))
    spread = make_waves(WaterParams(alignment=1.0, direction=30.0))
    assert len({round(math.atan2(w.direction[1], w.direction[0]), 6) for w in spread}) == 10


def test_direction_rotates_every_wave():
    a = make_waves(WaterParams(direction=10.0, alignment=0.7))
    b = make_waves(WaterParams(direction=100.0, alignment=0.7))
    for wa, wb in zip(a, b):
        dx, dz = wa.direction
        assert wb.direction == pytest.approx((-dz, dx), abs=1e-12)  # +90°: (x, z) -> (-z, x)
        assert wb.wavelength == wa.wavelength and wb.amplitude == wa.amplitude


def test_seeded():
    assert make_waves(WaterParams(seed=3)) == make_waves(WaterParams(seed=3))
    assert make_waves(WaterParams(seed=3)) != make_waves(WaterParams(seed=4))


def test_bad_arguments():
    with pytest.raises(ParameterError):
        make_waves(WaterParams(), count=0)
    with pytest.raises(ParameterError):
        make_waves(WaterParams(wavelength=0.0))
    with pytest.raises(ParameterError):
        displace([], 0.0, 0.0)
    waves = make_waves()
    with pytest.raises(ParameterError):
        height_field(waves, 8.0, 32, tile_fraction=0.3)
    with pytest.raises(ParameterError):
        height_field(waves, -1.0, 32)
    with pytest.raises(ParameterError):
        height_field(waves, 8.0, 32, sampling="grid")


# --- seamless tiling (§3.2) --------------------------------------------------------------------

def _seam_ratio(field: np.ndarray, axis: int) -> float:
    interior = np.abs(np.diff(field, axis=axis)).mean()
    seam = np.abs(np.take(field, 0, axis=axis) - np.take(field, -1, axis=axis)).mean()
    return float(seam / interior)


@pytest.mark.parametrize("params", [WaterParams(), WaterParams(seed=2, direction=45.0),
                                    WaterParams(seed=9, alignment=1.0)])
def test_height_field_tiles_seamlessly(params):
    waves = make_waves(params)
    h, n = height_field(waves, params.tile_size, 64, t=1.7)
    assert h.shape == (64, 64) and h.dtype == np.float32
    assert n.shape == (64, 64, 3) and n.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(n, axis=-1), 1.0, atol=1e-5)
    for axis in (0, 1):
        assert _seam_ratio(h, axis) <= 1.5
        assert _seam_ratio(n[..., 0], axis) <= 1.5
        assert _seam_ratio(n[..., 2], axis) <= 1.5


def test_raw_field_does_not_tile():
    params = WaterParams()
    waves = make_waves(params)
    raw, _ = height_field(waves, params.tile_size, 64, t=1.7, tile_fraction=1.0)
    tiled, _ = height_field(waves, params.tile_size, 64, t=1.7)
    for axis in (0, 1):
        assert _seam_ratio(raw, axis) > 3.0
        assert _seam_ratio(raw, axis) > 3.0 * _seam_ratio(tiled, axis)


def test_height_field_outside_band_is_the_surface():
    params = WaterParams()
    waves = make_waves(params)
    res, size = 64, 8.0
    band = round(res * (1 / 0.9 - 1))  # 7 texels wrapped and blended
    c = (np.arange(res) + 0.5) * size / res
    xs, zs = np.meshgrid(c, c, indexing="xy")
    # "rest" sampling: the texel is the surface point whose rest position it is.
    h, n = height_field(waves, size, res, t=0.4, sampling="rest")
    pos, nrm = displace(waves, xs, zs, 0.4)
    np.testing.assert_allclose(h[band:, band:], pos[band:, band:, 1], atol=1e-6)
    np.testing.assert_allclose(n[band:, band:], nrm[band:, band:], atol=1e-6)


def test_height_field_world_sampling_is_height_above_texel():
    # One steep wave along x: the displaced profile (x', y') from a dense rest grid, interpolated
    # at the texel x, must equal the "world" height field away from the blend band.
    wave = Wave(direction=(1.0, 0.0), wavelength=2.0, amplitude=0.15, steepness=0.9, speed=1.0)
    res, size, t = 64, 8.0, 0.3
    band = round(res * (1 / 0.9 - 1))
    xr = np.linspace(-1.0, 10.0, 200001)
    pos, _ = displace([wave], xr, 0.0, t)
    h, _ = height_field([wave], size, res, t=t)
    c = (np.arange(res) + 0.5) * size / res
    expected = np.interp(c, pos[:, 0], pos[:, 1])
    np.testing.assert_allclose(h[band + 1, band:], expected[band:], atol=1e-5)
    h_rest, _ = height_field([wave], size, res, t=t, sampling="rest")
    assert np.abs(h_rest - h).max() > 1e-2  # the two samplings really differ for Q > 0


# --- Henyey-Greenstein (god rays) -------------------------------------------------------------

@pytest.mark.parametrize("g", [-0.5, 0.0, 0.5, 0.9])
def test_hg_normalised_over_sphere(g):
    mu = np.linspace(-1.0, 1.0, 200001)
    p = henyey_greenstein(mu, g)
    total = 2.0 * math.pi * np.trapezoid(p, mu)
    assert total == pytest.approx(1.0, rel=0.01)


def test_hg_isotropic_and_peaks():
    np.testing.assert_allclose(henyey_greenstein(np.linspace(-1, 1, 11), 0.0), 1 / (4 * math.pi))
    mu = np.linspace(-1.0, 1.0, 1001)
    assert np.argmax(henyey_greenstein(mu, 0.6)) == len(mu) - 1  # forward peak for g > 0
    assert np.argmax(henyey_greenstein(mu, -0.6)) == 0  # backward peak for g < 0
    assert np.all(np.diff(henyey_greenstein(mu, 0.6)) > 0)
    g = 0.6
    assert float(henyey_greenstein(1.0, g)) == pytest.approx((1 + g) / (4 * math.pi * (1 - g) ** 2))


def test_sun_phase_convention_looking_at_sun_is_forward():
    sun = np.array([0.3, 0.9, -0.2])
    g = 0.6
    towards = sun_phase(sun * 5.0, sun, g)
    away = sun_phase(-sun, sun, g)
    assert float(towards) == pytest.approx(float(henyey_greenstein(1.0, g)))
    assert float(towards) > float(away)


@pytest.mark.parametrize("g", [1.0, -1.0, 1.5, float("nan"), "x"])
def test_hg_bad_g(g):
    with pytest.raises(ParameterError):
        henyey_greenstein(0.5, g)
