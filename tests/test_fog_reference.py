"""Tests for the numpy fog reference (paper §3.2 "Fog", eq. 2, Fig. 6)."""

from __future__ import annotations

import numpy as np
import pytest

from uwmr.analysis.color import luminance, srgb_to_linear
from uwmr.analysis.equirect import downsample_area, equirect_directions
from uwmr.analysis.fog import apply_fog, fill_overexposed, fog_color, fog_texture, overexposed_mask
from uwmr.errors import InputError, ParameterError

RNG = np.random.default_rng(99)


def test_uniform_frame():
    c = np.array([40, 120, 150], dtype=np.uint8)  # water blue, luminance well below 0.5
    frame = np.broadcast_to(c, (64, 128, 3)).copy()
    fog = fog_texture(frame)
    assert fog.shape == (8, 16, 3) and fog.dtype == np.float32
    expected = np.tanh(srgb_to_linear(c).astype(np.float64)) / 1.7
    np.testing.assert_allclose(fog, np.broadcast_to(expected, fog.shape), atol=1e-6)


def test_rgba_frame_alpha_ignored():
    frame = RNG.integers(0, 150, size=(32, 64, 4), dtype=np.uint8)
    np.testing.assert_array_equal(fog_texture(frame), fog_texture(frame[..., :3]))


def test_random_frame_without_overexposure_is_eq2():
    frame = RNG.integers(0, 170, size=(80, 160, 3), dtype=np.uint8)
    lin = srgb_to_linear(frame)
    small = downsample_area(lin, 16, 8)
    assert not overexposed_mask(small, 0.5).any()
    np.testing.assert_allclose(fog_texture(frame), np.tanh(small) / 1.7, atol=1 / 255)
    # Float input is linear already.
    np.testing.assert_allclose(fog_texture(lin), fog_texture(frame), atol=1e-6)
    # darken is eq. 2's s.
    np.testing.assert_allclose(fog_texture(frame, darken=3.0), np.tanh(small) / 3.0, atol=1 / 255)


def _blob_frame():
    """A random dim 16x8 texture with an over-exposed 2x3 blob."""
    img = RNG.uniform(0.02, 0.3, size=(8, 16, 3)).astype(np.float32)
    img[3:5, 6:9] = 0.95
    return img


def _ring(mask: np.ndarray) -> np.ndarray:
    """Non-flagged 8-neighbours of the flagged texels (columns wrap, rows do not)."""
    h, w = mask.shape
    ring = np.zeros_like(mask)
    for y, x in zip(*np.nonzero(mask)):
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                yy, xx = y + dy, (x + dx) % w
                if 0 <= yy < h and not mask[yy, xx]:
                    ring[yy, xx] = True
    return ring


def test_overexposed_blob_filled_from_bounding_texels():
    img = _blob_frame()
    mask = overexposed_mask(img, 0.5)
    assert mask.sum() == 6
    out = fill_overexposed(img, 0.5)
    np.testing.assert_array_equal(out[~mask], img[~mask])  # the rest untouched
    ring = img[_ring(mask)]
    lo, hi = ring.min(axis=0), ring.max(axis=0)
    filled = out[mask]
    assert np.all(filled >= lo - 1e-6) and np.all(filled <= hi + 1e-6)
    assert np.all(luminance(filled) <= 0.5)
    # A first-sweep texel is exactly the mean of its valid neighbours: (3, 6) touches
    # (2, 5..7), (3, 5), (4, 5); its other neighbours are flagged.
    nb = [img[2, 5], img[2, 6], img[2, 7], img[3, 5], img[4, 5]]
    np.testing.assert_allclose(out[3, 6], np.mean(nb, axis=0), atol=1e-6)


def test_fill_through_fog_texture():
    img = _blob_frame()
    frame = np.repeat(np.repeat(img, 4, axis=0), 4, axis=1)  # 64x32 float linear
    fog = fog_texture(frame)
    filled = fill_overexposed(img, 0.5)
    np.testing.assert_allclose(fog, np.tanh(filled) / 1.7, atol=1e-6)
    assert fog[3:5, 6:9].max() < np.tanh(0.95) / 1.7 - 0.1  # no grey-white blob left (Fig. 6)
    # A higher threshold leaves the blob alone.
    np.testing.assert_allclose(fog_texture(frame, overexposure=0.99), np.tanh(img) / 1.7, atol=1e-6)


