"""Per-frame lighting analysis: one call per video frame (DESIGN "Per-frame pipeline", item 2).

From one equirect frame (typically a small 256x128 or 512x256 RGBA copy the GPU made of the video
frame) this computes, as in MR360 [29] and the underwater paper §3.1:

* the linear HDR frame (sRGB decode + inverse tone mapping of the top half for 8-bit input),
* the sun (:func:`uwmr.analysis.sun.detect_sun`), optionally smoothed by a :class:`SunTracker`,
* the 64x32 IBL radiance map, with the sun region clamped to the detection threshold so the
  sun's energy is not counted twice (it is rendered as a directional light), and
* its SH9 irradiance as shader constants (:func:`uwmr.analysis.ibl.sh9_shader_constants`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .ibl import radiance_map, remove_sun, sh9_project, sh9_shader_constants
from .sun import SunEstimate, SunTracker, _detect

__all__ = ["FrameLighting", "analyse_frame"]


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
    """

    radiance: np.ndarray
    radiance_full: np.ndarray
    sh9: np.ndarray
    sun: SunEstimate


def analyse_frame(
    image: np.ndarray,
    *,
    itm: bool = True,
    max_luminance: float = 20.0,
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
        White point of the inverse tone mapping.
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
    det = _detect(image, itm=itm, max_luminance=max_luminance, work_width=work_width, sigma_k=sigma_k)
    hdr = det.hdr
    full = radiance_map(hdr)
    if det.estimate.found:
        # Clamp at the analysis resolution, then average: removes exactly the energy above the
        # threshold inside the region (MR360 [29] renders it as the directional light instead).
        radiance = radiance_map(remove_sun(hdr, det.mask, det.threshold))
    else:
        radiance = full.copy()
    sh9 = sh9_shader_constants(sh9_project(radiance))
    sun = tracker.update(det.estimate) if tracker is not None else det.estimate
    return FrameLighting(radiance=radiance, radiance_full=full, sh9=sh9, sun=sun)
