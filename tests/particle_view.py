"""Virtual particles measured in a perspective view (issue 26): the render with particles minus the
render without, its blobs counted per steradian and followed between two frames."""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree


def pixel_directions(w: int, h: int, fov_deg: float) -> np.ndarray:
    """(h, w, 3) unit view directions of a yaw 0, pitch 0 camera (row 0 at the top)."""
    ty = np.tan(np.radians(fov_deg) / 2)
    tx = ty * w / h
    x = (2 * (np.arange(w) + 0.5) / w - 1) * tx
    y = (1 - 2 * (np.arange(h) + 0.5) / h) * ty
    d = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((h, w))), -1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def solid_angle(w: int, h: int, fov_deg: float, margin: int = 0) -> float:
    """Solid angle (sr) of the view's pixels at least ``margin`` px from its edges."""
    ty = np.tan(np.radians(fov_deg) / 2)
    px = 2 * ty / h                                  # a pixel's side on the image plane at z = -1
    x = (2 * (np.arange(w) + 0.5) / w - 1) * ty * w / h
    y = (1 - 2 * (np.arange(h) + 0.5) / h) * ty
    dom = px * px / (1 + x[None, :] ** 2 + y[:, None] ** 2) ** 1.5
    return float(dom[margin:h - margin, margin:w - margin].sum())


def blobs(diff: np.ndarray, threshold: float = 4.0, margin: int = 4) -> np.ndarray:
    """(n, 2) sub-pixel (x, y) of the bright blobs of a (h, w) difference image (8-bit levels)."""
    sm = ndimage.gaussian_filter(diff, 0.8)
    peaks = (sm > threshold) & (sm == ndimage.maximum_filter(sm, size=5))
    h, w = diff.shape
    peaks[:margin], peaks[h - margin:], peaks[:, :margin], peaks[:, w - margin:] = False, False, False, False
    ys, xs = np.nonzero(peaks)
    out = []
    for y, x in zip(ys, xs):
        win = np.maximum(diff[y - 2:y + 3, x - 2:x + 3], 0)
        oy, ox = np.mgrid[-2:3, -2:3]
        s = win.sum()
        out.append((x + (win * ox).sum() / s, y + (win * oy).sum() / s))
    return np.asarray(out).reshape(-1, 2)


def angles(xy: np.ndarray, w: int, h: int, fov_deg: float) -> np.ndarray:
    """(n, 2) longitude, latitude (deg) of pixel positions."""
    ty = np.tan(np.radians(fov_deg) / 2)
    x = (2 * (xy[:, 0] + 0.5) / w - 1) * ty * w / h
    y = (1 - 2 * (xy[:, 1] + 0.5) / h) * ty
    return np.stack([np.degrees(np.arctan2(x, 1.0)), np.degrees(np.arctan2(y, np.hypot(x, 1.0)))], 1)


def drift(a: np.ndarray, b: np.ndarray, dt: float, reach: float = 4.0) -> np.ndarray:
    """Median [right, up] deg/s of blobs ``a`` -> ``b`` (lon, lat in degrees), nearest neighbours
    after the pairs' common shift (the mode of the displacements)."""
    pairs = cKDTree(a).query_ball_point(b, reach)
    ij = [(i, j) for j, p in enumerate(pairs) for i in p]
    d = np.array([b[j] - a[i] for i, j in ij])
    lat = np.radians(np.array([0.5 * (a[i, 1] + b[j, 1]) for i, j in ij]))
    if len(d) == 0:
        return np.array([np.nan, np.nan])
    hist, ex, ey = np.histogram2d(d[:, 0], d[:, 1], bins=16, range=[[-reach, reach], [-reach, reach]])
    i, j = np.unravel_index(np.argmax(ndimage.uniform_filter(hist, 3, mode="constant")), hist.shape)
    mode = np.array([(ex[i] + ex[i + 1]) / 2, (ey[j] + ey[j + 1]) / 2])
    for _ in range(3):
        near = np.linalg.norm(d - mode, axis=1) < 0.6
        mode = d[near].mean(0)
    near = np.linalg.norm(d - mode, axis=1) < 0.4
    v = d[near] / dt
    return np.array([np.median(v[:, 0] * np.cos(lat[near])), np.median(v[:, 1])])
