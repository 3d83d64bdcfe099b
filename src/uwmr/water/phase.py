"""Henyey-Greenstein phase function for the god rays (paper §3.2 "God Rays", ref. [9]; ARCHITECTURE item 9).

Convention for ``cos_theta``: ``theta`` is the scattering angle, between the direction the light
travels before scattering and the direction it travels after scattering (towards the eye).
In uwmr the sun vector points **towards** the sun (ARCHITECTURE's ``sun_direction``/detected
``direction``), so sunlight travels along ``-sun``; light reaching the eye along a view ray that
leaves the camera in direction ``view`` travels along ``-view``. Hence

    cos_theta = dot(-sun, -view) = dot(view, sun)

and looking straight at the sun (``view = sun``) is ``cos_theta = 1``, pure forward scattering:
for ``g > 0`` the god rays are brightest towards the sun, as under water (``godrays.phase_g``
defaults to 0.6). :func:`sun_phase` applies this convention to direction vectors.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError

__all__ = ["henyey_greenstein", "sun_phase"]


def _check_g(g) -> np.ndarray:
    try:
        ga = np.asarray(g, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError(f"Henyey-Greenstein g must be a number in (-1, 1), got {g!r}") from None
    if not np.all(np.isfinite(ga)) or np.any(np.abs(ga) >= 1.0):
        raise ParameterError(f"Henyey-Greenstein g must be in (-1, 1) (open interval), got {g!r}")
    return ga


def henyey_greenstein(cos_theta, g):
    """Henyey-Greenstein phase function ``p = (1 - g²) / (4 pi (1 + g² - 2 g cos theta)^(3/2))``.

    Normalised over the sphere: ``2 pi ∫_{-1}^{1} p d(cos theta) = 1``. ``g > 0`` scatters
    forward (peak at ``cos theta = 1``), ``g < 0`` backward, ``g = 0`` is isotropic ``1 / 4 pi``.

    Parameters
    ----------
    cos_theta : array_like
        Cosine of the scattering angle (see the module docstring: ``dot(view, sun)`` for god
        rays); clipped to [-1, 1] against rounding.
    g : float or array_like
        Asymmetry parameter in the open interval (-1, 1); broadcast with ``cos_theta``.

    Returns
    -------
    numpy.ndarray
        Phase function values (per steradian), ``float64``.

    Raises
    ------
    ParameterError
        If ``g`` is not finite or ``|g| >= 1``.
    """
    ga = _check_g(g)
    c = np.clip(np.asarray(cos_theta, dtype=np.float64), -1.0, 1.0)
    g2 = ga * ga
    return (1.0 - g2) / (4.0 * math.pi * np.power(1.0 + g2 - 2.0 * ga * c, 1.5))


def sun_phase(view_dir, sun_dir, g):
    """Henyey-Greenstein weight of sunlight scattered into a view ray (ARCHITECTURE item 9).

    Parameters
    ----------
    view_dir : array_like
        ``(..., 3)`` directions of the view rays, from the camera outwards (need not be unit).
    sun_dir : array_like
        ``(..., 3)`` direction towards the sun (need not be unit); sunlight travels along
        ``-sun_dir``.
    g : float
        ``godrays.phase_g`` in (-1, 1).

    Returns
    -------
    numpy.ndarray
        ``henyey_greenstein(dot(view, sun), g)`` with both vectors normalised; shape ``(...)``.
    """
    v = np.asarray(view_dir, dtype=np.float64)
    s = np.asarray(sun_dir, dtype=np.float64)
    if v.shape[-1:] != (3,) or s.shape[-1:] != (3,):
        raise ParameterError(f"view_dir and sun_dir need a last axis of 3, got {v.shape} and {s.shape}")
    nv = np.linalg.norm(v, axis=-1)
    ns = np.linalg.norm(s, axis=-1)
    if np.any(nv == 0) or np.any(ns == 0):
        raise ParameterError("view_dir and sun_dir must be non-zero vectors")
    cos_theta = np.sum(v * s, axis=-1) / (nv * ns)
    return henyey_greenstein(cos_theta, g)
