"""Model files: glTF/GLB/OBJ through trimesh into flat arrays and glTF PBR materials.

Bad input, and what happens to it (messages are one line and start with the path):

- missing, a folder, empty, an unknown extension, a file trimesh cannot parse (broken JSON, a
  garbage OBJ), no triangle mesh in it, non-finite positions: :class:`~uwmr.errors.InputError`.
- a glTF/GLB whose external buffer (``.bin``) is missing: an error naming the missing file.
- a texture image that is missing or cannot be decoded: handled, the material renders with its
  base colour factor; the file is listed in `Model.missing_textures` and one
  :class:`~uwmr.errors.InputWarning` is issued.
- a huge texture (8192x8192): downscaled to `max_texture` on load (a box filter after a cheap
  integer reduce in the image's own mode), so it costs a fraction of a second and no GPU memory.
"""

from __future__ import annotations

import logging
import warnings
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import InputError, InputWarning, first_line
from .gltf import load_gltf
from .mesh import Material, Model, Primitive, compute_tangents
from .textures import texture_array

MODEL_EXTENSIONS = {".gltf", ".glb", ".obj", ".ply", ".stl", ".off"}
_KIND = {".gltf": "glTF (JSON)", ".glb": "binary glTF (GLB)", ".obj": "Wavefront OBJ", ".ply": "PLY",
         ".stl": "STL", ".off": "OFF"}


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
                array = texture_array(img, self.max_size)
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


def load_model(path, max_texture: int = 1024, textures: bool = True) -> Model:
    """Load a model file: glTF/GLB through :func:`uwmr.model.gltf.load_gltf` (skins, animations and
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
