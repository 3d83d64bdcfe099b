"""Issue 18 on the real panoramas of ../shared/data/hdri (skipped without them), and the RGBE reader.

What holds (docs/LIGHTING.md, "On real panoramas"): the light from the HDR on every panorama, the
sunless sky's 8-bit default equal to itm = false, the sun's direction from clipped copies of the
compact high suns. Small sizes: 512x256 panoramas, 256x128 analysis, a 24-pixel sphere.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from uwmr.analysis.equirect import downsample_equirect
from uwmr.analysis.reference import (
    brute_force_irradiance,
    camera_copy,
    renderer_irradiance,
    shape_and_level,
    sphere_normals,
    yaw_panorama,
)
from uwmr.video.rgbe import read_rgbe

N = sphere_normals(24)
REAL = ("quarry_01", "hilly_terrain_01", "kloppenheim_05", "immenstadter_horn",
        "aristea_wreck_puresky", "chinese_garden", "kloofendal_overcast")


def load(shared_data, name):
    from uwmr.video.reader import VideoSource

    with VideoSource(shared_data / "hdri" / f"{name}_1k.hdr") as src:
        return downsample_equirect(src.frame_at(0)[..., :3], 512, 256)


@pytest.mark.parametrize("name", REAL)
def test_hdr_light_on_real_panoramas(shared_data, name):
    pano = load(shared_data, name)
    for yaw in (0, 180):
        p = yaw_panorama(pano, yaw)
        truth = brute_force_irradiance(downsample_equirect(p, 256, 128), N)
        shape, level = shape_and_level(renderer_irradiance(p, N)[0], truth)
        print(f"{name} yaw {yaw}: shape {shape:.2%} level {level:.3f}")
        # Measured 0.4-3.1 % and 0.989-1.001 (immenstadter_horn yaw 0 at 3.1 %, SH9's limit).
        assert shape <= 0.035 and abs(level - 1.0) <= 0.05


def test_real_peaks_above_half_float_are_kept(shared_data):
    # The reader clamped HDR stills to 65 504 (quarry's sun 86 528): no more.
    from uwmr.video.reader import VideoSource

    with VideoSource(shared_data / "hdri" / "quarry_01_1k.hdr") as src:
        assert src.frame_at(0)[..., :3].max() == pytest.approx(86528.0)


def test_sunless_real_sky_is_left_as_filmed(shared_data):
    p = load(shared_data, "aristea_wreck_puresky")
    for pc in (95.0, 98.0, 99.5):
        img, _ = camera_copy(p, "clip", pc)
        on, _ = renderer_irradiance(img, N)
        off, _ = renderer_irradiance(img, N, itm=False)
        np.testing.assert_allclose(on, off, rtol=1e-6)


@pytest.mark.parametrize("name", ["quarry_01", "kloppenheim_05", "chinese_garden"])
def test_sun_direction_from_clipped_real_copies(shared_data, name):
    from uwmr.analysis.color import luminance
    from uwmr.analysis.equirect import equirect_directions, solid_angles

    p = load(shared_data, name)
    y = luminance(p)
    m = y >= 0.5 * y.max()
    d = (equirect_directions(512, 256)[m] * (y * solid_angles(512, 256))[m][:, None]).sum(0)
    img, _ = camera_copy(p, "clip", 98.0)
    est = renderer_irradiance(img, N)[1].sun
    err = math.degrees(math.acos(float(np.clip(np.asarray(est.direction) @ d / np.linalg.norm(d), -1, 1))))
    print(f"{name}: {err:.1f} deg")
    assert est.found and err <= 4.0  # measured 1.9-2.4 deg


def _rle_channel(values: bytes) -> bytes:
    # One run of the first byte (count > 128) and the rest as a literal (count <= 128).
    out = bytes([128 + 2, values[0]])
    rest = values[2:]
    return out + bytes([len(rest)]) + rest


def test_rgbe_reader_decodes_flat_and_run_length_scanlines(tmp_path):
    w = 10
    rgbe = np.zeros((2, w, 4), np.uint8)
    rgbe[..., :3] = np.arange(2 * w * 3).reshape(2, w, 3) % 200 + 20
    rgbe[..., 3] = 128 + 2  # 2^(130 - 136) * 2^... : scale 2^-6 per unit
    rgbe[:, :2] = rgbe[:, :1]  # the run
    body = b""
    for y in range(2):
        body += bytes([2, 2, 0, w]) + b"".join(_rle_channel(rgbe[y, :, c].tobytes()) for c in range(4))
    path = tmp_path / "t.hdr"
    path.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 10\n" + body)
    want = rgbe[..., :3].astype(np.float32) * 2.0 ** (130 - 136)
    np.testing.assert_array_equal(read_rgbe(path), want)
    flat = tmp_path / "f.hdr"
    small = rgbe[:, :4]
    flat.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 2 +X 4\n" + small.tobytes())
    np.testing.assert_array_equal(read_rgbe(flat), want[:, :4])
    bad = tmp_path / "bad.hdr"
    bad.write_bytes(b"not an image")
    from uwmr.errors import InputError

    with pytest.raises(InputError, match="bad.hdr: cannot be read as a Radiance HDR image"):
        read_rgbe(bad)


def test_shadow_estimate_abstains_on_real_ground(shared_data):
    """Issue 18 item 3: real ground texture is not a shadow edge. Before the step and edge tests a
    thousand pairs passed on every panorama (3 400 on the overcast one); now the development
    panoramas and the overcast one show no coherent shadow edge one camera height down and the
    sun's energy falls back to the expansion (or there is no sun). chinese_garden (held out) keeps
    ~150 pairs along its paving's border at 1.61x the HDR's sun: bounded here, not claimed."""
    from uwmr.analysis.color import luminance
    from uwmr.analysis.frame import analyse_frame
    from uwmr.analysis.shadows import sun_energy

    for name in REAL:
        p = load(shared_data, name)
        img, k = camera_copy(p, "clip", 98.0)
        _, est, source = sun_energy(img)
        if name == "chinese_garden":
            sun = analyse_frame(downsample_equirect(p, 256, 128)).sun
            ratio = float(luminance(est.irradiance)) / (k * sun.intensity)
            print(f"{name}: {est.pairs} pairs, {ratio:.2f} of the HDR's sun")
            assert source == "shadows" and 0.5 <= ratio <= 2.0
            continue
        assert est.source == "none" and est.irradiance is None, name
        assert source in ("expansion", "none"), name