def test_fill_wraps_longitude_not_latitude():
    img = np.full((8, 16, 3), 0.1, dtype=np.float32)
    img[:, 15] = [0.0, 0.2, 0.4]  # distinctive last column
    img[:, 1] = [0.0, 0.2, 0.4]
    img[2:6, 0] = 1.0  # over-exposed texels on column 0
    out = fill_overexposed(img, 0.5)
    # Column 0's valid neighbours are columns 15 and 1 (both distinctive) and, for the end rows,
    # the row above/below in column 0: the fill uses the wrapped column 15.
    np.testing.assert_allclose(out[3, 0], [0.0, 0.2, 0.4], atol=1e-6)
    np.testing.assert_allclose(out[4, 0], [0.0, 0.2, 0.4], atol=1e-6)
    # Without wrapping, column 15 would not count and the mean would differ; check row 2 exactly:
    nb = [img[1, 15], img[1, 0], img[1, 1], img[2, 15], img[2, 1], img[3, 15], img[3, 1]]
    np.testing.assert_allclose(out[2, 0], np.mean(nb, axis=0), atol=1e-6)
    # Latitude does not wrap: a blob in the top row takes nothing from the bottom row.
    img2 = np.full((8, 16, 3), 0.1, dtype=np.float32)
    img2[7] = 0.3
    img2[0, 4] = 1.0
    out2 = fill_overexposed(img2, 0.5)
    np.testing.assert_allclose(out2[0, 4], 0.1, atol=1e-6)


def test_all_overexposed_left_alone():
    img = np.full((8, 16, 3), 0.9, dtype=np.float32)
    np.testing.assert_array_equal(fill_overexposed(img, 0.5), img)


def test_threshold_uses_luminance():
    img = np.full((8, 16, 3), 0.1, dtype=np.float32)
    img[2, 2] = [0.05, 0.3, 0.9]  # bright blue water: max channel 0.9, luminance 0.291
    img[5, 9] = [0.8, 0.8, 0.8]  # washed-out white
    mask = overexposed_mask(img, 0.5)
    assert not mask[2, 2] and mask[5, 9] and mask.sum() == 1


def test_fog_color_lookup():
    tex = RNG.uniform(0.0, 0.6, size=(8, 16, 3)).astype(np.float32)
    centre = fog_color(tex, [0.0, 0.0, -1.0])
    # u = v = 0.5 lies between texel centres 7|8 and 3|4.
    np.testing.assert_allclose(centre, tex[3:5, 7:9].mean(axis=(0, 1)), atol=1e-6)
    # At texel centres the lookup returns the texel.
    d = equirect_directions(16, 8)
    np.testing.assert_allclose(fog_color(tex, d), tex, atol=1e-5)
    # Longitude wraps: just right of u = 0 (behind, -180°) mixes column 15 and column 0.
    back = fog_color(tex, [0.0, 0.0, 1.0])
    np.testing.assert_allclose(back, tex[3:5, [15, 0]].mean(axis=(0, 1)), atol=1e-5)
    # Latitude clamps at the poles: straight up is the mean of the top row's two nearest.
    up = fog_color(tex, [0.0, 1.0, 0.0])
    assert np.all(np.isfinite(up))
    assert np.all(up >= tex[0].min(axis=0) - 1e-6) and np.all(up <= tex[0].max(axis=0) + 1e-6)


def test_apply_fog_ends_exact():
    color = RNG.uniform(0, 1, size=(50, 3)).astype(np.float32)
    fog = RNG.uniform(0, 1, size=(50, 3)).astype(np.float32)
    np.testing.assert_array_equal(apply_fog(color, fog, np.full(50, 12.0), 2.0, 12.0), fog)
    np.testing.assert_array_equal(apply_fog(color, fog, np.full(50, 40.0), 2.0, 12.0), fog)
    np.testing.assert_array_equal(apply_fog(color, fog, np.full(50, 2.0), 2.0, 12.0), color)
    np.testing.assert_array_equal(apply_fog(color, fog, np.full(50, 0.5), 2.0, 12.0), color)
    mid = apply_fog(color, fog, np.full(50, 7.0), 2.0, 12.0)
    np.testing.assert_allclose(mid, 0.5 * (color + fog), atol=1e-6)
    # One fog colour for all objects broadcasts.
    np.testing.assert_array_equal(apply_fog(color, fog[0], np.full(50, 99.0), 2.0, 12.0),
                                  np.broadcast_to(fog[0], color.shape))


def test_bad_arguments():
    frame = np.zeros((8, 16, 3), dtype=np.uint8)
    with pytest.raises(ParameterError):
        fog_texture(frame, darken=0.0)
    with pytest.raises(ParameterError):
        fog_texture(frame, overexposure=float("nan"))
    with pytest.raises(InputError):
        fog_texture(np.zeros((8, 16), dtype=np.uint8))
    with pytest.raises(InputError):
        fog_texture(np.zeros((8, 16, 3), dtype=np.int32))
    with pytest.raises(ParameterError):
        apply_fog([0, 0, 0], [1, 1, 1], 5.0, 10.0, 10.0)
