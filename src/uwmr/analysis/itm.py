r"""Inverse tone mapping: LDR 360° video to HDR radiance for image-based lighting.

IBL needs HDR radiance but 360° video is captured in LDR, so MR360 [29] and the underwater paper
(§3.1) expand each frame with inverse tone mapping after Iorns & Rhee [12].

Energy-restoring expansion (the default, :func:`expand_highlights`)
-------------------------------------------------------------------
A camera's 8-bit frame is, below its clip point, the scene's light in the frame's own exposure, so
that part is left exactly as filmed; only near-saturated regions, where light was cut off, are
expanded, with a smooth brightness-enhancement function in the manner of Rempel, Trentacoste,
Seetzen, Young, Heidrich, Whitehead and Ward ("Ldr2Hdr: on-the-fly reverse tone mapping of legacy
video and photographs", SIGGRAPH 2007):

.. math::

    m = \mathrm{smoothstep}(k, 1, Y), \qquad
    b = G_\sigma * m, \qquad
    g = 1 + (g_{max} - 1)\, w(\mathrm{lat})\, \min(1, 2 b), \qquad
    L_{out} = g\, L_{in}

with ``Y`` the display-linear luminance, the knee ``k = 0.9``, ``G_sigma`` a Gaussian of
``sigma = 4`` degrees (longitude wraps), ``g_max = lighting.itm_max_luminance = 8`` and ``w`` the
top-half weight below. ``b`` is about 1/2 on the rim of a saturated region and 1 inside one larger
than the kernel, so a large clipped region (a sun and its halo) gains ``g_max`` in its middle and
the gain falls off smoothly around it; a small one (a glint) gains less; pixels away from any
saturated region keep their value exactly. The sun that this expanded frame shows is then moved
out of the IBL into the directional light exactly once (:mod:`uwmr.analysis.frame`).

The defaults were chosen on the generated test set of :mod:`uwmr.analysis.reference` (4 analytic
skies and quarry_01 at 4 yaws, 4 camera curves, 3 exposures; docs/LIGHTING.md): ``g_max = 8`` gave
the lowest mean shape error with no case worse than ``itm = false`` (2 and 4 under-expand, 16 and
32 are worse than no expansion on 5 and 16 cases); ``sigma`` of 2, 4 or 8 degrees changed the mean
by < 0.5 point; a knee of 0.5-0.6 helps shoulder curves (Reinhard, filmic) by 8-10 points but
also expands bright sky broadly, which moved the detected sun by ~20 degrees on the clear skies.

Banterle's inverse of Reinhard (kept: :func:`inverse_tone_map`)
---------------------------------------------------------------
The earlier default used the inverse of Reinhard et al.'s global operator (Reinhard, Stark, Shirley
and Ferwerda, "Photographic tone reproduction for digital images", SIGGRAPH 2002) as proposed by
Banterle, Ledda, Debattista and Chalmers ("Inverse tone mapping", GRAPHITE 2006) on the whole top
half. It expands the mid-tones too (0.5 -> 1), so a white object came out 1.4-2.5x brighter than
the frame around it on the test set, and the detected sun then added the sun's energy again.

Operator
--------
Reinhard's forward operator with white point :math:`L_{white}` maps world luminance
:math:`L_w` to display luminance

.. math:: L_d = \frac{L_w (1 + L_w / L_{white}^2)}{1 + L_w}.

Banterle 2006 inverts it (the positive root of the quadratic):

.. math:: L_w = \frac{L_{white}^2}{2}\left(L_d - 1 + \sqrt{(1 - L_d)^2 + 4 L_d / L_{white}^2}\right)

with ``L_white = max_luminance``: ``L_d = 1`` maps to ``max_luminance``, the slope at 0 is 1 so
dark values stay almost linear (``L_d / (1 - L_d)`` for a large white point, e.g. 0.05 -> 0.0526),
and the expansion is strictly increasing. Luminance is ``Y = 0.3 R + 0.59 G + 0.11 B`` (the same
weights as sun detection) and RGB is scaled by ``L_w / L_d`` so hue and saturation are kept.

Top half only
-------------
The paper applies the expansion to the top half of the video only, "to reduce flickering in the
IBL caused by caustics on the ocean floor becoming over exposed" (§3.1). To avoid a hard seam at
the horizon the expanded and the unexpanded value are blended with
``w = smoothstep(-blend_deg, +blend_deg, latitude)``: rows more than ``blend_deg`` below the
horizon are returned unchanged, rows more than ``blend_deg`` above it are fully expanded.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError, ParameterError
from .color import luminance
from .sphere_regions import label_sphere

__all__ = [
    "inverse_tone_map",
    "expand_luminance",
    "reinhard_forward",
    "top_half_weights",
    "brightness_enhancement",
    "expand_highlights",
    "sun_like_regions",
    "SUN_RING_SATURATION",
    "SUN_SKY_SATURATION",
]

#: Median saturation ``(max - min) / max`` of the unclipped sky around a clipped region above which
#: the region counts as a sun (:func:`sun_like_regions`).
SUN_RING_SATURATION = 0.15
#: Median saturation of the whole unclipped upper hemisphere above which every clipped region of
#: the frame counts as a sun: a clearly coloured (Rayleigh) sky, whose near-sun ring a camera's
#: shoulder curve may have bleached (Reinhard, filmic).
SUN_SKY_SATURATION = 0.3


def _check_white(max_luminance: float) -> float:
    try:
        lw = float(max_luminance)
    except (TypeError, ValueError):
        raise ParameterError(f"max_luminance must be a number > 1, got {max_luminance!r}") from None
    if not np.isfinite(lw) or lw <= 1.0:
        raise ParameterError(f"max_luminance must be a finite number > 1, got {max_luminance!r}")
    return lw


def expand_luminance(ld: np.ndarray, max_luminance: float = 20.0) -> np.ndarray:
    """Banterle 2006 inverse of Reinhard's global operator on display luminance.

    Parameters
    ----------
    ld : array_like
        Display luminance in [0, 1] (clipped to that range).
    max_luminance : float
        White point :math:`L_{white}` > 1; ``ld = 1`` maps to it.

    Returns
    -------
    numpy.ndarray
        ``float32`` world luminance.
    """
    white = _check_white(max_luminance)
    ld = np.clip(np.asarray(ld, dtype=np.float64), 0.0, 1.0)
    w2 = white * white
    lw = 0.5 * w2 * (ld - 1.0 + np.sqrt((1.0 - ld) ** 2 + 4.0 * ld / w2))
    return lw.astype(np.float32)


def reinhard_forward(lw: np.ndarray, max_luminance: float = 20.0) -> np.ndarray:
    """Reinhard 2002 global operator with white point, ``L_d = L_w (1 + L_w/L_white^2) / (1 + L_w)``.

    Parameters
    ----------
    lw : array_like
        World luminance >= 0.
    max_luminance : float
        White point :math:`L_{white}` (maps to 1).

    Returns
    -------
    numpy.ndarray
        ``float64`` display luminance.
    """
    white = _check_white(max_luminance)
    lw = np.asarray(lw, dtype=np.float64)
    return lw * (1.0 + lw / (white * white)) / (1.0 + lw)


def top_half_weights(height: int, blend_deg: float = 5.0) -> np.ndarray:
    """Per-row blend weight ``smoothstep(-blend_deg, blend_deg, latitude)``.

    Parameters
    ----------
    height : int
        Number of rows of the equirect frame.
    blend_deg : float
        Half-width of the blend band around the horizon in degrees; 0 gives a hard step.

    Returns
    -------
    numpy.ndarray
        ``(height,)`` ``float32`` in [0, 1]; 1 where the row is fully expanded.
    """
    lat = 180.0 * (0.5 - (np.arange(height) + 0.5) / height)  # ARCHITECTURE: theta = pi (0.5 - v)
    if blend_deg == 0:
        return (lat > 0).astype(np.float32)
    t = np.clip((lat + blend_deg) / (2.0 * blend_deg), 0.0, 1.0)
    return (t * t * (3.0 - 2.0 * t)).astype(np.float32)


def inverse_tone_map(
    linear_rgb: np.ndarray,
    max_luminance: float = 20.0,
    top_half_only: bool = True,
    blend_deg: float = 5.0,
) -> np.ndarray:
    """Expand a linear-light LDR equirect frame to HDR (Banterle 2006; paper §3.1, ref [12]).

    Parameters
    ----------
    linear_rgb : numpy.ndarray
        ``(H, W, 3)`` (or ``(H, W, 4)``; alpha is dropped) linear-light values in [0, 1], i.e.
        already sRGB-decoded; values are clipped to [0, 1].
    max_luminance : float
        Reinhard white point: display luminance 1 maps to this world luminance.
    top_half_only : bool
        Expand only above the horizon (paper §3.1), blending over ``±blend_deg`` of latitude.
    blend_deg : float
        Half-width in degrees of the smoothstep blend around the horizon (>= 0).

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` ``float32`` linear HDR.
    """
    a = np.asarray(linear_rgb)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise InputError(f"inverse_tone_map needs an (H, W, 3) image, got shape {a.shape}")
    if not np.issubdtype(a.dtype, np.floating):
        raise InputError(f"inverse_tone_map needs linear float input in [0, 1], got {a.dtype}")
    try:
        blend = float(blend_deg)
    except (TypeError, ValueError):
        raise ParameterError(f"blend_deg must be a number >= 0, got {blend_deg!r}") from None
    if not np.isfinite(blend) or blend < 0 or blend > 90:
        raise ParameterError(f"blend_deg must be in [0, 90], got {blend_deg!r}")
    _check_white(max_luminance)
    rgb = np.clip(a[..., :3].astype(np.float32), 0.0, 1.0)
    out = rgb.copy()
    if top_half_only:
        wrow = top_half_weights(rgb.shape[0], blend)
        rows = np.nonzero(wrow > 0)[0]
        if rows.size == 0:
            return out
        r0, r1 = rows[0], rows[-1] + 1  # weights are monotonic: a contiguous block of rows
    else:
        wrow = np.ones(rgb.shape[0], dtype=np.float32)
        r0, r1 = 0, rgb.shape[0]
    block = rgb[r0:r1]
    ld = luminance(block)
    lw = expand_luminance(ld, max_luminance)
    # Scale RGB by Lw/Ld; where Ld = 0 the pixel is black and stays black.
    ratio = np.where(ld > 0, lw / np.where(ld > 0, ld, 1.0), 1.0).astype(np.float32)
    w = wrow[r0:r1, None]
    gain = (1.0 - w) + w * ratio
    out[r0:r1] = block * gain[..., None]
    return out


def _smoothstep(e0: float, e1: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def brightness_enhancement(
    linear_rgb: np.ndarray,
    max_gain: float = 8.0,
    knee: float = 0.9,
    sigma_deg: float = 4.0,
    top_half_only: bool = True,
    blend_deg: float = 5.0,
    evidence: bool = True,
) -> np.ndarray:
    """Per-pixel gain of the brightness-enhancement expansion (see :func:`expand_highlights`).

    Parameters
    ----------
    linear_rgb : numpy.ndarray
        ``(H, W, 3|4)`` linear-light LDR equirect frame in [0, 1].
    max_gain : float
        Gain at the centre of a saturated region much larger than the kernel (>= 1).
    knee : float
        Display luminance where the saturation mask starts (it is 1 at display white).
    sigma_deg : float
        Standard deviation of the Gaussian kernel in degrees of latitude.
    top_half_only : bool
        Paper §3.1: expand only above the horizon (blended over ``blend_deg``).
    blend_deg : float
        Half-width of the horizon blend.
    evidence : bool
        Expand only the near-saturated regions that the frame says are a sun
        (:func:`sun_like_regions`); others stay as filmed.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` ``float32`` gain >= 1.
    """
    from scipy import ndimage  # the detection imports it anyway; kept local to this function

    a = np.asarray(linear_rgb)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise InputError(f"brightness_enhancement needs an (H, W, 3) image, got shape {a.shape}")
    gain = float(max_gain)
    if not np.isfinite(gain) or gain < 1.0:
        raise ParameterError(f"max_gain must be a finite number >= 1, got {max_gain!r}")
    if not 0.0 <= float(knee) < 1.0:
        raise ParameterError(f"knee must be in [0, 1), got {knee!r}")
    h, w_px = a.shape[:2]
    s = max(float(sigma_deg) * h / 180.0, 1e-3)
    out = np.ones((h, w_px), dtype=np.float32)
    # Only the rows that are expanded, plus the kernel's reach below them, matter (§3.1 top half).
    wrow = top_half_weights(h, blend_deg) if top_half_only else np.ones(h, dtype=np.float32)
    rows = np.nonzero(wrow > 0)[0]
    if rows.size == 0:
        return out
    r1 = int(rows[-1]) + 1
    pad = min(h, r1 + int(np.ceil(3.0 * s)))
    mask = _smoothstep(float(knee), 1.0, luminance(np.clip(a[:pad, :, :3], 0.0, 1.0)))
    if evidence and mask.any():
        mask = mask * sun_like_regions(a[..., :3], mask > 0, pad)
    if not mask.any():  # nothing near saturation (or nothing like a sun): the frame stays as it is
        return out
    # Normalised blur (longitude wraps; at the poles "nearest" repeats the last row): b = 1 inside a
    # region larger than the kernel, about 1/2 on its rim, and falls off smoothly outside it.
    b = ndimage.gaussian_filter(mask.astype(np.float32), s, mode=("nearest", "wrap"), truncate=3.0)
    out[:r1] += (gain - 1.0) * np.clip(2.0 * b[:r1], 0.0, 1.0) * wrow[:r1, None]
    return out


def expand_highlights(
    linear_rgb: np.ndarray,
    max_gain: float = 8.0,
    knee: float = 0.9,
    sigma_deg: float = 4.0,
    top_half_only: bool = True,
    blend_deg: float = 5.0,
    evidence: bool = True,
) -> np.ndarray:
    """Energy-restoring inverse tone mapping: expand only near-saturated regions (Rempel 2007).

    ``out = linear * g`` with ``g = 1 + (max_gain - 1) w(lat) min(1, 2 (G_sigma * m))``, where
    ``m = smoothstep(knee, 1, Y)`` marks near-saturated pixels and ``G_sigma *`` is a Gaussian blur
    (see the module docstring). Pixels far from any saturated region keep their value exactly.

    Parameters
    ----------
    linear_rgb : numpy.ndarray
        ``(H, W, 3|4)`` linear-light values in [0, 1] (sRGB-decoded LDR).
    max_gain, knee, sigma_deg, top_half_only, blend_deg, evidence
        As :func:`brightness_enhancement`.

    Returns
    -------
    numpy.ndarray
        ``(H, W, 3)`` ``float32`` linear HDR.
    """
    g = brightness_enhancement(linear_rgb, max_gain, knee, sigma_deg, top_half_only, blend_deg,
                               evidence)
    rgb = np.clip(np.asarray(linear_rgb)[..., :3].astype(np.float32), 0.0, 1.0)
    return rgb * g[..., None]


def sun_like_regions(linear_rgb: np.ndarray, clipped: np.ndarray, rows: int | None = None,
                     ring_deg: float = 10.0) -> np.ndarray:
    """1 on the near-saturated regions whose surroundings say "a sun", 0 on the others.

    Evidence: the colour of the sky around the region. A clipped sun sits in a clear or hazy sky,
    whose Rayleigh-scattered light is blue by day and orange at sunset: coloured, with a median
    saturation ``(max - min) / max`` of 0.22-0.63 in the ring around the clipped blob of the
    development panoramas (docs/LIGHTING.md). A clipped region in an overcast sky is bright cloud
    whose surroundings are cloud too, scattered by droplets far larger than the wavelength and so
    grey (0.02-0.11 on the sunless one). A region counts as a sun where the median saturation of
    the unclipped pixels above the horizon within ``ring_deg`` of it is at least
    :data:`SUN_RING_SATURATION`; a region with no such pixels (a clipped sky) is not expanded.
    Where the whole unclipped upper hemisphere has a median saturation of at least
    :data:`SUN_SKY_SATURATION` (a clear sky: 0.22-0.72 on the sunny development panoramas and
    generated skies, 0.10-0.19 on the sunless one, over clip, Reinhard and filmic copies) every
    region counts: a shoulder curve bleaches the ring next to the blob (a Reinhard copy of quarry:
    0.09) but not the sky as a whole.

    Parameters
    ----------
    linear_rgb : numpy.ndarray
        ``(H, W, 3)`` linear-light frame in [0, 1].
    clipped : numpy.ndarray
        ``(rows, W)`` boolean near-saturated pixels of the first ``rows`` rows.
    rows : int, optional
        Rows ``clipped`` covers (all by default).
    ring_deg : float
        Width of the ring around each region.

    Returns
    -------
    numpy.ndarray
        ``(rows, W)`` ``float32`` 0/1 weights.
    """
    a = np.clip(np.asarray(linear_rgb, dtype=np.float32)[..., :3], 0.0, 1.0)
    h, w = a.shape[:2]
    rows = h if rows is None else int(rows)
    full = np.zeros((h, w), bool)
    full[:rows] = clipped
    r, g, b = a[..., 0], a[..., 1], a[..., 2]
    mx = np.maximum(np.maximum(r, g), b)  # not a.max(-1): a reduction over 3 is 20x slower
    sat = (mx - np.minimum(np.minimum(r, g), b)) / np.maximum(mx, 1e-6)
    free = luminance(a) < 0.9
    free[h // 2:] = False  # the sky only
    free &= ~full
    if free.any() and float(np.median(sat[free])) >= SUN_SKY_SATURATION:
        return full[:rows].astype(np.float32)
    lab, n = label_sphere(full)
    if n == 0:
        return np.zeros((rows, w), np.float32)
    # Every region's ring at once: the largest label within ring_deg rows and columns, |dy| + |dx|
    # <= r (a diamond, as r steps of a 4-connected growth); where two regions are that close the
    # ring counts for the one with the larger label.
    r = max(1, int(round(ring_deg * h / 180.0)))
    near = lab.copy()
    for _ in range(r):  # r steps of a 4-neighbour max: the diamond, longitude wrapping
        step = np.maximum(np.roll(near, 1, axis=1), np.roll(near, -1, axis=1))
        step[1:] = np.maximum(step[1:], near[:-1])
        step[:-1] = np.maximum(step[:-1], near[1:])
        near = np.maximum(near, step)
    ring = np.where(free, near, 0)
    # Each ring's median: one sort by (label, saturation), then the middle of each label's run.
    on = ring > 0
    labs, vals = ring[on], sat[on]
    order = np.lexsort((vals, labs))
    labs, vals = labs[order], vals[order]
    idx = np.arange(1, n + 1)
    start, end = np.searchsorted(labs, idx, "left"), np.searchsorted(labs, idx, "right")
    has = end > start
    med = np.zeros(n)
    med[has] = vals[(start[has] + end[has] - 1) // 2]
    keep = np.zeros(n + 1, np.float32)
    keep[1:] = (has & (med >= SUN_RING_SATURATION)).astype(np.float32)
    return keep[lab[:rows]]
