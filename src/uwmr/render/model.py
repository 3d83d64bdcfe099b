"""Model loading: glTF/GLB/OBJ through trimesh into flat arrays and glTF PBR materials."""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import InputError

MODEL_EXTENSIONS = {".gltf", ".glb", ".obj", ".ply", ".stl", ".off"}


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


@dataclass
class Primitive:
    """One draw: interleaved-ready vertex arrays in model space and its material."""

    positions: np.ndarray   # (n, 3) float32
    normals: np.ndarray     # (n, 3) float32
    uvs: np.ndarray         # (n, 2) float32
    tangents: np.ndarray    # (n, 4) float32, w = handedness
    indices: np.ndarray     # (m*3,) uint32
    material: Material = field(default_factory=Material)


@dataclass
class Model:
    path: Path
    primitives: list
    bounds: np.ndarray      # (2, 3) model-space box over all primitives

    @property
    def triangle_count(self) -> int:
        return sum(len(p.indices) // 3 for p in self.primitives)


def _texture(img, max_size: int) -> np.ndarray | None:
    """A PIL texture as RGBA uint8, downscaled so its longer side is at most ``max_size``."""
    if img is None:
        return None
    img = img.convert("RGBA")
    scale = max(img.size) / max_size
    if scale > 1:
        size = (max(1, round(img.width / scale)), max(1, round(img.height / scale)))
        rgb = img.convert("RGB").resize(size, Image.Resampling.BOX)
        # Alpha keeps the block maximum, so UV islands of an alpha-MASK texture keep alpha 1 at
        # their borders (a cutoff of 1.0, as in the demo fish, would eat averaged edges).
        alpha = img.getchannel("A").reduce(max(1, int(scale))).resize(size, Image.Resampling.NEAREST)
        img = rgb.convert("RGBA")
        img.putalpha(alpha)
    return np.asarray(img, dtype=np.uint8)


def _material(visual, max_texture: int) -> Material:
    mat = getattr(visual, "material", None)
    out = Material()
    if mat is None:
        return out
    if hasattr(mat, "baseColorFactor"):  # trimesh PBRMaterial
        if mat.baseColorFactor is not None:
            out.base_color = tuple(np.asarray(mat.baseColorFactor, dtype=np.float64).ravel()[:4] / 255.0) \
                if np.asarray(mat.baseColorFactor).dtype == np.uint8 else tuple(mat.baseColorFactor)
        out.metallic = 1.0 if mat.metallicFactor is None else float(mat.metallicFactor)
        out.roughness = 1.0 if mat.roughnessFactor is None else float(mat.roughnessFactor)
        out.base_color_texture = _texture(mat.baseColorTexture, max_texture)
        out.metallic_roughness_texture = _texture(mat.metallicRoughnessTexture, max_texture)
        out.normal_texture = _texture(mat.normalTexture, max_texture)
        out.alpha_mode = (mat.alphaMode or "OPAQUE").upper()
        out.alpha_cutoff = 0.5 if mat.alphaCutoff is None else float(mat.alphaCutoff)
        out.double_sided = bool(mat.doubleSided)
    elif hasattr(mat, "image"):  # SimpleMaterial (OBJ)
        out.base_color_texture = _texture(mat.image, max_texture)
        if getattr(mat, "diffuse", None) is not None:
            out.base_color = tuple(np.asarray(mat.diffuse, dtype=np.float64)[:4] / 255.0)
    if len(out.base_color) == 3:
        out.base_color = tuple(out.base_color) + (1.0,)
    return out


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


def load_model(path, max_texture: int = 1024) -> Model:
    """Load a model file into primitives in model space (the scene graph's transforms applied).

    Raises
    ------
    InputError
        When the file is missing, is a folder, has an unknown extension, or fails to load.
    """
    import trimesh

    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a model file ({', '.join(sorted(MODEL_EXTENSIONS))})")
    if not path.is_file():
        raise InputError(f"{path}: no such model file")
    if path.suffix.lower() not in MODEL_EXTENSIONS:
        raise InputError(f"{path}: unknown model type {path.suffix!r}, expected one of "
                         f"{', '.join(sorted(MODEL_EXTENSIONS))}")
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds for broken files
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise InputError(f"{path}: cannot load the model ({reason[:200]})") from None

    prims = []
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        pos = trimesh.transform_points(geom.vertices, transform).astype(np.float32)
        nrm_m = np.linalg.inv(transform[:3, :3]).T
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nrm = (np.asarray(geom.vertex_normals, dtype=np.float64) @ nrm_m.T)
        nrm = (nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)).astype(np.float32)
        uv = getattr(geom.visual, "uv", None)
        uv = np.zeros((len(pos), 2), np.float32) if uv is None or len(uv) != len(pos) else \
            np.asarray(uv, dtype=np.float32)
        idx = np.asarray(geom.faces, dtype=np.uint32).ravel()
        if np.linalg.det(transform[:3, :3]) < 0:  # a mirroring node flips the winding
            idx = idx.reshape(-1, 3)[:, ::-1].ravel().copy()
        prims.append(Primitive(pos, nrm, uv, compute_tangents(pos, nrm, uv, idx), idx,
                               _material(geom.visual, max_texture)))
    if not prims:
        raise InputError(f"{path}: the model has no triangle meshes")
    allpos = np.concatenate([p.positions for p in prims])
    if not np.all(np.isfinite(allpos)):
        raise InputError(f"{path}: the model has non-finite vertex positions")
    return Model(path, prims, np.stack([allpos.min(0), allpos.max(0)]))
