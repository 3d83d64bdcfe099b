"""GPU copies of loaded models: one vertex/index buffer and texture set per primitive, and per
object the pose of a rigged model (its matrix palette as a joint texture, morphed vertices)."""

from __future__ import annotations

import numpy as np

from ..gltf.rig import morph
from .gl_utils import NEAREST, rgba8_texture
from .units import Unit

#: Texture unit of the joint texture in every pass that draws objects.
JOINT_UNIT = int(Unit.JOINTS)
_NAMES = ["in_pos", "in_normal", "in_uv", "in_tangent"]
_FORMATS = ["3f", "3f", "2f", "4f"]


def _interleave(prim, positions=None, normals=None, tangents=None) -> bytes:
    data = np.concatenate([prim.positions if positions is None else positions,
                           prim.normals if normals is None else normals, prim.uvs,
                           prim.tangents if tangents is None else tangents], axis=1)
    return np.ascontiguousarray(data, dtype=np.float32).tobytes()


class GpuPrimitive:
    def __init__(self, ctx, prim):
        self.vbo = ctx.buffer(_interleave(prim))
        self.ibo = ctx.buffer(np.ascontiguousarray(prim.indices, dtype=np.uint32).tobytes())
        self.skin_vbo = None if prim.joints is None else ctx.buffer(np.ascontiguousarray(
            np.concatenate([prim.joints, prim.weights], axis=1), dtype=np.float32).tobytes())
        self.color_vbo = None if prim.colors is None else ctx.buffer(
            np.ascontiguousarray(prim.colors, dtype=np.float32).tobytes())
        self.source = prim
        self.material = prim.material
        self.offset = prim.offset
        m = prim.material
        # glTF images have their first row at v = 0 and the loaders flip v to OpenGL's convention,
        # so the rows are uploaded bottom-up.
        self.base_tex = rgba8_texture(ctx, m.base_color_texture, srgb=True, flip=True) \
            if m.base_color_texture is not None else None
        self.mr_tex = rgba8_texture(ctx, m.metallic_roughness_texture, srgb=False, flip=True) \
            if m.metallic_roughness_texture is not None else None
        self.normal_tex = rgba8_texture(ctx, m.normal_texture, srgb=False, flip=True) \
            if m.normal_texture is not None else None
        self.emissive_tex = rgba8_texture(ctx, m.emissive_texture, srgb=True, flip=True) \
            if m.emissive_texture is not None else None
        self._vaos = {}

    @property
    def skinned(self) -> bool:
        return self.skin_vbo is not None

    def vao(self, ctx, prog, vertices=None, indexed: bool = True):
        """A vertex array of this primitive for ``prog`` (cached per program and vertex buffer);
        ``vertices`` replaces the static buffer (an object's morphed copy); ``indexed=False`` draws
        each vertex once (transform feedback)."""
        vbo = vertices or self.vbo
        key = (prog.glo, vbo.glo, indexed)
        if key not in self._vaos:
            fmt = " ".join(f if n in prog else f"{f[0]}x4" for n, f in zip(_NAMES, _FORMATS))
            content = [(vbo, fmt, *[n for n in _NAMES if n in prog])]
            if self.skin_vbo is not None and "in_joints" in prog:
                content.append((self.skin_vbo, "4f 4f", "in_joints", "in_weights"))
            if self.color_vbo is not None and "in_color" in prog:
                content.append((self.color_vbo, "4f", "in_color"))
            self._vaos[key] = ctx.vertex_array(prog, content, self.ibo if indexed else None)
        return self._vaos[key]

    def forget(self, vbo) -> None:
        """Release the vertex arrays made over ``vbo`` (an object's morphed copy going away)."""
        for key in [k for k in self._vaos if k[1] == vbo.glo]:
            self._vaos.pop(key).release()

    def release(self):
        for v in self._vaos.values():
            v.release()
        for obj in (self.vbo, self.ibo, self.skin_vbo, self.color_vbo, self.base_tex, self.mr_tex,
                    self.normal_tex, self.emissive_tex):
            if obj is not None:
                obj.release()


class GpuModel:
    """A model on the GPU plus what the swim shader needs to know of its body."""

    def __init__(self, ctx, model):
        self.model = model
        self.primitives = [GpuPrimitive(ctx, p) for p in model.primitives]

    @property
    def rigged(self) -> bool:
        return self.model.rig is not None

    def release(self):
        for p in self.primitives:
            p.release()


class GpuPose:
    """One object's pose of a rigged model: its palette in a joint texture (RGBA32F, one row per
    matrix holding its top three rows as three texels: the bottom row of an affine matrix is
    0 0 0 1) and, for primitives with morph targets, a morphed copy of
    their vertices (blended on the CPU: the meshes that carry targets are small)."""

    def __init__(self, ctx, gpu_model: GpuModel):
        self.ctx = ctx
        self.gpu = gpu_model
        rig = gpu_model.model.rig
        self.joints = ctx.texture((3, max(rig.slot_count, 1)), 4, dtype="f4")
        self.joints.filter = (NEAREST, NEAREST)
        self.morphed = {k: ctx.buffer(reserve=g.vbo.size)
                        for k, g in enumerate(gpu_model.primitives) if g.source.targets}
        self._weights = {}

    def update(self, palette: np.ndarray, weights: dict) -> None:
        """Upload the palette (slots, 4, 4) and re-blend the morph targets whose weights changed."""
        data = np.ascontiguousarray(np.asarray(palette, np.float32)[:, :3, :])
        self.joints.write(data.tobytes())
        for k, buf in self.morphed.items():
            prim = self.gpu.primitives[k].source
            w = weights.get(prim.node)
            key = None if w is None else tuple(np.round(np.asarray(w, float), 9))
            if k in self._weights and self._weights[k] == key:
                continue
            self._weights[k] = key
            pos, nrm, tan = morphed_vertices(prim, w)
            buf.write(_interleave(prim, pos, nrm, tan))

    def vertices(self, k: int):
        """The buffer primitive ``k`` draws from for this object (None: the model's own)."""
        return self.morphed.get(k)

    def release(self) -> None:
        for k, buf in self.morphed.items():
            self.gpu.primitives[k].forget(buf)
            buf.release()
        self.joints.release()


def morphed_vertices(prim, weights):
    """(positions, normals, tangents) float32 of ``prim`` with its morph targets at ``weights``."""
    targets = prim.targets
    pos = morph(prim.positions, [t[0] for t in targets], weights)
    nrm = morph(prim.normals, [t[1] for t in targets], weights)
    nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-12)
    tan = prim.tangents.astype(np.float64).copy()
    tan[:, :3] = morph(prim.tangents[:, :3], [t[2] for t in targets], weights)
    return pos.astype(np.float32), nrm.astype(np.float32), tan.astype(np.float32)
