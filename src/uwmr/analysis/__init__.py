"""Per-frame lighting from the video: inverse tone mapping, IBL, SH9 irradiance, sun detection.

Paper §3.1 (after MR360 [29] and Iorns & Rhee [12]); see ARCHITECTURE "Per-frame pipeline", item 2.
"""

from .color import linear_to_srgb, luminance, srgb_to_linear
from .equirect import (
    direction_to_uv,
    downsample_area,
    equirect_directions,
    solid_angles,
    uv_to_direction,
)
from .frame import FrameLighting, analyse_frame
from .ibl import (
    radiance_map,
    remove_sun,
    sh9_irradiance,
    sh9_project,
    sh9_shader_constants,
)
from .itm import inverse_tone_map
from .sun import detect_sun
from .sun_estimate import SunEstimate
from .sun_tracker import SunTracker

__all__ = [
    "detect_sun",
    "SunEstimate",
    "SunTracker",
    "inverse_tone_map",
    "srgb_to_linear",
    "linear_to_srgb",
    "luminance",
    "equirect_directions",
    "solid_angles",
    "direction_to_uv",
    "uv_to_direction",
    "downsample_area",
    "radiance_map",
    "sh9_project",
    "sh9_irradiance",
    "sh9_shader_constants",
    "remove_sun",
    "analyse_frame",
    "FrameLighting",
]
