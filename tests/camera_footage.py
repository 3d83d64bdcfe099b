"""Generated footage with known blur and noise, for the camera-matching tests.

Not an easy image: smooth gradients under everything, flat and textured polygons and discs with
edges at every orientation and contrasts from faint to strong, a band-limited texture on part of
them, colours, then a Gaussian blur of exactly ``blur`` px (rendered at 4× and point-sampled,
so the blur is that of the continuous scene), noise constant or signal dependent
(Poisson–Gaussian: σ² ∝ a + level), and 8-bit quantisation.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

SS = 4  # supersampling of the sharp scene


def sharp_scene(h: int, w: int, seed: int = 0) -> np.ndarray:
    """(h*SS, w*SS, 3) float code values of the sharp scene (before blur and noise)."""
    rng = np.random.default_rng(seed)
    H, W = h * SS, w * SS
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32) / SS
    # Smooth gradients: a ramp and a slow wave, per channel.
    img = np.empty((H, W, 3), np.float32)
    for c in range(3):
        g = rng.uniform(-0.25, 0.25, 2)
        img[..., c] = (110 + 30 * c - 30 + g[0] * xx * 160 / w + g[1] * yy * 160 / h
                       + 12 * np.sin(xx / w * 5 + c) * np.cos(yy / h * 3))
    # Band-limited texture at the output's scale (σ 2.5 px), for the textured shapes.
    tex = ndimage.gaussian_filter(rng.standard_normal((h, w)), 2.5)
    tex = ndimage.zoom(tex / tex.std(), SS, order=1)[:H, :W]
    n = max(12, (h * w) // 2500)
    for i in range(n):
        cy, cx = rng.uniform(0, h), rng.uniform(0, w)
        r = rng.uniform(6, 0.18 * min(h, w))
        level = rng.uniform(40, 215, 3)
        if rng.random() < 0.5:
            inside = (yy - cy) ** 2 + (xx - cx) ** 2 < r * r
        else:
            k = rng.integers(3, 7)
            ang = np.sort(rng.uniform(0, 2 * np.pi, k))
            inside = np.ones((H, W), bool)
            # A convex polygon: the intersection of the half-planes of its sides.
            pts = np.stack([cx + r * np.cos(ang), cy + r * np.sin(ang)], 1)
            for j in range(k):
                (x0, y0), (x1, y1) = pts[j], pts[(j + 1) % k]
                inside &= (xx - x0) * (y1 - y0) - (yy - y0) * (x1 - x0) <= 0
            if inside.sum() == 0:
                inside = (xx - x0) * (y1 - y0) - (yy - y0) * (x1 - x0) <= 0
        textured = rng.random() < 0.35
        for c in range(3):
            val = level[c] + (rng.uniform(6, 18) * tex if textured else 0.0)
            img[..., c] = np.where(inside, val, img[..., c])
    return img


def footage(h: int = 240, w: int = 320, blur: float = 1.0, noise: float = 5.0,
            signal_dependent: bool = False, seed: int = 0, scene=None) -> np.ndarray:
    """(h, w, 3) uint8 footage: the scene blurred by ``blur`` px and with noise ``noise`` (its σ at
    level 128 when ``signal_dependent``, where σ(v) = noise · sqrt((v + 32) / 160))."""
    rng = np.random.default_rng(seed + 1000)
    img = sharp_scene(h, w, seed) if scene is None else scene
    out = np.empty((h, w, 3), np.float64)
    o = SS // 2  # the centre sample of each pixel's 4×4
    for c in range(3):
        b = ndimage.gaussian_filter(img[..., c], blur * SS, mode="reflect") if blur > 0 else img[..., c]
        out[..., c] = b[o::SS, o::SS]
    sig = noise_sigma(out, noise, signal_dependent)
    out = out + sig * rng.standard_normal(out.shape)
    return np.clip(np.round(out), 0, 255).astype(np.uint8)


def noise_sigma(level, noise: float, signal_dependent: bool):
    """The true σ of :func:`footage` at ``level`` (code values)."""
    level = np.asarray(level, float)
    return noise * np.sqrt((level + 32.0) / 160.0) if signal_dependent else np.full_like(level, noise)
