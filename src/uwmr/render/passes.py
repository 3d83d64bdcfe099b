"""The render passes. Each owns its GL objects: ``setup`` in the constructor, ``resize``,
``render(frame)`` and ``release`` (DESIGN "Style we follow")."""

from __future__ import annotations

import math

import numpy as np

from ..scene import STEREO_CODES
from . import shaders
from .camera import look_at
from .gl_utils import LINEAR, set_uniform


def bind_lighting(prog, frame) -> None:
    """Uniforms of ``lib/lighting.glsl`` from the frame's lighting."""
    set_uniform(prog, "u_sh", frame.sh9)
    set_uniform(prog, "u_sun_dir", frame.sun_dir)
    set_uniform(prog, "u_sun_irradiance", frame.sun_irradiance)
    set_uniform(prog, "u_ambient", frame.ambient)
    set_uniform(prog, "u_light_vp", frame.light_vp)
    set_uniform(prog, "u_shadows", int(frame.shadows))


def sh_irradiance_up(sh9) -> np.ndarray:
    """``sh_irradiance((0, 1, 0))`` of lib/lighting.glsl: basis [1, y, z, x, xy, yz, 3z²-1, xz, x²-y²]."""
    sh = np.asarray(sh9, float).reshape(9, 3)
    return sh[0] + sh[1] - sh[6] - sh[8]


def bind_view(prog, camera) -> None:
    """Uniforms of ``lib/depth.glsl`` for ``camera``."""
    set_uniform(prog, "u_cam_right", camera.right)
    set_uniform(prog, "u_cam_up", camera.up)
    set_uniform(prog, "u_cam_fwd", camera.forward)
    set_uniform(prog, "u_tan_half", camera.tan_half())
    set_uniform(prog, "u_near_far", (camera.near, camera.far))


def bind_caustics(prog, frame, unit: int) -> None:
    """Uniforms of ``lib/caustics.glsl`` from the frame (its caustic map on texture ``unit``)."""
    frame.caustic_tex.use(unit)
    set_uniform(prog, "u_caustics", unit)
    set_uniform(prog, "u_caustic_light", frame.caustic_light)
    set_uniform(prog, "u_water_depth", frame.scene.water.depth)
    set_uniform(prog, "u_tile_size", frame.scene.water.tile_size)


def bind_fog(prog, frame, unit: int) -> None:
    """Fog uniforms of the object and background shaders (fog texture on ``unit``)."""
    set_uniform(prog, "u_fog_on", int(frame.effects.fog))
    fog = frame.scene.fog
    set_uniform(prog, "u_fog_range", (fog.start, fog.end))
    if frame.effects.fog:
        frame.fog_tex.use(unit)
        set_uniform(prog, "u_fog", unit)


class AnalysisPass:
    """Downsamples the video texture to a small linear equirect image for the CPU analysis."""

    def __init__(self, ctx, width=256, height=128):
        self.ctx = ctx
        self.prog = shaders.program(ctx, "fullscreen.vert", "downsample.frag")
        self.vao = ctx.vertex_array(self.prog, [])
        self.tex = ctx.texture((width, height), 4, dtype="f4")
        self.fbo = ctx.framebuffer([self.tex])
        self.size = (width, height)

    def render(self, video_tex, region=(0.0, 0.0, 1.0, 1.0), mipmapped: bool = True,
               texel_taps: bool = False) -> np.ndarray:
        """The frame (the ``region`` of it holding one eye) as an (h, w, 3) float32 linear image.

        With ``mipmapped`` the average comes from the mip level whose 2x2 texels cover an output
        pixel; without, from a grid of bilinear taps at level 0 (no mip chain needed)."""
        w = video_tex.width * region[2]
        lod = max(0.0, math.log2(w / self.size[0]) - 1.0)  # 2x2 taps at this level cover the footprint
        taps = 0 if mipmapped else int(min(8, max(1, math.ceil(w / self.size[0] / 2.0))))
        if texel_taps:  # one tap per texel centre: each texel weighs its own solid angle (HDR)
            taps = int(min(16, max(1, math.ceil(w / self.size[0]))))
        set_uniform(self.prog, "u_taps", taps)
        set_uniform(self.prog, "u_footprint", (region[2] / self.size[0], region[3] / self.size[1]))
        self.fbo.use()
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        video_tex.use(0)
        set_uniform(self.prog, "u_video", 0)
        set_uniform(self.prog, "u_lod", lod)
        set_uniform(self.prog, "u_src_region", region)
        self.vao.render(vertices=3)
        data = np.frombuffer(self.fbo.read(components=4, dtype="f4"), np.float32)
        return data.reshape(self.size[1], self.size[0], 4)[..., :3].copy()

    def release(self):
        for o in (self.vao, self.prog, self.fbo, self.tex):
            o.release()


