"""Per-frame lighting analysis: one call per video frame (ARCHITECTURE "Per-frame pipeline", item 2).

From one equirect frame (typically a small 256x128 or 512x256 RGBA copy the GPU made of the video
frame) this computes, as in MR360 [29] and the underwater paper §3.1:

* the linear HDR frame (sRGB decode + inverse tone mapping of the top half for 8-bit input),
* the sun (:func:`uwmr.analysis.sun.detect_sun`), optionally smoothed by a :class:`SunTracker`,
* the 64x32 IBL radiance map with the sun moved out of it into the directional light exactly
  once (below), and
* its SH9 irradiance as shader constants (:func:`uwmr.analysis.ibl.sh9_shader_constants`).

Moving the sun out of the IBL
-----------------------------
The detected region is grown to the pixels above the lower *removal level*
``mu + removal_k sigma`` (``removal_k = 0.25``; ``mu``, ``sigma`` the luminance statistics of
the detection) within ``ring_deg = 10`` degrees of it, and every pixel of it is clamped to that
level, its hue kept (as :func:`uwmr.analysis.ibl.remove_sun` does).
What was removed, ``R(w) = L(w) - L_clamped(w)``, becomes the sun:

* irradiance (RGB) ``|V| * sum R dOmega / sum Y_R dOmega`` with ``V = sum Y_R(w) w dOmega``
  (``Y_R`` the removed luminance);
* direction ``l = V / |V|``, or, where the detection found a white core (a clipped sun,
  :mod:`uwmr.analysis.sun`), the core's centre, which a horizon-cut clipped blob does not pull
  up as it pulls ``V``.

For every normal that sees all of the removed region, ``sum R(w) max(0, n.w) dOmega = n.V``
exactly (the sun's ``|V| n.l`` differs from it by ``|V| (1 - cos)`` of the angle between ``l``
and ``V``, a fraction of a per cent for the few degrees a cut blob's core moves it), so the IBL
plus the sun give the frame's own irradiance, with no energy counted twice
(the earlier version kept the clamped part in the IBL *and* counted the region's whole energy
``sum Y dOmega`` as the sun). The lower removal level takes the bright aureole out of the SH9 too,
where its peak made the nine coefficients ring: on the HDR test set (docs/LIGHTING.md) the shape
error of quarry_01 fell from 3.3 % to 2.6 % with ``removal_k = 0.25`` (2.8 % at 0.5; at 0 the
hazy skies lose a fifth of the sky to the "sun").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .color import luminance
from .equirect import equirect_directions, solid_angles
from .ibl import radiance_map, sh9_project, sh9_shader_constants
from .sun import SunDetection, detect_region
from .sun_estimate import SunEstimate
from .sun_tracker import SunTracker

#: Removal level ``mu + REMOVAL_K sigma`` down to which the sun's region leaves the IBL.
REMOVAL_K = 0.25

__all__ = ["FrameLighting", "analyse_frame", "split_sun", "REMOVAL_K"]


@dataclass
class FrameLighting:
    """Lighting derived from one video frame.

    Attributes
    ----------
    radiance : numpy.ndarray
        ``(32, 64, 3)`` ``float32`` linear HDR IBL radiance with the sun region removed.
    radiance_full : numpy.ndarray
        ``(32, 64, 3)`` ``float32`` the same with the sun kept (debug views).
    sh9 : numpy.ndarray
        ``(9, 3)`` ``float32`` shader constants of ``radiance`` (see :mod:`uwmr.analysis.ibl`
        for the basis order: ``E(n) = sum_i sh9[i] * P_i(n)``).
    sun : SunEstimate
        The (smoothed, when a tracker is given) sun.
    specular : numpy.ndarray or None
        ``(h, w, 3)`` ``float32`` the analysis-resolution frame with the sun's region clamped, as
        ``radiance`` but sharp: the glossy-reflection map. The sun's own highlight is the
        directional light's specular term; left in this map too it would be counted twice, and a
        mip chain (which averages in uv, not solid angle) weights a sun near the zenith by
        ``1 / cos(latitude)``: 23 % too bright a rough white sphere under an 85 deg sun.
    """

    radiance: np.ndarray
    radiance_full: np.ndarray
    sh9: np.ndarray
    sun: SunEstimate
    specular: np.ndarray | None = None


def analyse_frame(
    image: np.ndarray,
    *,
    itm: bool = True,
    max_luminance: float = 8.0,
    tracker: SunTracker | None = None,
    work_width: int = 512,
    sigma_k: float = 2.0,
) -> FrameLighting:
    """Analyse one equirect video frame for IBL and the sun.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W, 3|4)`` equirect frame, ``W = 2 H``: ``uint8`` sRGB or float linear HDR.
    itm : bool
        Inverse-tone-map 8-bit input on the top half (paper §3.1); never applied to float input.
    max_luminance : float
        Gain of the expansion of saturated regions (:func:`uwmr.analysis.itm.expand_highlights`).
    tracker : SunTracker, optional
        Temporal smoothing of the sun across frames; the raw detection is used without one.
    work_width : int
        Analysis width; larger frames are area-averaged down first.
    sigma_k : float
        Sun threshold k in mu + k*sigma (``lighting.sun_threshold_sigma``).

    Returns
    -------
    FrameLighting
    """
    det = detect_region(image, itm=itm, max_luminance=max_luminance, work_width=work_width, sigma_k=sigma_k)
    hdr = det.hdr
    full = radiance_map(hdr)
    if det.estimate.found:
        # Clamp at the analysis resolution, then average (MR360 [29] renders what was removed as
        # the directional light instead).
        remainder, estimate = split_sun(det)
        radiance = radiance_map(remainder)
    else:
        remainder = np.asarray(hdr[..., :3], dtype=np.float32)
        radiance, estimate = full.copy(), det.estimate
    sh9 = sh9_shader_constants(sh9_project(radiance))
    sun = tracker.update(estimate) if tracker is not None else estimate
    return FrameLighting(radiance=radiance, radiance_full=full, sh9=sh9, sun=sun,
                         specular=remainder)


def _grow_on_sphere(mask: np.ndarray, r0: int, r1: int, r: int) -> np.ndarray:
    """Rows ``r0:r1`` of ``mask`` grown by ``r`` rows' worth of angle in every direction.

    ``r`` rows up and down, then ``r / cos(latitude)`` columns along each row (longitude wraps), so
    that the growth is about the same angle everywhere: a fixed number of columns is a vanishing
    angle near the poles, and a sun near the zenith then kept its aureole on the far side of the
    pole in the IBL, where SH9 rang (8 % shape, +9 % level at 89 deg elevation). A row within ``r``
    of a pole takes the whole row (the pole is within reach in every longitude)."""
    h, w = mask.shape
    col = ndimage.maximum_filter1d(mask[r0:r1], size=2 * r + 1, axis=0, mode="nearest")
    lat = np.pi * (0.5 - (np.arange(r0, r1) + 0.5) / h)
    half = np.minimum(np.ceil(r / np.maximum(np.cos(lat), 1e-6)), w // 2).astype(int)
    half[(np.arange(r0, r1) < r) | (np.arange(r0, r1) >= h - r)] = w // 2
    c = np.concatenate([np.zeros((r1 - r0, 1)), np.cumsum(np.tile(col, (1, 3)), axis=1)], axis=1)
    j = np.arange(w)[None, :] + w  # the middle copy of the three
    lo = np.clip(j - half[:, None], 0, 3 * w)
    hi = np.clip(j + half[:, None] + 1, 0, 3 * w)
    return (np.take_along_axis(c, hi, 1) - np.take_along_axis(c, lo, 1)) > 0


def split_sun(det: SunDetection, removal_k: float = REMOVAL_K,
              ring_deg: float = 10.0) -> tuple[np.ndarray, SunEstimate]:
    """Move a detected sun out of the HDR frame into a directional light (module docstring).

    Parameters
    ----------
    det : SunDetection
        A detection that found a sun.
    removal_k : float
        Removal level ``mu + removal_k sigma``; never above the detection threshold.
    ring_deg : float
        The region grows only within this many degrees (rows and columns) of the detection: the
        aureole, not a bright half of the sky.

    Returns
    -------
    remainder : numpy.ndarray
        ``(h, w, 3)`` ``float32`` frame with the sun's region clamped to the removal level.
    sun : SunEstimate
        Direction and RGB irradiance of what was removed.
    """
    hdr = det.hdr
    h, w = hdr.shape[:2]
    level = min(det.mu + removal_k * det.sigma, det.threshold)
    r = max(1, int(round(ring_deg * h / 180.0)))
    rows = np.nonzero(det.mask.any(axis=1))[0]
    # All the work happens on the rows the grown region can reach (a sun is small: cheap).
    r0, r1 = max(int(rows[0]) - r, 0), min(int(rows[-1]) + r + 1, h)
    win = hdr[r0:r1].astype(np.float64)
    near = _grow_on_sphere(det.mask, r0, r1, r)
    y = luminance(win)
    region = (y > level) & near
    scale = level / np.maximum(y[region], 1e-30)
    removed_px = win[region] * (1.0 - scale)[:, None]  # radiance above the level, hue kept
    remainder = hdr.astype(np.float32, copy=True)
    sub = remainder[r0:r1]
    sub[region] = (win[region] * scale[:, None]).astype(np.float32)
    dw = solid_angles(w, h)[r0:r1]
    removed = removed_px * dw[region, None]
    yr = luminance(removed)
    v = (equirect_directions(w, h)[r0:r1][region].astype(np.float64) * yr[:, None]).sum(axis=0)
    e = float(yr.sum())
    norm = float(np.linalg.norm(v))
    if e <= 0 or norm <= 0:
        return remainder, det.estimate
    rgb = removed.sum(axis=0) / e  # colour of the removed light, luminance 1
    # Where the detection found a white core (a clipped sun) its centre is the direction: a
    # horizon-cut clipped blob does not pull it up as it pulls the removed light's centroid V.
    direction = det.estimate.direction if det.cored else v
    est = SunEstimate.from_direction(direction, color=rgb, intensity=norm,
                                     solid_angle=float(dw[region].sum(dtype=np.float64)))
    return remainder, est
