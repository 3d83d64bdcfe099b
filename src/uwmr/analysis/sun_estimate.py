"""The record of one frame's sun: direction, colour, intensity and solid angle, or "no sun".

:func:`uwmr.analysis.sun.detect_sun` makes it, :class:`uwmr.analysis.sun_tracker.SunTracker`
smooths a sequence of them, and the renderer lights the model by it (paper §3.1).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .color import luminance

__all__ = ["SunEstimate"]


@dataclass(frozen=True)
class SunEstimate:
    """One detected (or absent) sun.

    Attributes
    ----------
    found : bool
        Whether a distinct light was found.
    direction : tuple of float
        Unit vector towards the light in ARCHITECTURE's world axes; ``(0, 1, 0)`` when not found.
    elevation_deg, azimuth_deg : float
        Latitude and longitude of ``direction`` in degrees (ARCHITECTURE's equirect mapping).
    color : tuple of float
        Linear RGB normalised to luminance 1; ``(1, 1, 1)`` when not found.
    intensity : float
        Irradiance of the region, ``sum Y dOmega`` (0 when not found).
    solid_angle : float
        Steradians covered by the region (0 when not found).
    """

    found: bool
    direction: tuple[float, float, float] = (0.0, 1.0, 0.0)
    elevation_deg: float = 90.0
    azimuth_deg: float = 0.0
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    intensity: float = 0.0
    solid_angle: float = 0.0

    @classmethod
    def none(cls) -> "SunEstimate":
        """The "no sun" estimate."""
        return cls(found=False)

    @classmethod
    def from_direction(
        cls,
        direction,
        color=(1.0, 1.0, 1.0),
        intensity: float = 0.0,
        solid_angle: float = 0.0,
        found: bool = True,
    ) -> "SunEstimate":
        """Build an estimate from a direction, filling elevation and azimuth.

        Parameters
        ----------
        direction : array_like
            Vector towards the light (normalised here).
        color : array_like
            Linear RGB (normalised here to luminance 1).
        intensity, solid_angle : float
            As the attributes.
        found : bool
            As the attribute.

        Returns
        -------
        SunEstimate
        """
        d = np.asarray(direction, dtype=np.float64)
        n = float(np.linalg.norm(d))
        d = d / n if n > 0 else np.array([0.0, 1.0, 0.0])
        c = np.asarray(color, dtype=np.float64)
        y = float(luminance(c))
        c = c / y if y > 0 else np.ones(3)
        elev = math.degrees(math.asin(float(np.clip(d[1], -1.0, 1.0))))
        azim = math.degrees(math.atan2(d[0], -d[2]))
        return cls(
            found=bool(found),
            direction=tuple(float(v) for v in d),
            elevation_deg=float(elev),
            azimuth_deg=float(azim),
            color=tuple(float(v) for v in c),
            intensity=float(intensity),
            solid_angle=float(solid_angle),
        )

    def to_dict(self) -> dict:
        """JSON-ready dictionary (lists instead of tuples).

        Returns
        -------
        dict
        """
        d = asdict(self)
        d["direction"] = list(self.direction)
        d["color"] = list(self.color)
        return d