class ShadowPass:
    """Depth of the objects seen from the sun, orthographic, fitted to the objects and their shadow."""

    def __init__(self, ctx, size: int):
        self.ctx = ctx
        self.variants = shaders.Variants(ctx, "shadow.vert", "shadow.frag")
        self.resize(size)

    def resize(self, size: int):
        if getattr(self, "depth", None) is not None:
            self.fbo.release()
            self.depth.release()
        self.size = size
        self.depth = self.ctx.depth_texture((size, size))
        self.depth.compare_func = "<="
        self.depth.filter = (LINEAR, LINEAR)
        self.fbo = self.ctx.framebuffer(depth_attachment=self.depth)

    @staticmethod
    def light_matrix(sun_dir, center, radius) -> np.ndarray:
        """World -> light clip space: an orthographic box of ``radius`` around ``center``."""
        d = np.asarray(sun_dir, float)
        eye = np.asarray(center, float) + d * radius * 2.0
        view = look_at(eye, center, [0, 1, 0] if abs(d[1]) < 0.99 else [0, 0, 1])
        r, near, far = radius, radius * 0.5, radius * 3.5
        proj = np.diag([1 / r, 1 / r, -2 / (far - near), 1.0])
        proj[2, 3] = -(far + near) / (far - near)
        return proj @ view

    def render(self, frame, draws) -> None:
        self.fbo.use()
        self.fbo.clear(depth=1.0)
        if not frame.shadows or not draws:
            return
        ctx = self.ctx
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.CULL_FACE | ctx.BLEND)
        for draw in draws:
            prog = self.variants.get(SKINNED=draw.skinned)
            set_uniform(prog, "u_light_vp", frame.light_vp)
            draw.bind_object(prog)
            for k, prim in enumerate(draw.gpu.primitives):
                m = prim.material
                mask = m.alpha_mode == "MASK" and prim.base_tex is not None
                set_uniform(prog, "u_alpha_mask", int(mask))
                set_uniform(prog, "u_alpha_cutoff", m.alpha_cutoff)
                set_uniform(prog, "u_base_alpha", m.base_color[3])
                if mask:
                    prim.base_tex.use(0)
                    set_uniform(prog, "u_base_tex", 0)
                draw.vao(ctx, prog, k).render()

    def release(self):
        self.fbo.release()
        self.depth.release()
        self.variants.release()


class BackgroundPass:
    """The perspective view into the video frame, with the objects' shadows on the ground plane
    (``defines={"EQUIRECT": 1}``: the equirect composite, see :mod:`uwmr.render.equirect`)."""

    def __init__(self, ctx, defines=None):
        self.ctx = ctx
        self.variants = shaders.Variants(ctx, "fullscreen.vert", "background.frag", defines)

    def program(self, frame):
        """The variant for this frame's shadows, fog and video mip chain."""
        return self.variants.get(SHADOWS_ON=frame.shadows, FOG_ON=frame.effects.fog,
                                 MIPMAPPED=frame.video_mipmapped, SOFT_SHADOWS=frame.soft_shadows)

    def bind(self, p, frame, shadow_depth) -> None:
        frame.video_tex.use(0)
        shadow_depth.use(1)
        set_uniform(p, "u_video", 0)
        set_uniform(p, "u_shadow_map", 1)
        bind_view(p, frame.camera)
        bind_fog(p, frame, 2)
        set_uniform(p, "u_ground_height", frame.scene.lighting.ground_height)
        set_uniform(p, "u_shadow_strength", frame.scene.lighting.shadow_strength)
        set_uniform(p, "u_ground_ambient",
                    np.maximum(sh_irradiance_up(frame.sh9) * frame.ambient, 1e-6))
        bind_lighting(p, frame)

    def render(self, frame, shadow_depth) -> None:
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        p = self.program(frame)
        self.bind(p, frame, shadow_depth)
        self.variants.fullscreen(p).render(vertices=3)

    def release(self):
        self.variants.release()


