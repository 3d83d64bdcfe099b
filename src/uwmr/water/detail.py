"""The two scrolling detail normal maps of the water surface (paper §3.2).

"We define medium to large waves using Gerstner waves and apply two scrolling normal maps to add
small wave detail, such as those caused by wind or surface tension ... The two normal maps scroll
at an offset of -45° and 45°." The map is a seeded, periodic slope field (a sum of sinusoids with
integer wave vectors, so it tiles exactly); the water pass samples it twice, scrolled along
``water.direction ± 45°``, and adds the slopes to the Gerstner normal.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["detail_slopes", "detail_repeats", "detail_offsets", "DETAIL_SLOPE", "DETAIL_SPEED"]

#: RMS world slope of one detail map at ``water.detail_strength = 1`` (small ripples: about 3.5°).
DETAIL_SLOPE = 0.06
#: Scroll speed of the detail maps at ``water.speed = 1`` (m/s): a light breeze's ripples.
DETAIL_SPEED = 0.3
#: Ripples per map side before ``water.detail_scale``; the map repeats over the tile.
_FREQUENCIES = (3, 9)


def detail_slopes(size: int = 128, seed: int = 0, components: int = 24) -> np.ndarray:
    """A periodic detail slope map: ``(size, size, 2)`` float32 ``(dh/du, dh/dv)``, unit RMS per axis.

    ``h(u, v) = sum_k a_k sin(2 pi (m_k u + n_k v) + p_k)`` with integer ``(m_k, n_k)``, so the map
    repeats exactly over ``u, v`` in [0, 1); rows follow v, columns u.
    """
    rng = np.random.default_rng(int(seed) + 7919)
    u = (np.arange(size) + 0.5) / size
    uu, vv = np.meshgrid(u, u, indexing="xy")
    du = np.zeros((size, size))
    dv = np.zeros((size, size))
    lo, hi = _FREQUENCIES
    for _ in range(components):
        while True:
            m, n = rng.integers(-hi, hi + 1, size=2)
            if lo * lo <= m * m + n * n <= hi * hi:
                break
        amp = 1.0 / math.hypot(m, n)  # steeper for longer ripples, like a wind-wave spectrum
        phase = rng.uniform(0, 2 * math.pi)
        c = amp * 2 * math.pi * np.cos(2 * math.pi * (m * uu + n * vv) + phase)
        du += m * c
        dv += n * c
    du /= np.sqrt(np.mean(du ** 2))
    dv /= np.sqrt(np.mean(dv ** 2))
    return np.stack([du, dv], axis=-1).astype(np.float32)


def detail_repeats(detail_scale: float) -> int:
    """How often the detail map repeats over one water tile: an integer, so the water still tiles."""
    return max(1, int(round(4.0 / float(detail_scale))))


def detail_offsets(direction_deg: float, speed: float, t: float, tile_size: float,
                   repeats: int) -> np.ndarray:
    """Scroll offsets (map uv, in [0, 1)) of the two maps at time ``t``: along direction -45° and +45°."""
    out = []
    for off in (-45.0, 45.0):
        a = math.radians(direction_deg + off)
        dist = DETAIL_SPEED * speed * t * repeats / tile_size
        out.append(((math.cos(a) * dist) % 1.0, (math.sin(a) * dist) % 1.0))
    return np.array(out, dtype=np.float64)
