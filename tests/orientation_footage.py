"""Generated footage of a turning 360° camera, on a known orientation track (issue 32).

A world panorama (a real one: an HDR of ``../shared/data/hdri`` tone-mapped, or the repo's
``coral_top.jpg``; or a generated underwater scene with Snell's window round the world's up, its
edge rippled, the sun in it and shafts below) is
filmed per frame at ``[yaw, pitch, roll]``: the file's pixel of camera direction ``f`` shows the
world's direction ``R f`` (``camera_to_world``), looked up with the project's own numpy lookup
(``analysis/equirect.py``); sensor noise, then H.264 and back (``particle_footage``).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from PIL import Image

from uwmr.analysis.color import linear_to_srgb
from uwmr.analysis.equirect import camera_to_world, downsample_area, equirect_directions, equirect_lookup
from uwmr.analysis.snell_window import HALF_ANGLE

from .particle_footage import ASSETS, read_frames, write_h264

FPS = 10.0


def coral(w: int = 768) -> np.ndarray:
    """The repo's coral photo (an underwater 360° photo's top eye), float code values, w × w/2."""
    return _coral(w).copy()


@lru_cache(maxsize=2)
def _coral(w: int) -> np.ndarray:
    img = np.asarray(Image.open(ASSETS / "coral_top.jpg").convert("RGB"), np.float64)
    return downsample_area(img, w, w // 2).astype(np.float64)


def hdr_panorama(path, w: int = 768) -> np.ndarray:
    """An HDR panorama tone-mapped (exposure to a mid-grey median, Reinhard, sRGB), code values."""
    from uwmr.video import VideoSource
    with VideoSource(path) as src:
        lin = np.asarray(src.frame_at(0)[..., :3], np.float64)
    lin = lin * (0.18 / max(float(np.median(lin.mean(-1))), 1e-6))
    tone = lin / (1.0 + lin)
    return downsample_area(255.0 * linear_to_srgb(tone.astype(np.float32)), w, w // 2).astype(np.float64)


def snell_scene(w: int = 768, seed: int = 3, waves: float = 3.0, phase: float = 0.0) -> np.ndarray:
    """An underwater world: Snell's window (a bright sky with clouds and the sun in a disc of
    half-angle 48.6° about +Y, its edge rippled by ``waves`` degrees round the circle as waves
    bend it, and softened over 1.5°), blue water darkening downwards outside it with sun shafts
    round the horizon, the coral's textured lower half as the floor below the horizon; ``phase``
    (radians) moves the waves round the edge and the shafts (a static camera's moving light)."""
    return _snell_scene(w, seed, waves, phase).copy()


@lru_cache(maxsize=2)
def _snell_scene(w: int, seed: int, waves: float, phase: float = 0.0) -> np.ndarray:
    h = w // 2
    d = equirect_directions(w, h).astype(np.float64)
    elev = np.degrees(np.arcsin(np.clip(d[..., 1], -1.0, 1.0)))
    az = np.arctan2(d[..., 0], -d[..., 2])
    rng = np.random.default_rng(seed)
    water = np.array([20.0, 70.0, 120.0]) + (elev[..., None] + 90.0) / 180.0 * np.array([10.0, 40.0, 60.0])
    shafts = 30.0 * (0.5 + 0.5 * np.sin(40.0 * az + phase)) * np.clip((elev + 10.0) / 40.0, 0.0, 1.0)
    water = water + shafts[..., None] * np.array([0.6, 0.9, 1.0])
    edge = HALF_ANGLE + waves * (np.sin(5.0 * az + 1.0 + phase) + 0.5 * np.sin(13.0 * az - 2.0 * phase))
    inside = 1.0 / (1.0 + np.exp(((90.0 - elev) - edge) / 0.75))
    clouds = np.kron(rng.uniform(-1.0, 1.0, (h // 8, w // 8)), np.ones((8, 8)))[:h, :w, None]
    sun = np.array([0.3, 0.9, -0.2]) / np.linalg.norm([0.3, 0.9, -0.2])
    glow = 60.0 * np.exp(-(np.degrees(np.arccos(np.clip(d @ sun, -1.0, 1.0))) / 4.0) ** 2)
    sky = np.array([215.0, 232.0, 245.0]) + 15.0 * clouds + glow[..., None]
    img = water * (1.0 - inside[..., None]) + sky * inside[..., None]
    floor = np.clip(-elev / 8.0, 0.0, 1.0)[..., None]               # the floor fades in below
    return np.clip(img * (1.0 - floor) + coral(w) * floor, 0.0, 255.0)


def wobble_track(times) -> np.ndarray:
    """(n, 3) [yaw, pitch, roll] degrees: a 60° turn (smooth start and stop over the clip) and
    pitch and roll wobbles of ±8° at most from sines of 0.3-1.5 Hz."""
    t = np.asarray(times, np.float64)
    s = t / max(float(t[-1]), 1e-9)
    yaw = 60.0 * (3 * s ** 2 - 2 * s ** 3)
    pitch = 5.0 * np.sin(2 * np.pi * 0.3 * t + 0.4) + 3.0 * np.sin(2 * np.pi * 1.5 * t + 1.0)
    roll = 5.0 * np.sin(2 * np.pi * 0.5 * t + 2.0) + 3.0 * np.sin(2 * np.pi * 1.1 * t)
    return np.stack([yaw, pitch, roll], -1)


def film(world: np.ndarray, angles, w: int = 384, noise: float = 2.0, seed: int = 0) -> list:
    """One uint8 frame w × w/2 per ``[yaw, pitch, roll]``: the world seen at that orientation
    (the file's direction f shows the world's R f), plus Gaussian sensor noise of σ ``noise``."""
    rng = np.random.default_rng(seed)
    d = equirect_directions(w, w // 2).astype(np.float64)
    out = []
    for a in np.asarray(angles, np.float64).reshape(-1, 3):
        img = equirect_lookup(world, d @ camera_to_world(a).T)      # rows: (R f)^T = f^T R^T
        img = img + noise * rng.standard_normal(img.shape)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return out


def film_each(worlds, angles, noise: float = 1.0, seed: int = 0) -> list:
    """As :func:`film`, each frame of its own world (a changing scene: moving light, particles),
    at the worlds' own size."""
    rng = np.random.default_rng(seed)
    h, w = np.asarray(worlds[0]).shape[:2]
    d = equirect_directions(w, h).astype(np.float64)
    out = []
    for world, a in zip(worlds, np.asarray(angles, np.float64).reshape(-1, 3)):
        img = equirect_lookup(np.asarray(world, np.float64), d @ camera_to_world(a).T)
        img = img + noise * rng.standard_normal(img.shape)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return out


def coded(tmp_path, frames, name: str = "turn.mp4") -> tuple:
    """``frames`` through H.264 (crf 16) and back: (decoded frames, their times)."""
    return read_frames(write_h264(tmp_path / name, frames, FPS))


def rotation_errors(angles_est, angles_true) -> np.ndarray:
    """Degrees of the rotation between the estimated and the true orientation of each frame, each
    relative to its own first frame."""
    E0 = camera_to_world(angles_est[0])
    T0 = camera_to_world(angles_true[0])
    out = []
    for a, b in zip(angles_est, angles_true):
        q_est = E0.T @ camera_to_world(a)
        q_true = T0.T @ camera_to_world(b)
        c = (np.trace(q_est.T @ q_true) - 1.0) * 0.5
        out.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return np.asarray(out)