class ObjectPass:
    """The virtual objects, PBR-lit by the frame's IBL and sun (or the naive constant ambient)."""

    #: Texture unit of a material's emissive texture (1-7 hold the frame's and the material's others).
    EMISSIVE_UNIT = 9

    def __init__(self, ctx):
        self.ctx = ctx
        self.variants = shaders.Variants(ctx, "object.vert", "object.frag")

    def _program(self, frame, bound: set, **flags):
        """The variant for this frame and ``flags`` (per draw and primitive), with the frame's
        uniforms set the first time it is used in this pass."""
        naive = frame.scene.lighting.mode == "naive"
        p = self.variants.get(NAIVE=naive, CAUSTICS_ON=frame.effects.caustics and not naive,
                              FOG_ON=frame.effects.fog and not naive, SHADOWS_ON=frame.shadows,
                              SOFT_SHADOWS=frame.soft_shadows, **flags)
        if p.glo not in bound:
            bound.add(p.glo)
            set_uniform(p, "u_shadow_map", 1)
            set_uniform(p, "u_specular", 2)
            set_uniform(p, "u_specular_lods", frame.specular_lods)
            set_uniform(p, "u_view_proj", frame.camera.view_proj())
            set_uniform(p, "u_cam_pos", frame.camera.position)
            set_uniform(p, "u_naive_ambient", frame.scene.lighting.naive_ambient)
            bind_lighting(p, frame)
            bind_fog(p, frame, 6)
            if frame.effects.caustics:
                bind_caustics(p, frame, 7)
                set_uniform(p, "u_caustic_intensity", frame.scene.caustics.intensity)
        return p

    def render(self, frame, draws, shadow_depth, specular_tex) -> None:
        ctx = self.ctx
        ctx.enable(ctx.DEPTH_TEST)
        ctx.disable(ctx.BLEND)
        shadow_depth.use(1)
        specular_tex.use(2)
        bound: set = set()
        for draw in draws:
            placed = set()  # the programs this draw's placement is bound on
            for k, prim in enumerate(draw.gpu.primitives):
                m = prim.material
                p = self._program(frame, bound, SKINNED=draw.skinned,
                                  VERTEX_COLORS=prim.color_vbo is not None,
                                  EMISSIVE_TEX=prim.emissive_tex is not None)
                if p.glo not in placed:
                    placed.add(p.glo)
                    draw.bind_object(p)
                set_uniform(p, "u_base_color", m.base_color)
                set_uniform(p, "u_metallic", m.metallic)
                set_uniform(p, "u_roughness", m.roughness)
                set_uniform(p, "u_emissive", m.emissive)
                set_uniform(p, "u_alpha_mask", int(m.alpha_mode == "MASK"))
                set_uniform(p, "u_alpha_cutoff", m.alpha_cutoff)
                for unit, name, tex in ((3, "base", prim.base_tex), (4, "mr", prim.mr_tex),
                                        (5, "normal", prim.normal_tex)):
                    set_uniform(p, f"u_has_{name}_tex", int(tex is not None))
                    if tex is not None:
                        tex.use(unit)
                        set_uniform(p, f"u_{name}_tex", unit)
                if prim.emissive_tex is not None:
                    prim.emissive_tex.use(self.EMISSIVE_UNIT)
                    set_uniform(p, "u_emissive_tex", self.EMISSIVE_UNIT)
                if m.double_sided:
                    ctx.disable(ctx.CULL_FACE)
                else:
                    ctx.enable(ctx.CULL_FACE)
                draw.vao(ctx, p, k).render()
        ctx.disable(ctx.CULL_FACE)

    def release(self):
        self.variants.release()


class OutputPass:
    """Exposure, tone curve and sRGB encoding of the linear image into the 8-bit output."""

    TONEMAPS = {"none": 0, "reinhard": 1, "aces": 2}
    GL_FRAMEBUFFER_SRGB = 0x8DB9

    def __init__(self, ctx, defines=None):
        self.ctx = ctx
        #: The target is sRGB and GL encodes on store; False: the shader encodes (pow).
        self.srgb_store = False
        self.variants = shaders.Variants(ctx, "fullscreen.vert", "output.frag", defines)

    def program(self, godrays: bool, split: bool, bilateral: bool = True):
        return self.variants.get(GODRAYS_ON=godrays, SPLIT_ON=split, ENCODE_SRGB=not self.srgb_store,
                                 GODRAYS_BILATERAL=bilateral)

    def render(self, frame, hdr_tex, depth_tex=None, godray_tex=None, plain_tex=None, split=0.0) -> None:
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        p = self.program(godray_tex is not None, plain_tex is not None, frame.godrays_bilateral)
        hdr_tex.use(0)
        set_uniform(p, "u_hdr", 0)
        if plain_tex is not None:
            plain_tex.use(3)
            set_uniform(p, "u_plain", 3)
            set_uniform(p, "u_split", float(split))
        if godray_tex is not None:
            godray_tex.use(1)
            depth_tex.use(2)
            set_uniform(p, "u_godrays", 1)
            set_uniform(p, "u_depth", 2)
            set_uniform(p, "u_distance_tex", 2)  # the equirect variant reads distances instead
            set_uniform(p, "u_godray_distance", frame.scene.godrays.distance)
            bind_view(p, frame.camera)
        set_uniform(p, "u_exposure", frame.scene.output.exposure)
        set_uniform(p, "u_tonemap", self.TONEMAPS[frame.scene.output.tonemap])
        set_uniform(p, "u_stereo", STEREO_CODES[frame.scene.camera.stereo]
                    if frame.scene.camera.projection == "equirect" else 0)
        if self.srgb_store:
            self.ctx.enable_direct(self.GL_FRAMEBUFFER_SRGB)
        self.variants.fullscreen(p).render(vertices=3)
        if self.srgb_store:
            self.ctx.disable_direct(self.GL_FRAMEBUFFER_SRGB)

    def release(self):
        self.variants.release()
