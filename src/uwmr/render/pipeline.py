"""The per-frame pipeline (DESIGN "Per-frame pipeline"): one video frame in, one image out.

frame upload -> analysis (ITM, IBL, sun, fog texture) -> water surface -> caustic map -> shadow map
-> background with ground shadows -> objects (caustics, fog) -> particles -> god rays -> output.
:class:`Renderer` owns every pass and the GPU copies of the models.
"""

from __future__ import annotations

import dataclasses
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ..analysis import analyse_frame
from ..analysis.itm import expand_highlights
from ..analysis.sun_window import WindowedSunTracker
from ..analysis.fog import fog_texture
from ..errors import InputError, ParameterError
from ..animation import ObjectPose, euler_xyz, object_pose
from ..scene import Scene, eye_width
from ..water.caustics import CausticPass
from ..water.surface import WaterPass
from .camera import Camera
from .budget import budgeted, is_software
from .context import renderer_name
from .equirect import EquirectView
from .godrays import GodrayPass
from .particles import ParticlePass
from .gl_utils import GL_SRGB8_ALPHA8, LINEAR, NEAREST, build_mipmaps, set_uniform

#: Build the video's mip chain only when the view shrinks it by more than this.
MIPMAP_MINIFICATION = 1.4
from .meshes import JOINT_UNIT, GpuModel, GpuPose
from .model import load_model
from .passes import AnalysisPass, BackgroundPass, ObjectPass, OutputPass, ShadowPass


@dataclass
class Draw:
    """One object to draw this frame: its GPU model, pose, parameters and, for a rigged model, the
    pose of its skeleton and morph targets (``skin``) and whether a clip animates it."""

    gpu: GpuModel
    pose: ObjectPose
    params: object
    skin: GpuPose | None = None
    clip: int | None = None   # the clip it plays (None: rest pose or a static model)

    @property
    def clip_playing(self) -> bool:
        return self.clip is not None

    @property
    def skinned(self) -> bool:
        return self.skin is not None

    def bind_object(self, prog) -> None:
        m = self.pose.model_matrix
        set_uniform(prog, "u_model", m)
        set_uniform(prog, "u_normal_matrix", np.linalg.inv(m[:3, :3]).T)
        if self.skin is not None:
            self.skin.joints.use(JOINT_UNIT)
            set_uniform(prog, "u_joints", JOINT_UNIT)
        # While a clip plays it animates the body; the procedural undulation is for static meshes.
        swim = self.params.animation == "swim" and not self.clip_playing and self.params.undulation > 0
        set_uniform(prog, "u_swim", int(swim))
        if swim:
            rot = euler_xyz(self.params.rotation)
            fwd, side = rot.T @ [1.0, 0, 0], rot.T @ [0, 0, 1.0]
            b = self.gpu.model.bounds
            corners = np.array([[x, y, z] for x in b[:, 0] for y in b[:, 1] for z in b[:, 2]])
            along = corners @ fwd
            set_uniform(prog, "u_swim_fwd", fwd)
            set_uniform(prog, "u_swim_side", side)
            set_uniform(prog, "u_swim_body", (float(along.max()), float(max(np.ptp(along), 1e-6))))
            set_uniform(prog, "u_swim_phase", self.pose.swim_phase)
            set_uniform(prog, "u_swim_amp", self.params.undulation)

    def vao(self, ctx, prog, k: int, indexed: bool = True):
        """Primitive ``k``'s vertex array for ``prog`` (the object's morphed copy where it has one),
        with its first palette slot set."""
        prim = self.gpu.primitives[k]
        set_uniform(prog, "u_joint_offset", prim.offset)
        return prim.vao(ctx, prog, self.skin.vertices(k) if self.skin is not None else None, indexed)


