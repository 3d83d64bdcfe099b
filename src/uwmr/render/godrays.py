"""God rays (paper §3.2, Fig. 4; DESIGN item 9), rendered at ``godrays.scale`` of the output."""

from __future__ import annotations

from ..gl import shaders
from ..gl.utils import LINEAR, set_uniform
from .passes import bind_caustics, bind_view

#: Scattering coefficient of the water (1/m) at ``godrays.intensity = 1``: clear coastal water
#: scatters a few percent of the light per metre.
SCATTERING = 0.03


class GodrayPass:
    """Ray-marches the caustic map into a small RGBA16F buffer (rgb light, a marched length)."""

    def __init__(self, ctx, defines=None):
        self.ctx = ctx
        self.prog = shaders.program(ctx, "fullscreen.vert", "godrays.frag", defines)
        self.vao = ctx.vertex_array(self.prog, [])
        self.size = None

    def resize(self, width: int, height: int) -> None:
        if self.size == (width, height):
            return
        if self.size is not None:
            self.fbo.release()
            self.tex.release()
        self.size = (width, height)
        self.tex = self.ctx.texture((width, height), 4, dtype="f2")
        self.tex.filter = (LINEAR, LINEAR)
        self.tex.repeat_x = self.tex.repeat_y = False
        self.fbo = self.ctx.framebuffer([self.tex])

    def render(self, frame, depth_tex, output_size) -> object:
        """March for ``frame`` against the objects' ``depth_tex``; returns the buffer texture."""
        g = frame.scene.godrays
        w, h = output_size
        self.resize(max(1, round(w * g.scale)), max(1, round(h * g.scale)))
        ctx, p = self.ctx, self.prog
        ctx.disable(ctx.DEPTH_TEST | ctx.BLEND)
        depth_tex.use(0)
        set_uniform(p, "u_depth", 0)
        set_uniform(p, "u_distance_tex", 0)  # the equirect variant reads distances instead
        bind_caustics(p, frame, 1)
        bind_view(p, frame.camera)
        set_uniform(p, "u_sun_dir", frame.sun_dir)
        set_uniform(p, "u_sun_irradiance", frame.sun_irradiance)
        set_uniform(p, "u_distance", g.distance)
        set_uniform(p, "u_steps", g.steps)
        set_uniform(p, "u_g", g.phase_g)
        set_uniform(p, "u_scattering", SCATTERING * g.intensity)
        self.fbo.use()
        self.vao.render(vertices=3)
        return self.tex

    def release(self) -> None:
        for o in (self.vao, self.prog):
            o.release()
        if self.size is not None:
            self.fbo.release()
            self.tex.release()
