"""The data of a model: primitives (flat vertex arrays), glTF PBR materials, and the model itself.

Data only (numpy, no GL): the loaders (:mod:`uwmr.model.load`, :mod:`uwmr.model.gltf`) fill these
and the renderer uploads them (``uwmr.render.meshes``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .pose import clip_bounds


@dataclass
class Material:
    """The glTF metallic-roughness material model (textures as RGBA uint8 arrays or None)."""

    base_color: tuple = (1.0, 1.0, 1.0, 1.0)
    metallic: float = 0.0
    roughness: float = 1.0
    base_color_texture: np.ndarray | None = None
    metallic_roughness_texture: np.ndarray | None = None   # G = roughness, B = metallic (glTF)
    normal_texture: np.ndarray | None = None
    alpha_mode: str = "OPAQUE"                             # OPAQUE | MASK | BLEND
    alpha_cutoff: float = 0.5
    double_sided: bool = False
    emissive: tuple = (0.0, 0.0, 0.0)                      # linear RGB, added to the lit colour
    emissive_texture: np.ndarray | None = None             # sRGB, multiplies ``emissive``


@dataclass
class Primitive:
    """One draw: interleaved-ready vertex arrays and its material.

    In a static model the arrays are in model space. In a rigged model (``Model.rig``) they are in
    the primitive's own (bind) space, and ``joints``/``weights`` place each vertex by the rig's
    matrix palette (:mod:`uwmr.model.rig`): slot ``offset + joints[:, i]`` with weight ``weights[:, i]``.
    """

    positions: np.ndarray   # (n, 3) float32
    normals: np.ndarray     # (n, 3) float32
    uvs: np.ndarray         # (n, 2) float32
    tangents: np.ndarray    # (n, 4) float32, w = handedness
    indices: np.ndarray     # (m*3,) uint32
    material: Material = field(default_factory=Material)
    colors: np.ndarray | None = None    # (n, 4) float32 linear COLOR_0, multiplies the base colour
    joints: np.ndarray | None = None    # (n, 4) float32 palette indices relative to ``offset``
    weights: np.ndarray | None = None   # (n, 4) float32, summing to 1
    offset: int = 0                     # first palette slot of this primitive's skin (or its node's)
    node: int | None = None             # the glTF node that draws it (its morph weights)
    targets: list = field(default_factory=list)  # morph targets: (Δpos, Δnormal, Δtangent) or None


@dataclass
class Model:
    path: Path
    primitives: list
    bounds: np.ndarray      # (2, 3) model-space box over all primitives (rigged: in the rest pose)
    #: Texture images the model refers to that are missing or could not be decoded (as written in
    #: the file); the materials that use them render with their base colour factor.
    missing_textures: list = field(default_factory=list)
    #: Skins, node animation and morph targets (:class:`uwmr.model.rig.Rig`); None for a static model.
    rig: object = None
    _clip_bounds: dict = field(default_factory=dict, repr=False)

    def clip_bounds(self, clip: int | None) -> np.ndarray:
        """(2, 3) box holding the model all through ``clip`` (sampled) and in its rest pose:
        ``bounds`` for a static model or no clip. For fits that must not change as it plays."""
        if self.rig is None or clip is None:
            return self.bounds
        if clip not in self._clip_bounds:
            self._clip_bounds[clip] = clip_bounds(self, clip)
        return self._clip_bounds[clip]

    @property
    def triangle_count(self) -> int:
        return sum(len(p.indices) // 3 for p in self.primitives)

    @property
    def clip_names(self) -> list:
        return self.rig.clip_names if self.rig is not None else []


def compute_tangents(pos, nrm, uv, idx) -> np.ndarray:
    """Per-vertex tangents (xyz, handedness w) from positions, normals and UVs (Lengyel's method)."""
    tri = idx.reshape(-1, 3)
    p0, p1, p2 = pos[tri[:, 0]], pos[tri[:, 1]], pos[tri[:, 2]]
    t0, t1, t2 = uv[tri[:, 0]], uv[tri[:, 1]], uv[tri[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    d1, d2 = t1 - t0, t2 - t0
    det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
    r = np.where(np.abs(det) > 1e-12, 1.0 / np.where(det == 0, 1, det), 0.0)[:, None]
    sdir = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r
    tdir = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r
    tan = np.zeros_like(pos)
    bit = np.zeros_like(pos)
    for k in range(3):
        np.add.at(tan, tri[:, k], sdir)
        np.add.at(bit, tri[:, k], tdir)
    tan = tan - nrm * np.sum(nrm * tan, axis=1, keepdims=True)
    length = np.linalg.norm(tan, axis=1, keepdims=True)
    fallback = np.cross(nrm, np.where(np.abs(nrm[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]]))
    tan = np.where(length > 1e-9, tan / np.maximum(length, 1e-9), fallback)
    w = np.where(np.sum(np.cross(nrm, tan) * bit, axis=1) < 0.0, -1.0, 1.0)
    return np.concatenate([tan, w[:, None]], axis=1).astype(np.float32)