@dataclass(frozen=True)
class Effects:
    """Which underwater effects (paper §3.2) this frame draws: only in the ``underwater`` mode,
    each switched off by its own ``enabled`` flag (or an intensity or count of 0)."""

    caustics: bool = False
    godrays: bool = False
    fog: bool = False
    particles: bool = False

    @classmethod
    def of(cls, scene: Scene, sun_found: bool) -> "Effects":
        if scene.lighting.mode != "underwater":
            return cls()
        c, g, p = scene.caustics, scene.godrays, scene.particles
        return cls(caustics=c.enabled and c.intensity > 0 and sun_found,
                   godrays=g.enabled and g.intensity > 0 and sun_found,
                   fog=scene.fog.enabled,
                   particles=p.enabled and p.count > 0)

    @property
    def water(self) -> bool:
        """The water surface and caustic map are needed (for the caustics or the god rays)."""
        return self.caustics or self.godrays


@dataclass
class Frame:
    """Everything the passes read for one output frame."""

    scene: Scene
    t: float
    index: int
    camera: Camera
    video_tex: object
    sh9: np.ndarray
    sun_dir: np.ndarray
    sun_irradiance: np.ndarray
    ambient: float
    shadows: bool
    light_vp: np.ndarray
    specular_lods: float
    lighting: object = None
    sun: object = None
    effects: Effects = field(default_factory=Effects)
    fog_tex: object = None
    caustic_tex: object = None
    caustic_light: np.ndarray = None
    video_mipmapped: bool = True
    soft_shadows: bool = True        # 4-tap shadow filter (1 tap under the CPU budget)
    godrays_bilateral: bool = True   # depth-aware god-ray upsampling (bilinear under the budget)


@dataclass
class PassTimes:
    """Milliseconds per pass when profiling: ``ms`` wall time with the GPU finished inside each pass,
    ``gpu_ms`` the GL timer query's (``GL_TIME_ELAPSED``) where the driver has one."""

    ms: dict = field(default_factory=dict)
    gpu_ms: dict = field(default_factory=dict)

    def add(self, name: str, dt: float, gpu_ns=None) -> None:
        self.ms[name] = self.ms.get(name, 0.0) + dt * 1000.0
        if gpu_ns is not None:
            self.gpu_ms[name] = self.gpu_ms.get(name, 0.0) + gpu_ns / 1e6


