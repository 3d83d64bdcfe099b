"""GPU copies of loaded models: one vertex/index buffer and texture set per primitive."""

from __future__ import annotations

import numpy as np

from .gl_utils import rgba8_texture
from .model import Model


class GpuPrimitive:
    def __init__(self, ctx, prim):
        data = np.concatenate([prim.positions, prim.normals, prim.uvs, prim.tangents], axis=1)
        self.vbo = ctx.buffer(np.ascontiguousarray(data, dtype=np.float32).tobytes())
        self.ibo = ctx.buffer(np.ascontiguousarray(prim.indices, dtype=np.uint32).tobytes())
        self.material = prim.material
        m = prim.material
        # glTF images have their first row at v = 0 and trimesh flips v to OpenGL's convention,
        # so the rows are uploaded bottom-up.
        self.base_tex = rgba8_texture(ctx, m.base_color_texture, srgb=True, flip=True) \
            if m.base_color_texture is not None else None
        self.mr_tex = rgba8_texture(ctx, m.metallic_roughness_texture, srgb=False, flip=True) \
            if m.metallic_roughness_texture is not None else None
        self.normal_tex = rgba8_texture(ctx, m.normal_texture, srgb=False, flip=True) \
            if m.normal_texture is not None else None
        self._vaos = {}

    def vao(self, ctx, prog):
        """A vertex array of this primitive for ``prog`` (cached per program)."""
        key = prog.glo
        if key not in self._vaos:
            names = ["in_pos", "in_normal", "in_uv", "in_tangent"]
            fmt = " ".join(f if n in prog else f"{f[0]}x4" for n, f in
                           zip(names, ["3f", "3f", "2f", "4f"]))
            attrs = [n for n in names if n in prog]
            self._vaos[key] = ctx.vertex_array(prog, [(self.vbo, fmt, *attrs)], self.ibo)
        return self._vaos[key]

    def release(self):
        for v in self._vaos.values():
            v.release()
        for obj in (self.vbo, self.ibo, self.base_tex, self.mr_tex, self.normal_tex):
            if obj is not None:
                obj.release()


class GpuModel:
    """A model on the GPU plus what the swim shader needs to know of its body."""

    def __init__(self, ctx, model: Model):
        self.model = model
        self.primitives = [GpuPrimitive(ctx, p) for p in model.primitives]

    def release(self):
        for p in self.primitives:
            p.release()
