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
           spread=0.1, color=(1.0, 1.0, 0.9), noise=1.0, seed=0, still=False, patch=None) -> list:
    """``n`` (h, w, 3) uint8 frames at :data:`FPS` (``density`` 0: no particles; ``still``: the
    panorama repeated, no noise; ``patch`` (lon0, lon1, lat0, lat1) degrees: only the particles
    there, a cluster like moving leaves)."""
    base = panorama(w, h)
    if still:
        return [np.clip(np.round(base), 0, 255).astype(np.uint8)] * n
    lon0, lat0, rng = particle_field(density, seed)
    if patch is not None:
        inside = (lon0 >= patch[0]) & (lon0 < patch[1]) & (lat0 >= patch[2]) & (lat0 < patch[3])
        lon0, lat0 = lon0[inside], lat0[inside]
    k = 1.0 + spread * rng.uniform(-1.0, 1.0, len(lon0)) * np.sqrt(3.0)
    sigma = np.radians(diameter) / (2.0 * np.sqrt(2.0 * np.log(2.0)))
    lon_px = (np.arange(w) + 0.5) / w * 2 * np.pi - np.pi
    lat_px = np.pi / 2 - (np.arange(h) + 0.5) / h * np.pi
    out = []
    for f in range(n):
        t = f / FPS
        lat = lat0 + drift[1] * k * t
        lon = lon0 + drift[0] * k * t / np.cos(np.radians(0.5 * (lat0 + lat)))
        lat_r, lon_r = np.radians(lat), np.radians(lon)
        lum = np.zeros((h, w))
        _splat(lum, lat_r, lon_r, lat_px, lon_px, sigma, contrast)
        img = base + lum[..., None] * np.asarray(color)
        img += noise * rng.standard_normal(img.shape)
        out.append(np.clip(np.round(img), 0, 255).astype(np.uint8))
    return out


def _splat(lum, lat, lon, lat_px, lon_px, sigma: float, contrast: float, band: float = 5.0) -> None:
    """Add each particle's Gaussian spot (in angle) to ``lum``, particles grouped by latitude band so
    that each group's windows are one array (|latitude| > 85° left out)."""
    h, w = lum.shape
    reach = 4.0 * sigma
    dlat, dlon = np.pi / h, 2 * np.pi / w
    keep = np.abs(lat) <= np.radians(85.0)
    lat, lon = lat[keep], lon[keep]
    group = np.floor(np.degrees(np.abs(lat)) / band).astype(int)
    for g in np.unique(group):
        sel = group == g
        la, lo = lat[sel], lon[sel]
        top = min(np.radians((g + 1) * band) + reach, np.radians(89.0))
        R = int(np.ceil(reach / dlat)) + 1
        C = int(np.ceil(reach / np.cos(top) / dlon)) + 1
        cy = np.round((np.pi / 2 - la) / dlat - 0.5).astype(int)
        cx = np.round((lo + np.pi) / dlon - 0.5).astype(int)
        oy, ox = np.mgrid[-R:R + 1, -C:C + 1]
        rows = cy[:, None, None] + oy[None]
        cols = (cx[:, None, None] + ox[None]) % w
        ok = (rows >= 0) & (rows < h)
        rows = np.clip(rows, 0, h - 1)
        lat_p, lon_p = lat_px[rows], lon_px[cols]
        cosd = (np.sin(la)[:, None, None] * np.sin(lat_p)
                + np.cos(la)[:, None, None] * np.cos(lat_p) * np.cos(lon_p - lo[:, None, None]))
        d = np.arccos(np.clip(cosd, -1.0, 1.0))
        spot = np.where(ok & (d < reach), contrast * np.exp(-0.5 * (d / sigma) ** 2), 0.0)
        np.add.at(lum, (rows.ravel(), cols.ravel()), spot.ravel())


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
