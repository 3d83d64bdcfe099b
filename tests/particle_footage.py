"""Generated footage with particles of known angular density, size, contrast and drift (issue 26).

A real panorama (the repo's ``coral_top.jpg``, the top eye of an underwater 360° photo) resized to a
small equirect eye; on it, per frame, particles uniform over the sphere (``density`` per steradian),
each a Gaussian spot of FWHM ``diameter`` degrees *in angle* (the great-circle distance from its
centre, so it is stretched in pixels towards the poles as real footage is), ``contrast`` 8-bit
levels at its centre in ``color``; each moves by ``drift`` [right, up] deg/s (right along the
latitude circle, ``Δφ = right Δt / cos θ``) times a per-particle factor ``1 ± spread``. Sensor
noise σ ``noise`` per frame, then H.264 (libx264, crf 16, yuv420p).
"""

from __future__ import annotations

from pathlib import Path

import av
import numpy as np
from PIL import Image

ASSETS = Path(__file__).resolve().parents[1] / "src" / "uwmr" / "assets"
FPS = 10.0


def panorama(w: int, h: int) -> np.ndarray:
    """(h, w, 3) float code values of the coral photo at w × h."""
    img = Image.open(ASSETS / "coral_top.jpg").convert("RGB").resize((w, h), Image.BICUBIC)
    return np.asarray(img, np.float64)


def particle_field(density: float, seed: int):
    """(lon, lat) degrees of ``density`` × 4π particles uniform on the sphere, and a speed factor."""
    rng = np.random.default_rng(seed)
    n = rng.poisson(density * 4.0 * np.pi)
    lon = rng.uniform(-180.0, 180.0, n)
    lat = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n)))
    return lon, lat, rng


def frames(w=512, h=256, n=6, density=40.0, diameter=2.0, contrast=40.0, drift=(8.0, -3.0),
           spread=0.1, color=(1.0, 1.0, 0.9), noise=1.0, seed=0, still=False) -> list:
    """``n`` (h, w, 3) uint8 frames at :data:`FPS` (``density`` 0: no particles; ``still``: the
    panorama repeated, no noise)."""
    base = panorama(w, h)
    if still:
        return [np.clip(np.round(base), 0, 255).astype(np.uint8)] * n
    lon0, lat0, rng = particle_field(density, seed)
    k = 1.0 + spread * rng.uniform(-1.0, 1.0, len(lon0)) * np.sqrt(3.0)
    sigma = np.radians(diameter) / (2.0 * np.sqrt(2.0 * np.log(2.0)))
    lon_px = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    lat_px = np.pi / 2 - (np.arange(h) + 0.5) / h * np.pi
    reach = 4.0 * sigma
    out = []
    for f in range(n):
        t = f / FPS
        lat = lat0 + drift[1] * k * t
        lon = lon0 + drift[0] * k * t / np.cos(np.radians(0.5 * (lat0 + lat)))
        lat_r, lon_r = np.radians(lat), np.radians(lon)
        img = base.copy()
        for la, lo in zip(lat_r, lon_r):
            if abs(la) > np.radians(85.0):
                continue
            rows = np.flatnonzero(np.abs(lat_px - la) < reach)
            dlo = (lon_px - lo + np.pi) % (2 * np.pi) - np.pi
            cols = np.flatnonzero(np.abs(dlo) < reach / np.cos(abs(la) + reach))
            if len(rows) == 0 or len(cols) == 0:
                continue
            cl = np.cos(lat_px[rows])[:, None]
            cosd = (np.sin(la) * np.sin(lat_px[rows])[:, None] + np.cos(la) * cl * np.cos(dlo[cols])[None])
            d = np.arccos(np.clip(cosd, -1.0, 1.0))
            spot = contrast * np.exp(-0.5 * (d / sigma) ** 2)
            img[np.ix_(rows, cols)] += spot[..., None] * np.asarray(color)
        img += noise * rng.standard_normal(img.shape)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return out


def write_h264(path, images, fps: float = FPS) -> Path:
    """Encode ``images`` (uint8 RGB) as an H.264 MP4 at ``path``."""
    h, w = images[0].shape[:2]
    with av.open(str(path), "w") as c:
        s = c.add_stream("libx264", rate=int(fps))
        s.width, s.height, s.pix_fmt = w, h, "yuv420p"
        s.options = {"crf": "16", "preset": "veryfast"}
        for img in images:
            for pkt in s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)
    return Path(path)


def read_frames(path) -> tuple:
    """(frames (h, w, 3) uint8, times s) of a video."""
    imgs, times = [], []
    with av.open(str(path)) as c:
        for fr in c.decode(video=0):
            imgs.append(fr.to_ndarray(format="rgb24"))
            times.append(float(fr.time))
    return imgs, times
