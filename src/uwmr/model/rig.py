"""The node hierarchy, skins and clips of a glTF model, and its pose at a time (numpy reference).

A pose is a *matrix palette*: one 4×4 model-space matrix per slot, laid out as

- one block per skin: ``globalTransform(joint_j) · inverseBindMatrix_j`` for each of its joints
  (glTF 2.0 §3.7.3 "Skins": the mesh node's own transform is ignored for a skinned mesh);
- one slot per node that holds a mesh: that node's global transform (rigid, non-skinned meshes,
  and the vertices of a skinned mesh whose weights are all zero, which keep their rest place).

A vertex is placed by ``Σ w_i · palette[offset + j_i] · p`` (four influences), where ``offset``
is its primitive's block. The GPU does the same sum (``shaders/lib/skinning.glsl``) from the same
palette, uploaded as an RGBA32F texture with four texels per matrix (its columns).

Morph targets (§3.7.2.2) are blended on the CPU before skinning: ``p = p₀ + Σ_k w_k · Δp_k`` (and
the same for normals and tangents), with the node's weights, else the mesh's default weights,
replaced by an animated ``weights`` channel.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .sampling import sample

#: Joints per skin that the GPU path takes (the joint texture has one row per matrix).
MAX_JOINTS = 1024


def trs_matrices(t: np.ndarray, r: np.ndarray, s: np.ndarray) -> np.ndarray:
    """(n, 4, 4) T · R · S of n translations, unit quaternions (x, y, z, w) and scales."""
    x, y, z, w = r[:, 0], r[:, 1], r[:, 2], r[:, 3]
    m = np.zeros((len(t), 4, 4))
    m[:, 0, 0], m[:, 0, 1], m[:, 0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)
    m[:, 1, 0], m[:, 1, 1], m[:, 1, 2] = 2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)
    m[:, 2, 0], m[:, 2, 1], m[:, 2, 2] = 2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)
    m[:, :3, :3] *= s[:, None, :]
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


@dataclass
class Node:
    name: str
    parent: int | None = None
    translation: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rotation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    scale: np.ndarray = field(default_factory=lambda: np.ones(3))
    matrix: np.ndarray | None = None       # (4, 4) when the file gives a matrix instead of TRS
    mesh: int | None = None
    skin: int | None = None
    weights: np.ndarray | None = None      # morph weights of this node's mesh (node or mesh default)


@dataclass
class Skin:
    name: str
    joints: np.ndarray                     # (j,) node indices
    inverse_bind: np.ndarray               # (j, 4, 4)


@dataclass
class Clip:
    name: str
    channels: list

    @property
    def start(self) -> float:
        return min((float(c.times[0]) for c in self.channels), default=0.0)

    @property
    def end(self) -> float:
        return max((float(c.times[-1]) for c in self.channels), default=0.0)

    @property
    def duration(self) -> float:
        return self.end - self.start


def auto_clip(names) -> int | None:
    """The clip ``clip = ""`` plays: one whose name contains "swim", preferring one that also
    contains "normal" or "slow"; else the first clip; else None."""
    names = [n.lower() for n in names]
    swim = [i for i, n in enumerate(names) if "swim" in n]
    for i in swim:
        if "normal" in names[i] or "slow" in names[i]:
            return i
    if swim:
        return swim[0]
    return 0 if names else None


class Rig:
    """Nodes (parents before children in :attr:`order`), skins, clips and the palette layout."""

    def __init__(self, nodes: list, skins: list, clips: list):
        self.nodes, self.skins, self.clips = nodes, skins, clips
        self.order = self._topological()
        self.skin_offset = []
        n = 0
        for s in skins:
            self.skin_offset.append(n)
            n += len(s.joints)
        self.node_slot = {}
        for i, node in enumerate(nodes):
            if node.mesh is not None:
                self.node_slot[i] = n
                n += 1
        self.slot_count = n

    def _topological(self) -> list:
        order, seen = [], set()

        def visit(i):
            if i in seen:
                return
            p = self.nodes[i].parent
            if p is not None:
                visit(p)
            seen.add(i)
            order.append(i)

        for i in range(len(self.nodes)):
            visit(i)
        return order

    @property
    def clip_names(self) -> list:
        return [c.name for c in self.clips]

    def clip_index(self, spec: str, where: str = "clip", model: str = "the model") -> int | None:
        """The clip named by ``spec`` ("" auto, "none", a name, or an index); raises ValueError
        with a one-line reason (naming ``where``, and ``model`` for an unknown name) for an unknown
        name or an index out of range."""
        spec = spec.strip()
        if spec == "":
            return auto_clip(self.clip_names)
        if spec.lower() == "none":
            return None
        if spec in self.clip_names:
            return self.clip_names.index(spec)
        listing = ", ".join(repr(n) for n in self.clip_names) if self.clips else "none (it has no clips)"
        if spec.lstrip("-").isdigit():
            i = int(spec)
            if 0 <= i < len(self.clips):
                return i
            raise ValueError(f"{where}: clip index {i} is out of range; the model has {len(self.clips)} "
                             f"clip(s): {listing}")
        raise ValueError(f"{where}: {spec!r} is not a clip of {model}; its clips: {listing}")

    def clip_time(self, clip: int | None, t: float, speed: float = 1.0, offset: float = 0.0) -> float:
        """Time within ``clip`` of scene time ``t``: ``t·speed + offset`` looped over the clip."""
        if clip is None:
            return 0.0
        c = self.clips[clip]
        tc = t * speed + offset
        if c.duration <= 0.0:
            return c.start
        return c.start + float(np.mod(tc, c.duration))

    # -- pose --------------------------------------------------------------------------------
    def local_state(self, clip: int | None, time: float):
        """Per node (translation, rotation, scale) and per node morph weights at ``time`` of
        ``clip`` (None: the rest pose)."""
        trs = [(n.translation.copy(), n.rotation.copy(), n.scale.copy()) for n in self.nodes]
        weights = {i: (None if n.weights is None else n.weights.copy()) for i, n in enumerate(self.nodes)}
        if clip is not None:
            for ch in self.clips[clip].channels:
                v = sample(ch, time)
                if ch.path == "weights":
                    weights[ch.node] = v
                else:
                    t, r, s = trs[ch.node]
                    k = {"translation": 0, "rotation": 1, "scale": 2}[ch.path]
                    trs[ch.node] = tuple(v if j == k else x for j, x in enumerate((t, r, s)))
        return trs, weights

    def global_matrices(self, clip: int | None = None, time: float = 0.0) -> np.ndarray:
        """(n, 4, 4) model-space transform of every node."""
        trs, _ = self.local_state(clip, time)
        return self._globals(trs)

    def _globals(self, trs) -> np.ndarray:
        if not self.nodes:
            return np.zeros((0, 4, 4))
        local = trs_matrices(*(np.array([v[k] for v in trs], np.float64) for k in range(3)))
        out = np.zeros((len(self.nodes), 4, 4))
        for i in self.order:
            node = self.nodes[i]
            m = node.matrix if node.matrix is not None else local[i]
            out[i] = m if node.parent is None else out[node.parent] @ m
        return out

    def pose(self, clip: int | None = None, time: float = 0.0):
        """(palette (slots, 4, 4) float64, morph weights per mesh node) at ``time`` of ``clip``."""
        trs, weights = self.local_state(clip, time)
        g = self._globals(trs)
        palette = np.zeros((max(self.slot_count, 1), 4, 4))
        for s, skin in enumerate(self.skins):
            o = self.skin_offset[s]
            palette[o:o + len(skin.joints)] = g[skin.joints] @ skin.inverse_bind
        for node, slot in self.node_slot.items():
            palette[slot] = g[node]
        return palette, {n: weights[n] for n in self.node_slot}


def morph(base: np.ndarray, deltas: list, weights) -> np.ndarray:
    """``base + Σ_k w_k · deltas[k]`` (deltas that are None count as zero)."""
    out = np.array(base, np.float64)
    if weights is None:
        return out
    for w, d in zip(weights, deltas):
        if d is not None and w != 0.0:
            out += float(w) * d
    return out


def blend_matrices(joints: np.ndarray, weights: np.ndarray, palette: np.ndarray, offset: int) -> np.ndarray:
    """(n, 4, 4) per-vertex skin matrices: ``Σ_i weights[:, i] · palette[offset + joints[:, i]]``."""
    idx = offset + np.rint(joints).astype(np.int64)
    return np.einsum("ni,nijk->njk", weights.astype(np.float64), palette[idx])


def skin_points(points: np.ndarray, matrices: np.ndarray) -> np.ndarray:
    """(n, 3) ``points`` each moved by its (n, 4, 4) skin matrix (:func:`blend_matrices`)."""
    p = np.concatenate([points, np.ones((len(points), 1))], axis=1)
    return np.einsum("njk,nk->nj", matrices, p)[:, :3]
