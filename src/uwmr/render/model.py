"""Model loading: glTF/GLB/OBJ through trimesh into flat arrays and glTF PBR materials.

Bad input, and what happens to it (messages are one line and start with the path):

- missing, a folder, empty, an unknown extension, a file trimesh cannot parse (broken JSON, a
  garbage OBJ), no triangle mesh in it, non-finite positions: :class:`~uwmr.errors.InputError`.
- a glTF/GLB whose external buffer (``.bin``) is missing: an error naming the missing file.
- a texture image that is missing or cannot be decoded: handled, the material renders with its
  base colour factor; the file is listed in `Model.missing_textures` and one
  :class:`~uwmr.video.reader.InputWarning` is issued.
- a huge texture (8192x8192): downscaled to `max_texture` on load (a box filter after a cheap
  integer reduce in the image's own mode), so it costs a fraction of a second and no GPU memory.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import InputError, first_line
from ..video.reader import InputWarning

MODEL_EXTENSIONS = {".gltf", ".glb", ".obj", ".ply", ".stl", ".off"}
_KIND = {".gltf": "glTF (JSON)", ".glb": "binary glTF (GLB)", ".obj": "Wavefront OBJ", ".ply": "PLY",
         ".stl": "STL", ".off": "OFF"}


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
    matrix palette (:mod:`uwmr.gltf.rig`): slot ``offset + joints[:, i]`` with weight ``weights[:, i]``.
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
    #: Skins, node animation and morph targets (:class:`uwmr.gltf.rig.Rig`); None for a static model.
    rig: object = None
    _clip_bounds: dict = field(default_factory=dict, repr=False)

    def clip_bounds(self, clip: int | None) -> np.ndarray:
        """(2, 3) box holding the model all through ``clip`` (sampled) and in its rest pose:
        ``bounds`` for a static model or no clip. For fits that must not change as it plays."""
        if self.rig is None or clip is None:
            return self.bounds
        if clip not in self._clip_bounds:
            from ..gltf.loader import clip_bounds
            self._clip_bounds[clip] = clip_bounds(self, clip)
        return self._clip_bounds[clip]

    @property
    def triangle_count(self) -> int:
        return sum(len(p.indices) // 3 for p in self.primitives)

    @property
    def clip_names(self) -> list:
        return self.rig.clip_names if self.rig is not None else []


def _texture(img, max_size: int) -> np.ndarray | None:
    """A PIL texture as RGBA uint8, downscaled so its longer side is at most ``max_size``."""
    if img is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        img.load()
    scale = max(img.size) / max_size
    if scale <= 1:
        return np.asarray(img.convert("RGBA"), dtype=np.uint8)
    size = (max(1, round(img.width / scale)), max(1, round(img.height / scale)))
    if img.mode not in ("RGB", "RGBA", "L", "LA"):
        img = img.convert("RGBA")  # palette, 16-bit, CMYK: into a mode that reduce() takes
    # A box average by the integer part of the scale first, in the image's own mode (for an 8K
    # texture 15x cheaper than converting it whole), then a box resize to the exact size.
    f = (max(1, min(int(scale), img.width)), max(1, min(int(scale), img.height)))
    colour = img if img.mode in ("RGB", "L") else Image.merge(
        "RGB" if img.mode == "RGBA" else "L", img.split()[:-1])  # colour averaged without alpha weights
    rgb = colour.reduce(f).convert("RGB").resize(size, Image.Resampling.BOX)
    out = rgb.convert("RGBA")
    if img.mode in ("RGBA", "LA"):
        # Alpha keeps the block maximum, so UV islands of an alpha-MASK texture keep alpha 1 at
        # their borders (a cutoff of 1.0, as in the demo fish, would eat averaged edges).
        a = np.asarray(img.getchannel("A"))
        h, w = a.shape[0] // f[1] * f[1], a.shape[1] // f[0] * f[0]
        a = a[:h, :w].reshape(h // f[1], f[1], w // f[0], f[0]).max(axis=(1, 3))
        out.putalpha(Image.fromarray(np.ascontiguousarray(a)).resize(size, Image.Resampling.NEAREST))
    return np.asarray(out, dtype=np.uint8)


class _Textures:
    """Texture arrays for one model load: each image decoded and downscaled once however many
    materials share it; an image that cannot be decoded becomes None and is noted in `missing`."""

    def __init__(self, max_size: int, missing: list):
        self.max_size, self.missing, self._done = max_size, missing, {}

    def __call__(self, img):
        if img is None:
            return None
        key = id(img)
        if key not in self._done:
            try:
                array = _texture(img, self.max_size)
            except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
                name = Path(img.filename).name if getattr(img, "filename", None) else \
                    (f"a {img.format} image" if getattr(img, "format", None) else "an image")
                self.missing.append(f"{name} ({first_line(exc)})")
                array = None
            self._done[key] = (img, array)  # the image is kept so that its id is not reused
        return self._done[key][1]


def _material(visual, texture) -> Material:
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
        out.base_color_texture = texture(mat.baseColorTexture)
        out.metallic_roughness_texture = texture(mat.metallicRoughnessTexture)
        out.normal_texture = texture(mat.normalTexture)
        out.alpha_mode = (mat.alphaMode or "OPAQUE").upper()
        out.alpha_cutoff = 0.5 if mat.alphaCutoff is None else float(mat.alphaCutoff)
        out.double_sided = bool(mat.doubleSided)
    elif hasattr(mat, "image"):  # SimpleMaterial (OBJ)
        out.base_color_texture = texture(mat.image)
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


def load_model(path, max_texture: int = 1024, textures: bool = True) -> Model:
    """Load a model file: glTF/GLB through :func:`uwmr.gltf.loader.load_gltf` (skins, animations and
    morph targets kept), OBJ/PLY/STL/OFF through trimesh (the scene graph's transforms applied).
    ``textures=False`` leaves the images out (for a caller that needs the shape only).

    A texture image that is missing or cannot be decoded is left out (its material's base colour
    factor stands in), listed in `Model.missing_textures`, and reported by one `InputWarning`.

    Raises
    ------
    InputError
        When the file is missing, is a folder, is empty, has an unknown extension, refers to a
        missing buffer file, fails to load, or holds no triangle mesh.
    """
    import trimesh

    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a model file ({', '.join(sorted(MODEL_EXTENSIONS))})")
    if not path.is_file():
        raise InputError(f"{path}: no such model file")
    suffix = path.suffix.lower()
    if suffix not in MODEL_EXTENSIONS:
        raise InputError(f"{path}: unknown model type {path.suffix!r}, expected one of "
                         f"{', '.join(sorted(MODEL_EXTENSIONS))}")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: file is empty (0 bytes), expected a {_KIND[suffix]} model")
    missing: list = []
    if suffix in (".gltf", ".glb"):
        from ..gltf.loader import load_gltf

        model = load_gltf(path, max_texture, textures)
        _warn_missing(path, model.missing_textures)
        return model
    logging.getLogger("trimesh").setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            scene = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds for broken files
        # Binary junk in a text format sends trimesh looking for an optional encoding detector.
        reason = "not text" if isinstance(exc, (ImportError, UnicodeDecodeError)) else first_line(exc)
        raise InputError(f"{path}: cannot load the model ({reason}); expected a valid "
                         f"{_KIND[suffix]} file") from None

    prims = []
    texture = _Textures(max_texture, missing)
    try:
        for node in scene.graph.nodes_geometry:
            transform, geom_name = scene.graph[node]
            geom = scene.geometry[geom_name]
            if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
                continue
            prims.append(_primitive(geom, transform, texture))
    except (IndexError, KeyError, ValueError, TypeError) as exc:  # faces that index past the vertices
        raise InputError(f"{path}: the model's meshes are inconsistent ({first_line(exc)}); expected a "
                         f"valid {_KIND[suffix]} file") from None
    if not prims:
        raise InputError(f"{path}: the model has no triangle meshes (expected at least one mesh with faces)")
    allpos = np.concatenate([p.positions for p in prims])
    if not np.all(np.isfinite(allpos)):
        raise InputError(f"{path}: the model has non-finite vertex positions")
    missing = list(dict.fromkeys(missing))  # once each, in order
    _warn_missing(path, missing)
    return Model(path, prims, np.stack([allpos.min(0), allpos.max(0)]), missing)


def _warn_missing(path: Path, missing: list) -> None:
    if missing:
        warnings.warn(InputWarning(f"{path}: {len(missing)} texture image(s) missing or unreadable, "
                                   f"rendered with the base colour: {', '.join(missing)}", path, len(missing),
                                   "missing_textures"),
                      stacklevel=3)


def _primitive(geom, transform, texture) -> Primitive:
    import trimesh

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
    return Primitive(pos, nrm, uv, compute_tangents(pos, nrm, uv, idx), idx,
                     _material(geom.visual, texture))
