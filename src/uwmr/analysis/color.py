"""sRGB transfer curves and luminance.

Video frames are sRGB-encoded and lighting is computed in linear light (ARCHITECTURE, "Colours"), so
every analysis step starts by decoding with the exact IEC 61966-2-1 piecewise curve, not a
gamma-2.2 approximation.
"""

from __future__ import annotations

import numpy as np

__all__ = ["srgb_to_linear", "linear_to_srgb", "luminance", "LUMA_WEIGHTS"]

#: Luminance weights used for sun detection (ARCHITECTURE "Per-frame pipeline" item 2, after MR360 [29]).
LUMA_WEIGHTS = np.array([0.3, 0.59, 0.11], dtype=np.float32)


def _srgb_decode_float(c: np.ndarray) -> np.ndarray:
    # IEC 61966-2-1: linear segment below 0.04045, power 2.4 with offset above.
    c = np.asarray(c, dtype=np.float32)
    lo = c / np.float32(12.92)
    hi = np.power((np.maximum(c, 0.04045) + np.float32(0.055)) / np.float32(1.055), np.float32(2.4))
    return np.where(c <= 0.04045, lo, hi).astype(np.float32, copy=False)


# Lookup table for 8-bit input: the per-frame path decodes uint8 frames with one gather.
_SRGB_LUT = _srgb_decode_float(np.arange(256, dtype=np.float32) / np.float32(255.0))
_SRGB_LUT.setflags(write=False)


def srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    """Decode sRGB-encoded values to linear light (IEC 61966-2-1).

    Parameters
    ----------
    srgb : numpy.ndarray
        Encoded values. ``uint8`` arrays are read as ``value / 255``; float arrays are taken as
        encoded values in [0, 1] (values outside are extended with the same formula).

    Returns
    -------
    numpy.ndarray
        ``float32`` linear values of the same shape.
    """
    a = np.asarray(srgb)
    if a.dtype == np.uint8:
        return _SRGB_LUT[a]
    return _srgb_decode_float(a)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """Encode linear-light values with the sRGB curve (IEC 61966-2-1).

    Parameters
    ----------
    linear : numpy.ndarray
        Linear values, normally in [0, 1]. Negative values are clamped to 0; values above 1 are
        encoded with the same formula (clip afterwards if you need an 8-bit value).

    Returns
    -------
    numpy.ndarray
        ``float32`` encoded values of the same shape.
    """
    c = np.maximum(np.asarray(linear, dtype=np.float32), np.float32(0.0))
    lo = c * np.float32(12.92)
    hi = np.float32(1.055) * np.power(np.maximum(c, 0.0031308), np.float32(1.0 / 2.4)) - np.float32(0.055)
    return np.where(c <= 0.0031308, lo, hi).astype(np.float32, copy=False)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Luminance ``Y = 0.3 R + 0.59 G + 0.11 B`` of linear RGB (ARCHITECTURE, sun detection).

    Parameters
    ----------
    rgb : numpy.ndarray
        ``(..., 3)`` or ``(..., 4)`` linear colours; a fourth (alpha) channel is ignored.

    Returns
    -------
    numpy.ndarray
        ``float32`` array of shape ``(...)``.
    """
    a = np.asarray(rgb, dtype=np.float32)
    return a[..., 0] * LUMA_WEIGHTS[0] + a[..., 1] * LUMA_WEIGHTS[1] + a[..., 2] * LUMA_WEIGHTS[2]
