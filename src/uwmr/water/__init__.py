"""The water surface: Gerstner waves (paper §3.2, eq. 1) and the god-ray phase function.

numpy references that the GPU passes are tested against (ARCHITECTURE, "Style we follow").
"""

from .gerstner import (
    Wave,
    displace,
    height_field,
    make_waves,
    single_wave_height,
)
from .phase import henyey_greenstein, sun_phase

__all__ = [
    "Wave",
    "make_waves",
    "displace",
    "height_field",
    "single_wave_height",
    "henyey_greenstein",
    "sun_phase",
]
