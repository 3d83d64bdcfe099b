"""Debug views of the toolkit window: the water surface, the caustic map, the IBL and fog textures,
the frame with the detected sun marked, the levelled frame with the world's horizon drawn (set
video.orientation until the footage's horizon lies on it) and the lit/shadow pairs the sun's energy is measured from
(:mod:`uwmr.analysis.shadows`), as small 8-bit textures the panel shows."""

from __future__ import annotations

import numpy as np

from ..analysis.equirect import direction_to_uv
from ..gl import shaders
from ..gl.utils import LINEAR, set_uniform

VIEWS = {  # name: (size, mode)
    "water normal": ((128, 128), 0),
    "water height": ((128, 128), 1),
    "caustic map": ((128, 128), 2),
    "IBL radiance": ((128, 64), 4),
    "fog texture": ((128, 64), 3),
    "frame and sun": ((256, 128), 5),
    "level (horizon)": ((256, 128), 6),  # the levelled frame, the world's horizon drawn
    "shadow pairs": ((256, 128), None),  # drawn on the CPU (draw_pairs)
}


def draw_pairs(linear_rgb: np.ndarray, estimate) -> np.ndarray:
    """The frame (sRGB, ``(h, w, 4)`` ``uint8``) with each lit/shadow pair of ``estimate``
    (:class:`uwmr.analysis.shadows.ShadowEstimate`) marked: the lit pixel green, the shadowed
    one red (pixel positions at the frame's own size)."""
    from ..analysis.color import linear_to_srgb

    a = np.clip(np.asarray(linear_rgb, np.float32)[..., :3], 0.0, 1.0)
    img = np.full(a.shape[:2] + (4,), 255, np.uint8)
    img[..., :3] = (linear_to_srgb(a) * 255.0 + 0.5).astype(np.uint8)
    px = np.asarray(estimate.pixels, int).reshape(-1, 2, 2)
    img[px[:, 0, 1], px[:, 0, 0], :3] = (0, 255, 0)
    img[px[:, 1, 1], px[:, 1, 0], :3] = (255, 0, 0)
    return img


class DebugViews:
    """Renders :data:`VIEWS` from a :class:`uwmr.render.pipeline.Renderer` after its frame."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.prog = shaders.program(ctx, "fullscreen.vert", "debug_view.frag")
        self.vao = ctx.vertex_array(self.prog, [])
        self.textures, self.fbos = {}, {}
        for name, (size, _) in VIEWS.items():
            self.textures[name] = ctx.texture(size, 4)
            self.fbos[name] = ctx.framebuffer([self.textures[name]])
        self.ibl = ctx.texture((64, 32), 3, dtype="f4")
        self.fog = ctx.texture((16, 8), 3, dtype="f4")
        for t in (self.ibl, self.fog):
            t.filter = (LINEAR, LINEAR)

    def update(self, renderer) -> None:
        frame = renderer.last_frame
        self.ibl.write(np.ascontiguousarray(frame.lighting.radiance, np.float32).tobytes())
        self.fog.write(np.ascontiguousarray(renderer.fog, np.float32).tobytes())
        sun = frame.sun
        sun_uv = direction_to_uv(np.asarray(sun.direction)) if sun is not None and sun.found else (-1.0, -1.0)
        sources = {"water normal": renderer.water.tex, "water height": renderer.water.tex,
                   "caustic map": renderer.caustics.tex, "IBL radiance": self.ibl,
                   "fog texture": self.fog, "frame and sun": renderer.video_tex,
                   "level (horizon)": renderer.video_tex}
        if sun is not None and sun.found and frame.lighting.specular is not None:
            from ..analysis.shadows import sun_from_shadows

            # The ground of the analysis frame is as filmed (the expansion touches the sky only).
            spec = frame.lighting.specular
            est = sun_from_shadows(np.clip(spec, 0.0, 1.0), sun.direction, sun.color, frame.lighting.sh9)
            pairs = draw_pairs(spec, est)
        else:
            pairs = np.zeros((128, 256, 4), np.uint8)
        tex = self.textures["shadow pairs"]
        if pairs.shape[:2] != (tex.height, tex.width):
            from ..analysis.equirect import downsample_area
            pairs = downsample_area(pairs, tex.width, tex.height).astype(np.uint8)
        tex.write(np.ascontiguousarray(pairs).tobytes())
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        for name, (_, mode) in VIEWS.items():
            if mode is None:
                continue
            sources[name].use(0)
            set_uniform(self.prog, "u_src", 0)
            set_uniform(self.prog, "u_mode", mode)
            set_uniform(self.prog, "u_scale", 0.1)
            set_uniform(self.prog, "u_sun_uv", tuple(float(v) for v in sun_uv))
            self.fbos[name].use()
            self.vao.render(vertices=3)

    def release(self) -> None:
        for o in list(self.fbos.values()) + list(self.textures.values()) + [self.ibl, self.fog, self.vao,
                                                                            self.prog]:
            o.release()
