"""The posed world positions (and normals) of an object's vertices, read back from the GPU by
transform feedback.

``shaders/skin_readback.vert`` runs the same ``object_world_position`` and normal transform as the
object and shadow passes, so what it returns is what they draw: tests compare it with the numpy
reference (:func:`uwmr.model.pose.posed_primitives`).
"""

from __future__ import annotations

import moderngl
import numpy as np

from ..gl import shaders


class PosedReadback:
    def __init__(self, ctx):
        self.ctx = ctx
        self._programs = {}
        # Mesa skips every draw, transform feedback included, while the bound framebuffer is
        # incomplete (a standalone EGL context has no default one): a 1x1 target is bound first.
        self._fbo = ctx.simple_framebuffer((1, 1))

    def _program(self, skinned: bool):
        if skinned not in self._programs:
            self._programs[skinned] = shaders.program(self.ctx, "skin_readback.vert", None,
                                                      {"SKINNED": int(skinned)},
                                                      varyings=["out_position", "out_normal"])
        return self._programs[skinned]

    def read(self, draw) -> list:
        """Per primitive of ``draw`` (a :class:`~uwmr.render.pipeline.Draw`), its vertices' world
        positions as an (n, 3) float32 array."""
        return [p for p, _ in self._read(draw)]

    def read_normals(self, draw) -> list:
        """Per primitive of ``draw``, its vertices' unit world normals as an (n, 3) float32 array
        (skinned through the cofactor of the blended matrix, then the object's normal matrix)."""
        return [n for _, n in self._read(draw)]

    def _read(self, draw) -> list:
        prog = self._program(draw.skinned)
        self._fbo.use()
        draw.bind_object(prog)
        out = []
        for k, prim in enumerate(draw.gpu.primitives):
            n = len(prim.source.positions)
            buf = self.ctx.buffer(reserve=n * 24)  # position and normal, interleaved
            try:
                draw.vao(self.ctx, prog, k, indexed=False).transform(buf, moderngl.POINTS, vertices=n)
                both = np.frombuffer(buf.read(), np.float32).reshape(n, 6)
                out.append((both[:, :3].copy(), both[:, 3:].copy()))
            finally:
                buf.release()
        if self.ctx.screen is not None:
            self.ctx.screen.use()  # the default framebuffer again (the window's, when picking)
        return out

    def release(self) -> None:
        for p in self._programs.values():
            p.release()
        self._programs.clear()
        self._fbo.release()
