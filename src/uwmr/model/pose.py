"""A model's posed vertices on the CPU: the numpy reference of the GPU's morph + skinning, and the
box a model fills all through a clip."""

from __future__ import annotations

import numpy as np

from .rig import blend_matrices, morph, skin_points


def posed_primitives(model, clip=None, time: float = 0.0):
    """Per primitive (positions (n, 3), normals (n, 3)) in model space at ``time`` of ``clip`` —
    the numpy reference of the GPU's morph + skinning. A static model returns its own arrays."""
    if model.rig is None:
        return [(p.positions.astype(np.float64), p.normals.astype(np.float64)) for p in model.primitives]
    palette, weights = model.rig.pose(clip, time)
    out = []
    for p in model.primitives:
        w = weights.get(p.node)
        pos = morph(p.positions, [d[0] for d in p.targets], w) if p.targets else p.positions.astype(np.float64)
        nrm = morph(p.normals, [d[1] for d in p.targets], w) if p.targets else p.normals.astype(np.float64)
        skin = blend_matrices(p.joints, p.weights, palette, p.offset)
        posed = skin_points(pos, skin)
        m = skin[:, :3, :3]
        cof = np.stack([np.cross(m[:, :, 1], m[:, :, 2]), np.cross(m[:, :, 2], m[:, :, 0]),
                        np.cross(m[:, :, 0], m[:, :, 1])], axis=2)  # columns: the cofactor matrix
        nn = np.einsum("njk,nk->nj", cof, nrm)
        nn /= np.maximum(np.linalg.norm(nn, axis=1, keepdims=True), 1e-12)
        out.append((posed, nn))
    return out


def clip_bounds(model, clip: int, samples: int = 12) -> np.ndarray:
    """The box holding ``model`` in its rest pose and in ``clip`` at ``samples`` times across it."""
    lo, hi = model.bounds[0].copy(), model.bounds[1].copy()
    c = model.rig.clips[clip]
    for t in np.linspace(c.start, c.end, samples):
        pos = np.concatenate([p for p, _ in posed_primitives(model, clip, float(t))])
        lo, hi = np.minimum(lo, pos.min(0)), np.maximum(hi, pos.max(0))
    return np.stack([lo, hi])