class Renderer:
    """Renders a :class:`Scene` over video frames into 8-bit RGBA images.

    Parameters
    ----------
    ctx : moderngl.Context
        A GL 4.3 context (``uwmr.render.context.create_context``).
    scene : Scene
        The scene; its objects' models are loaded here (raising ``InputError`` for a bad file).
    profile : bool
        Finish the GPU after each pass and record wall times in ``self.times``.
    srgb_target : bool
        Render the output into an sRGB texture that encodes on store (cheaper on llvmpipe); False
        for a plain RGBA8 one encoded in the shader (what the viewer shows through ImGui).
    """

    def __init__(self, ctx, scene: Scene, profile: bool = False, srgb_target: bool = True):
        self.ctx = ctx
        self.scene = scene
        self.profile = profile
        self.times = PassTimes()
        self.models: dict = {}
        #: Per object index, the pose buffers of its rigged model (made on first use).
        self.poses: dict = {}
        self._readback = None
        for i, obj in enumerate(scene.objects):
            try:
                self._gpu_model(obj.model)
            except InputError as exc:
                if getattr(scene, "source_file", None) is None:
                    raise
                raise InputError(f"{scene.where(f'objects[{i}].model')}: {exc}") from None
            self.clip_of(i)
        self.analysis = AnalysisPass(ctx)
        self.shadow = ShadowPass(ctx, scene.lighting.shadow_map_size)
        self.background = BackgroundPass(ctx)
        self.objects = ObjectPass(ctx)
        self.output = OutputPass(ctx)
        self.water = WaterPass(ctx, scene.water.resolution)
        self.caustics = CausticPass(ctx, scene.caustics.resolution, scene.caustics.grid)
        self.godrays = GodrayPass(ctx)
        self.particles = ParticlePass(ctx)
        self.equirect = None  # EquirectView, made on the first equirect frame
        #: ``"top-bottom"``/``"left-right"`` when the uploaded frame holds both eyes of a stereo
        #: source (stereo equirect output); ``None`` when it holds one eye.
        self.packed_source = None
        self.software = is_software(renderer_name(ctx))
        self._water_key = None
        self.fog_tex = ctx.texture((16, 8), 3, dtype="f4")
        self.fog_tex.repeat_x, self.fog_tex.repeat_y = True, False
        self._fog, self._fog_input = None, None
        # A window, not an unbounded average: a frame's sun depends on the frames just before it
        # only, so a render split into time chunks gives the frames of one process.
        self.tracker = WindowedSunTracker(smoothing=scene.lighting.sun_smoothing)
        self.video_tex = None
        self.specular_tex = None
        self._size = None
        self._last_t = None
        #: ``pose_hook(index, obj, pose, t) -> pose`` may change an object's pose (the viewer's
        #: food and grab interactions); ``None`` draws the poses of the scene.
        self.pose_hook = None
        self.last_frame = None
        #: Before/after split of the preview: left of this share of the width the output shows the
        #: video alone (no objects, no effects); ``None`` for no split.
        self.split = None
        #: ``(width, height)`` to render at instead of ``output.width/height`` (the viewer's
        #: preview scale); ``None`` renders the scene's output size.
        self.size_override = None
        #: Encode sRGB in the output target's store (True) or in the shader (False, the viewer).
        self.srgb_target = srgb_target
        self.plain_tex = None
        self.resize(scene.output.width, scene.output.height)

    # -- resources ---------------------------------------------------------------------------
    def _gpu_model(self, path: str) -> GpuModel:
        """The GPU copy of model ``path`` (as written in the scene), loaded once and shared."""
        if path not in self.models:
            self.models[path] = GpuModel(self.ctx, load_model(self.scene.resolve(path)))
        return self.models[path]

    def clip_of(self, i: int, obj=None):
        """The clip index that object ``i`` plays (None: the rest pose or a static model); raises
        ParameterError naming ``objects[i].clip`` and the model's clips for one it does not have."""
        obj = obj or self.scene.objects[i]
        model = self.model_of(obj)
        where = self.scene.where(f"objects[{i}].clip")
        if model.rig is None:
            if obj.clip.strip() and obj.clip.strip().lower() != "none":
                raise ParameterError(f"{where}: {obj.clip!r} is not a clip of {model.path.name}: it has no "
                                     "animation clips")
            return None
        try:
            return model.rig.clip_index(obj.clip, where, model.path.name)
        except ValueError as exc:
            raise ParameterError(str(exc)) from None

    def model_of(self, obj):
        """The loaded :class:`~uwmr.render.model.Model` of object ``obj`` (its parameters)."""
        return self._gpu_model(obj.model).model

    def _pose_buffers(self, i: int, gpu: GpuModel) -> GpuPose:
        pose = self.poses.get(i)
        if pose is None or pose.gpu is not gpu:
            if pose is not None:
                pose.release()
            pose = self.poses[i] = GpuPose(self.ctx, gpu)
        return pose

    def resize(self, width: int, height: int) -> None:
        """Targets for an output of ``width`` × ``height``; a perspective stereo output renders each
        eye into half-width (left-right) or half-height (top-bottom) colour and depth targets."""
        if self._size == (width, height):
            return
        if self._size is not None:
            for o in (self.hdr_fbo, self.bg_fbo, self.hdr_tex, self.plain_tex, self.hdr_depth,
                      self.out_fbo, self.out_tex):
                o.release()
        self._size = (width, height)
        self._eye_size = (width, height)
        if self._side_by_side():
            self._eye_size = (width, height // 2) if self.scene.camera.stereo == "top-bottom" else (width // 2, height)
        ew, eh = self._eye_size
        self.hdr_tex = self.ctx.texture((ew, eh), 4, dtype="f2")
        self.hdr_depth = self.ctx.depth_texture((ew, eh))
        self.hdr_depth.compare_func = ""  # read as distances by the god rays
        self.hdr_depth.filter = (NEAREST, NEAREST)
        self.hdr_fbo = self.ctx.framebuffer([self.hdr_tex], self.hdr_depth)
        # The background pass also writes the video alone, for the viewer's before/after split.
        self.plain_tex = self.ctx.texture((ew, eh), 4, dtype="f2")
        self.bg_fbo = self.ctx.framebuffer([self.hdr_tex, self.plain_tex], self.hdr_depth)
        # An sRGB target: the encode happens as the output pass stores (GL_FRAMEBUFFER_SRGB), half
        # the cost of pow() in the shader on llvmpipe; the viewer, which shows the texture through
        # ImGui (no sRGB decode wanted), keeps a plain RGBA8 target and encodes in the shader.
        self.out_tex = self.ctx.texture((width, height), 4,
                                        internal_format=GL_SRGB8_ALPHA8 if self.srgb_target else None)
        self.out_fbo = self.ctx.framebuffer([self.out_tex])

    @property
    def fog(self):
        """The last frame's 16×8 fog texture (eq. 2), made when the frame or a caller needs it."""
        if self._fog is None and self._fog_input is not None:
            self._fog = fog_texture(*self._fog_input)
        return self._fog

    def _side_by_side(self) -> bool:
        c = self.scene.camera
        return c.projection == "perspective" and c.stereo != "mono"

    def source_region(self, eye: int = 0) -> tuple:
        """uv (offset x, y, scale x, y) of an eye's image in the uploaded frame (v from the top)."""
        packed = self.packed_source
        if packed is None:
            return (0.0, 0.0, 1.0, 1.0)
        if packed == "top-bottom":
            return (0.0, 0.5 * eye, 1.0, 0.5)
        return (0.5 * eye, 0.0, 0.5, 1.0)

    def frame_with_camera(self, frame, camera) -> "Frame":
        """``frame`` seen through another camera (a cube face, an eye)."""
        return dataclasses.replace(frame, camera=camera)

    def upload(self, image: np.ndarray) -> None:
        """Upload a video frame: (h, w, 4) uint8 sRGB, or float linear HDR."""
        h, w = image.shape[:2]
        linear = image.dtype != np.uint8
        key = (w, h, linear)
        if self.video_tex is None or self._video_key != key:
            if self.video_tex is not None:
                self.video_tex.release()
            if linear:  # f4: a sun's radiance exceeds half float's 65 504 (docs/LIGHTING.md)
                self.video_tex = self.ctx.texture((w, h), 4, dtype="f4")
            else:
                self.video_tex = self.ctx.texture((w, h), 4, internal_format=GL_SRGB8_ALPHA8)
            self.video_tex.repeat_x, self.video_tex.repeat_y = True, False
            # No anisotropic filtering: llvmpipe then ignores textureGrad's explicit derivatives and
            # the longitude seam samples the coarsest mip (a grey column in the background).
            self._video_key = key
        data = image.astype(np.float32) if linear else image
        self.video_tex.write(np.ascontiguousarray(data).tobytes())
        # The mip chain costs more than the upload itself for a 4K frame on a software renderer;
        # it is built only when the view minifies the video (the analysis then averages with taps).
        self.video_mipmapped = self.minification() > MIPMAP_MINIFICATION
        if self.video_mipmapped:
            build_mipmaps(self.video_tex)
        else:
            self.video_tex.filter = (LINEAR, LINEAR)
        self.video_linear = linear

    def needed_source_width(self, source_width: int):
        """The eye width (px) of video frames this view needs: enough for one texel per output
        pixel at the view's centre, or ``None`` when that is the source's own width or more."""
        scene = budgeted(self.scene, self.software)
        c, o = scene.camera, scene.output
        w, h = self.size_override or (o.width, o.height)
        if c.projection == "equirect":
            need = eye_width(c.stereo, w)
        else:
            eh = h // 2 if c.stereo == "top-bottom" else h
            need = 2.0 * np.pi * (eh / 2.0) / np.tan(np.radians(c.fov) / 2.0)
        need = int(np.ceil(need / 16.0) * 16)
        return None if need >= source_width else need

    def minification(self) -> float:
        """Video texels per output pixel at the view's centre (> 1: the video is shrunk)."""
        c = self.scene.camera
        region = self.source_region(0)
        src = self.video_tex.width * region[2] / (2.0 * np.pi)  # texels per radian
        ew, eh = self._eye_size
        if c.projection == "equirect":
            out = eye_width(c.stereo, ew) / (2.0 * np.pi)
        else:
            out = (eh / 2.0) / np.tan(np.radians(c.fov) / 2.0)
        return float(src / out)

    def _specular(self, hdr: np.ndarray):
        h, w = hdr.shape[:2]
        rgba = np.concatenate([hdr, np.ones((h, w, 1), np.float32)], axis=2).astype(np.float32)
        if self.specular_tex is None:
            self.specular_tex = self.ctx.texture((w, h), 4, dtype="f4")
            self.specular_tex.repeat_y = False
        self.specular_tex.write(rgba.tobytes())
        build_mipmaps(self.specular_tex)
        return float(np.log2(max(w, h)))

    @contextmanager
    def _timed(self, name: str):
        if not self.profile:
            yield
            return
        query = self._query()
        start = time.perf_counter()
        if query is not None:
            with query:
                yield
        else:
            yield
        self.ctx.finish()
        self.times.add(name, time.perf_counter() - start, query.elapsed if query is not None else None)
        if query is not None and hasattr(query.mglo, "release"):
            query.mglo.release()  # moderngl 5 has no Query.release; the GL object is freed here

    def _query(self):
        """A GL timer query, or None where the driver has none (then only wall times are kept)."""
        if getattr(self, "_no_timer", False):
            return None
        try:
            return self.ctx.query(time=True)
        except Exception:
            self._no_timer = True
            return None

    # -- per frame ---------------------------------------------------------------------------
    def draws(self, t: float) -> list:
        """The objects to draw at time ``t`` with their poses."""
        seed = self.scene.output.seed
        draws = []
        for i, o in enumerate(self.scene.objects):
            if not o.visible:
                continue
            gpu = self._gpu_model(o.model)
            pose = object_pose(o, t, seed, gpu.model.bounds)
            if self.pose_hook is not None:
                pose = self.pose_hook(i, o, pose, t)
            draw = Draw(gpu, pose, o)
            if gpu.rigged:
                rig = gpu.model.rig
                clip = self.clip_of(i, o)
                palette, weights = rig.pose(clip, rig.clip_time(clip, t, o.clip_speed, o.clip_offset))
                draw.skin = self._pose_buffers(i, gpu)
                draw.skin.update(palette, weights)
                draw.clip = clip
            draws.append(draw)
        return draws

    def clip_time(self, i: int, t: float, obj=None) -> float:
        """Object ``i``'s time within its clip at scene time ``t`` (0 with no clip)."""
        obj = obj or self.scene.objects[i]
        rig = self.model_of(obj).rig
        return 0.0 if rig is None else rig.clip_time(self.clip_of(i, obj), t, obj.clip_speed, obj.clip_offset)

    def posed_vertices(self, draw) -> list:
        """Per primitive of ``draw``, its vertices' world positions as the GPU draws them this frame
        (transform feedback of the same vertex code; the window's picking)."""
        if self._readback is None:
            from .readback import PosedReadback
            self._readback = PosedReadback(self.ctx)
        return self._readback.read(draw)

    def _shadow_bounds(self, draws) -> tuple:
        """Centre and radius that hold every object over its whole swim (a fixed fit, no shimmer)."""
        spheres = []
        for d in draws:
            b = d.gpu.model.clip_bounds(d.clip)  # all through its clip: the fit does not change with it
            r_body = 0.5 * float(np.linalg.norm(b[1] - b[0])) * d.pose.scale
            if d.params.animation == "swim":
                c = np.asarray(d.params.position, float)
                r = r_body + float(np.linalg.norm(d.params.swim_extent))
            else:
                c = d.pose.model_matrix[:3, :3] @ ((b[0] + b[1]) / 2) + d.pose.model_matrix[:3, 3]
                r = r_body
            spheres.append((c, r))
        lo = np.min([c - r for c, r in spheres], axis=0)
        hi = np.max([c + r for c, r in spheres], axis=0)
        return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.1)

    def lighting_for(self, hdr_small: np.ndarray, t: float):
        """IBL and sun for this frame from the small linear analysis image."""
        L = self.scene.lighting
        if self._last_t is None or t < self._last_t:
            self.tracker.reset()
        self._last_t = t
        self.tracker.smoothing = L.sun_smoothing
        return analyse_frame(hdr_small, tracker=self.tracker if L.detect_sun else None,
                             sigma_k=L.sun_threshold_sigma)

    def warm_up(self, image, t: float) -> None:
        """Feed the sun smoothing the video frame at ``t`` without drawing anything.

        A chunk of a split render calls this for the frames before its first one (the sun's
        window, :attr:`sun_window` frames), so that its frames equal those of one process.
        ``image=None`` keeps the uploaded frame (a still)."""
        user_scene = self.scene
        self.scene = budgeted(user_scene, self.software)
        try:
            if image is not None or self.video_tex is None:
                self.upload(image)
            _, small = self._analysis_image()
            self.lighting_for(small, t)
        finally:
            self.scene = user_scene

    @property
    def sun_window(self) -> int:
        """Frames before a frame that its smoothed sun depends on (0 when the sun is not detected)."""
        L = self.scene.lighting
        return self.tracker.window - 1 if L.detect_sun else 0

    def lead_in(self, first: int) -> tuple:
        """What a chunk of a split render starting at output frame ``first`` does before it.

        Returns ``(warm, draw)``: it feeds the sun smoothing the frames from ``warm``
        (:meth:`warm_up`) and draws, without output, the frames from ``draw``: the start of the
        ``caustics.update_every`` slot holding ``first``, whose water and caustic map (made with
        that frame's sun) the frames up to ``first`` reuse. Then its frames equal one process's."""
        every = budgeted(self.scene, self.software).caustics.update_every
        draw = first - first % every
        return max(0, draw - self.sun_window), draw

    def _analysis_image(self):
        """The small linear analysis image of the uploaded frame: (as filmed, highlights expanded)."""
        L = self.scene.lighting
        # HDR frames take the solid-angle weighted taps (mips average in uv, wrong at the poles).
        linear_small = self.analysis.render(self.video_tex, self.source_region(0),
                                            self.video_mipmapped and not self.video_linear,
                                            texel_taps=self.video_linear)
        small = linear_small
        if not self.video_linear and L.itm:
            small = expand_highlights(small, max_gain=L.itm_max_luminance, top_half_only=True)
        return linear_small, small

    def render(self, image: np.ndarray, t: float, index: int = 0, readback: bool = True):
        """Render one output frame over video frame ``image`` at time ``t``; (h, w, 4) uint8 RGBA.

        ``readback=False`` leaves the result in :attr:`out_tex` (rows bottom-up) and returns ``None``
        (the viewer shows the texture directly). ``image=None`` keeps the uploaded frame.
        """
        user_scene = self.scene
        # The frame renders the scene within the software budget (a copy), where that applies.
        self.scene = budgeted(user_scene, self.software)
        try:
            return self._render(image, t, index, readback)
        finally:
            self.scene = user_scene

    def _render(self, image, t: float, index: int, readback: bool):
        scene = self.scene
        self.resize(*(self.size_override or (scene.output.width, scene.output.height)))
        self.times = PassTimes() if self.profile else self.times
        frame, draws = self._prepare(image, t, index)
        self.output.srgb_store = self.srgb_target
        if scene.camera.projection == "equirect":
            if self.equirect is None:
                self.equirect = EquirectView(self.ctx)
            self.equirect.output.srgb_store = self.srgb_target
            self.equirect.render(self, frame, draws, self.hdr_tex, self.out_fbo)
        elif self._side_by_side():
            ew, eh = self._eye_size
            top_bottom = scene.camera.stereo == "top-bottom"
            for eye, sign in enumerate((-1.0, 1.0)):
                cam = frame.camera
                eye_cam = dataclasses.replace(
                    cam, position=tuple(np.asarray(cam.right) * (sign * scene.camera.ipd / 2)))
                # The left eye on top (GL rows count from the bottom) or on the left.
                viewport = (0, (1 - eye) * eh, ew, eh) if top_bottom else (eye * ew, 0, ew, eh)
                self._perspective(self.frame_with_camera(frame, eye_cam), draws, viewport=viewport)
        else:
            self._perspective(frame, draws)
        self.last_frame = frame
        if not readback:
            return None
        with self._timed("readback"):
            data = self.out_fbo.read(components=4)
        w, h = self._size
        return np.frombuffer(data, np.uint8).reshape(h, w, 4)[::-1].copy()

    def _prepare(self, image, t: float, index: int):
        """Everything shared by the views of a frame: upload, analysis, fog, water, caustics, shadows."""
        scene, L = self.scene, self.scene.lighting
        with self._timed("upload"):
            if image is not None or self.video_tex is None:
                self.upload(image)
        with self._timed("ibl"):
            linear_small, small = self._analysis_image()
            lighting = self.lighting_for(small, t)
            specular_lods = self._specular(lighting.specular)  # the sun is the directional light

        naive = L.mode == "naive"
        sun = lighting.sun
        if L.detect_sun:
            sun_dir = np.asarray(sun.direction, float)
            irr = np.asarray(sun.color) * sun.intensity if sun.found else np.zeros(3)
        else:
            sun_dir = np.asarray(L.sun_direction, float)
            n = np.linalg.norm(sun_dir)
            sun_dir = sun_dir / n if n > 1e-9 else np.array([0.0, 1.0, 0.0])
            irr = np.full(3, L.manual_sun_irradiance)
        irr = irr * np.asarray(L.sun_color) * L.sun_intensity * (not naive)

        draws = self.draws(t)
        shadows = bool(L.shadows and not naive and draws and float(np.max(irr)) > 0)
        light_vp = np.eye(4)
        if shadows:
            center, radius = self._shadow_bounds(draws)
            light_vp = self.shadow.light_matrix(sun_dir, center, radius)
        ew, eh = self._eye_size
        cam = Camera(scene.camera.yaw, scene.camera.pitch, scene.camera.fov, ew / eh)
        effects = Effects.of(scene, float(np.max(irr)) > 0)
        frame = Frame(scene, t, index, cam, self.video_tex, lighting.sh9, sun_dir, irr,
                      L.ambient_intensity, shadows, light_vp, specular_lods, lighting, sun,
                      effects=effects, fog_tex=self.fog_tex, caustic_tex=self.caustics.tex,
                      video_mipmapped=self.video_mipmapped,
                      soft_shadows=scene.lighting.soft_shadows,
                      godrays_bilateral=scene.godrays.bilateral)

        with self._timed("fog"):
            # The fog colour comes from the frame as filmed (before inverse tone mapping): §3.2 eq. 2
            # with its over-exposure threshold reads display-referred [0, 1] values.
            self._fog_input = (linear_small, scene.fog.darken, scene.fog.overexposure)
            self._fog = None
            if effects.fog:
                self.fog_tex.write(np.ascontiguousarray(self.fog).tobytes())
        update = effects.water and self._water_due(scene, t)
        with self._timed("water"):
            if update:
                self.water.render(scene.water, self._water_key[1])
        with self._timed("caustics"):
            if update:
                self.caustics.render(self.water.tex, scene.water, scene.caustics, sun_dir)
            if effects.water:
                frame.caustic_light = self.caustics.light
        with self._timed("shadow"):
            if self.shadow.size != L.shadow_map_size:
                self.shadow.resize(L.shadow_map_size)
            self.shadow.render(frame, draws if shadows else [])
        return frame, draws

    def _water_due(self, scene, t: float) -> bool:
        """Whether the water and caustic map are rendered this frame (``caustics.update_every``).

        With ``update_every = N > 1`` the output frames are taken in fixed slots of N from
        ``video.start``, and the water of every frame in a slot is the one at the slot's first
        frame: a pure function of the frame's time, so a chunk of a split render that starts
        inside a slot draws the water one process drew. The water's time is ``_water_key[1]``."""
        key = (dataclasses.astuple(scene.water), dataclasses.astuple(scene.caustics))
        last = self._water_key
        every, fps = scene.caustics.update_every, scene.output.fps
        if every > 1:
            start = scene.video.start
            first = math.floor((t - start) * fps / every + 1e-6) * every
            # The same expression as the frame times (api.frame_times), so slot starts are exact.
            t = start + first / fps
            due = last is None or last[0] != key or last[1] != t
        else:
            due = last is None or last[0] != key or t < last[1] or t - last[1] >= 0.5 / fps
        if due:
            self._water_key = (key, t)
        return due

    def _perspective(self, frame, draws, viewport=None) -> None:
        """The perspective view of ``frame`` into :attr:`out_fbo` (``viewport``: one eye's half)."""
        effects = frame.effects
        with self._timed("background"):
            fbo = self.bg_fbo if self.split is not None else self.hdr_fbo
            fbo.use()
            fbo.clear(0.0, 0.0, 0.0, 1.0, depth=1.0)
            self.background.render(frame, self.shadow.depth)
            self.hdr_fbo.use()
        with self._timed("objects"):
            self.objects.render(frame, draws, self.shadow.depth, self.specular_tex)
        with self._timed("particles"):
            if effects.particles:
                self.particles.render(frame)
        godray_tex = None
        with self._timed("godrays"):
            if effects.godrays:
                godray_tex = self.godrays.render(frame, self.hdr_depth, self._eye_size)
        with self._timed("output"):
            self.out_fbo.use()
            if viewport is not None:
                self.out_fbo.viewport = viewport
            self.output.render(frame, self.hdr_tex, self.hdr_depth, godray_tex,
                               self.plain_tex if self.split is not None else None, self.split or 0.0)
            self.out_fbo.viewport = (0, 0) + self._size

    def textures(self) -> dict:
        """The textures generated for the last rendered frame, as float32 numpy arrays.

        ``ibl_radiance`` (32, 64, 3) linear radiance that lights the objects (sun region removed, the
        sun is the directional light), ``fog`` (8, 16, 3) linear fog colours, ``water_height`` (N, N)
        metres above the mean surface, ``water_normal`` (N, N, 3), ``caustics`` (R, R) relative light,
        and ``sun`` (a dict). Rows of the water and caustic maps follow world z, columns world x.
        The water and caustic maps are rendered here when the frame's mode did not need them.
        """
        frame = self.last_frame
        scene = frame.scene
        if not frame.effects.water:
            self.water.render(scene.water, frame.t)
            self.caustics.render(self.water.tex, scene.water, scene.caustics, frame.sun_dir)
        height, normal = self.water.read()
        sun = frame.sun.to_dict() if frame.sun is not None else {}
        sun["direction_used"] = [float(v) for v in frame.sun_dir]
        sun["irradiance_used"] = [float(v) for v in frame.sun_irradiance]
        return {
            "ibl_radiance": np.asarray(frame.lighting.radiance, np.float32),
            "fog": np.asarray(self.fog, np.float32),
            "water_height": height,
            "water_normal": normal,
            "caustics": self.caustics.read(),
            "sun": sun,
        }

    def release(self) -> None:
        for p in (self.analysis, self.shadow, self.background, self.objects, self.output, self.water,
                  self.caustics, self.godrays, self.particles, self.equirect):
            if p is not None:
                p.release()
        self.fog_tex.release()
        for p in self.poses.values():
            p.release()
        self.poses.clear()
        if self._readback is not None:
            self._readback.release()
            self._readback = None
        for m in self.models.values():
            m.release()
        for o in (self.video_tex, self.specular_tex, self.hdr_fbo, self.bg_fbo, self.hdr_tex,
                  self.plain_tex, self.hdr_depth, self.out_fbo, self.out_tex):
            if o is not None:
                o.release()
        self.models.clear()
