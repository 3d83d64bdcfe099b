"""The textures of the last rendered frame as numpy arrays (``uwmr textures``, the API's
``write_textures``, the tests): what :meth:`Renderer.textures` returns."""

from __future__ import annotations

import numpy as np


def frame_textures(renderer) -> dict:
    """The textures generated for the last rendered frame, as float32 numpy arrays.

    ``ibl_radiance`` (32, 64, 3) linear radiance that lights the objects (sun region removed, the
    sun is the directional light), ``fog`` (8, 16, 3) linear fog colours, ``water_height`` (N, N)
    metres above the mean surface, ``water_normal`` (N, N, 3), ``caustics`` (R, R) relative light,
    and ``sun`` (a dict). Rows of the water and caustic maps follow world z, columns world x.
    The water and caustic maps are rendered here when the frame's mode did not need them.
    """
    frame = renderer.last_frame
    scene = frame.scene
    if not frame.effects.water:
        renderer.water.draw(scene.water, frame.t)
        renderer.caustics.draw(renderer.water.tex, scene.water, scene.caustics, frame.sun_dir)
    height, normal = renderer.water.read()
    sun = frame.sun.to_dict() if frame.sun is not None else {}
    sun["direction_used"] = [float(v) for v in frame.sun_dir]
    sun["irradiance_used"] = [float(v) for v in frame.sun_irradiance]
    return {
        "ibl_radiance": np.asarray(frame.lighting.radiance, np.float32),
        "fog": np.asarray(renderer.fog, np.float32),
        "water_height": height,
        "water_normal": normal,
        "caustics": renderer.caustics.read(),
        "sun": sun,
    }
