"""Connected regions of an equirect mask on the sphere, and a region's contrast with its ring.

An equirect image's left and right columns meet (longitude wraps) and its top and bottom rows each
meet at a pole, so regions that touch across the seam or at a pole are one region on the sphere.
Sun detection (:mod:`uwmr.analysis.sun`) and the inverse tone mapping's clipped-region weights
(:mod:`uwmr.analysis.itm`) label their masks with :func:`label_sphere`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

__all__ = ["label_sphere", "ring_contrast"]

_STRUCT8 = np.ones((3, 3), dtype=bool)


def label_sphere(mask: np.ndarray) -> tuple[np.ndarray, int]:
    """Label 8-connected regions of an equirect mask, merged across the seam and the poles."""
    lab, n = ndimage.label(mask, structure=_STRUCT8)
    if n <= 1:
        return lab, n
    left, right = lab[:, 0], lab[:, -1]
    pairs = [np.stack([left, right], 1)]
    pairs.append(np.stack([left[1:], right[:-1]], 1))  # diagonal neighbours across the seam
    pairs.append(np.stack([left[:-1], right[1:]], 1))
    # Every pixel of the top (bottom) row lies within one row-height of the pole, so regions
    # touching it meet there.
    for row in (lab[0], lab[-1]):
        ids = np.unique(row[row > 0])
        if ids.size > 1:
            pairs.append(np.stack([np.full(ids.size - 1, ids[0]), ids[1:]], 1))
    p = np.concatenate(pairs)
    p = p[(p[:, 0] > 0) & (p[:, 1] > 0) & (p[:, 0] != p[:, 1])]
    if p.size == 0:
        return lab, n
    graph = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(n + 1, n + 1))
    ncomp, comp = connected_components(graph, directed=False)
    # Cyclic shift of the component ids so the background (label 0) stays 0; the merged
    # regions are then numbered 1..ncomp-1.
    remap = ((comp - comp[0]) % ncomp).astype(lab.dtype)
    return remap[lab], int(ncomp - 1)


def ring_contrast(
    y: np.ndarray, dw: np.ndarray, region: np.ndarray, region_mean: float, ring_deg: float
) -> float:
    """Region mean luminance over the mean of the ring of width ``ring_deg`` around it."""
    h, w = region.shape
    r = max(1, int(round(ring_deg * h / 180.0)))
    # Work on the rows the dilated region can reach; longitude wraps, latitude does not.
    rows = np.nonzero(region.any(axis=1))[0]
    r0, r1 = max(rows[0] - r, 0), min(rows[-1] + r + 1, h)
    sub = region[r0:r1]
    dil = ndimage.maximum_filter(sub, size=(2 * r + 1, 2 * r + 1), mode=("nearest", "wrap"))
    ring = dil & ~sub
    wr = dw[r0:r1][ring]
    if wr.size == 0:
        return math.inf
    ring_mean = float((y[r0:r1][ring] * wr).sum(dtype=np.float64) / wr.sum(dtype=np.float64))
    return region_mean / max(ring_mean, 1e-12)
