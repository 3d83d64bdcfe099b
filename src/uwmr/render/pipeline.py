"""The per-frame pipeline (ARCHITECTURE "Per-frame pipeline"): one video frame in, one image out.

frame upload -> analysis (ITM, IBL, sun, fog texture) -> water surface -> caustic map -> shadow map
-> background with ground shadows -> objects (caustics, fog) -> particles -> god rays -> output.

:class:`Renderer` puts together the pieces with one job each: the model cache
(:class:`~uwmr.render.models.ModelCache`), the frame analysis
(:class:`~uwmr.render.frame_analysis.FrameAnalysis`), the pass schedule
(:class:`~uwmr.render.schedule.Schedule`, the one ordered pass list every view runs through) and
the options a caller sets (:class:`~uwmr.render.view.ViewOptions`).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..analysis.fog import fog_texture
from ..estimators.scheduler import SourceFrames
from ..gl.context import renderer_name
from ..gl.utils import GL_SRGB8_ALPHA8
from ..scene import Scene
from .budget import budgeted, is_software
from .camera import scene_camera
from .footage import FootageEstimates
from .frame import Draw, Effects, Frame, FrameTargets, PassTimes, Prepared, sun_light  # noqa: F401 (public names)
from .frame_analysis import MIPMAP_MINIFICATION, FrameAnalysis  # noqa: F401
from .models import ModelCache
from .orientation import filmed_orientation, moving_track, shown_rotation
from .particle_match import auto_particles
from .passes import ShadowPass
from .schedule import Schedule
from .view import View, ViewOptions, eye_size, scene_view, source_region


class Renderer(FootageEstimates):
    """Renders a :class:`Scene` over video frames into 8-bit RGBA images.

    :meth:`render` draws the scene's own view (perspective, perspective stereo, or equirect mono
    or stereo). A caller with views of its own (a headset) does the per-frame work once with
    :meth:`prepare` and draws it with :meth:`draw` into any :class:`~uwmr.render.view.View`.

    Parameters
    ----------
    ctx : moderngl.Context
        A GL 4.3 context (``uwmr.gl.context.create_context``).
    scene : Scene
        The scene; its objects' models are loaded here (raising ``InputError`` for a bad file).
    profile : bool
        Finish the GPU after each pass and record wall times in ``self.times``.
    srgb_target : bool
        Render the output into an sRGB texture that encodes on store (cheaper on llvmpipe); False
        for a plain RGBA8 one encoded in the shader (what the viewer shows through ImGui).

    Attributes
    ----------
    options : ViewOptions
        What a caller sets: the viewer's ``split``, ``pose_hook`` and ``size_override``, a stereo
        source's ``packed_source``, ``profile``.
    """

    def __init__(self, ctx, scene: Scene, profile: bool = False, srgb_target: bool = True):
        self.ctx = ctx
        self.options = ViewOptions(profile=profile)
        self.cache = ModelCache(ctx, scene)
        self._scene = scene
        self.software = is_software(renderer_name(ctx))
        self.analysis = FrameAnalysis(ctx, scene)
        self.schedule = Schedule(ctx, scene)
        self._init_footage()   # the estimates from the footage (render/footage.py)
        self._last_image = self.image_t = None  # the last video frame uploaded, and its time
        self._light_used = self._fog_used = self._fog_uploaded = None
        self._specular_lods = 0.0
        #: Encode sRGB in the output target's store (True) or in the shader (False, the viewer).
        self.srgb_target = srgb_target
        self.schedule["output"].srgb_store = srgb_target
        self._budget = (None, None)
        self._size = None
        self.last_frame = None
        #: The targets of the last surface drawn (its HDR image, depth, god-ray buffer).
        self.last_targets = None
        self.resize(scene.output.width, scene.output.height)

    # -- the scene and its budget ------------------------------------------------------------
    @property
    def scene(self) -> Scene:
        return self._scene

    @scene.setter
    def scene(self, scene: Scene) -> None:
        self._scene = self.cache.scene = scene

    def effective_scene(self) -> Scene:
        """The scene as rendered: within the software budget where that applies (a copy, made
        again only when the scene's values change)."""
        s = self._scene
        key = (id(s), repr(s), s.base_dir, s.source_file)  # repr leaves out the last two
        if self._budget[0] != key:
            self._budget = (key, budgeted(self._scene, self.software))
        return self._budget[1]

    # -- what other modules read -------------------------------------------------------------
    @property
    def times(self) -> PassTimes:
        return self.schedule.times

    @property
    def models(self) -> dict:
        return self.cache.models

    @property
    def water(self):
        return self.schedule["water"]

    @property
    def caustics(self):
        return self.schedule["caustics"]

    @property
    def video_tex(self):
        return self.analysis.video_tex

    @property
    def fog(self):
        """The last frame's 16×8 fog texture (eq. 2), made when the frame or a caller needs it."""
        return self.analysis.fog

    def clip_of(self, i: int, obj=None):
        """The clip index object ``i`` plays (:meth:`ModelCache.clip_of`)."""
        return self.cache.clip_of(i, obj)

    def model_of(self, obj):
        """The loaded :class:`~uwmr.model.mesh.Model` of object ``obj``."""
        return self.cache.model_of(obj)

    def clip_time(self, i: int, t: float, obj=None) -> float:
        """Object ``i``'s time within its clip at scene time ``t`` (0 with no clip)."""
        return self.cache.clip_time(i, t, obj)

    def draws(self, t: float) -> list:
        """The objects to draw at time ``t`` with their poses (after :attr:`options` ``pose_hook``)."""
        return self.cache.draws(self.scene, t, self.options.pose_hook)

    def posed_vertices(self, draw) -> list:
        """Per primitive of ``draw``, its vertices' world positions as the GPU draws them."""
        return self.cache.posed_vertices(draw)

    # -- targets -----------------------------------------------------------------------------
    def resize(self, width: int, height: int) -> None:
        """The output target, ``width`` × ``height`` (:attr:`out_tex`, :attr:`out_fbo`)."""
        if self._size == (width, height):
            return
        if self._size is not None:
            for o in (self.out_fbo, self.out_tex):
                o.release()
        self._size = (width, height)
        # An sRGB target: the encode happens as the output pass stores (GL_FRAMEBUFFER_SRGB), half
        # the cost of pow() in the shader on llvmpipe; the viewer, which shows the texture through
        # ImGui (no sRGB decode wanted), keeps a plain RGBA8 target and encodes in the shader.
        self.out_tex = self.ctx.texture((width, height), 4,
                                        internal_format=GL_SRGB8_ALPHA8 if self.srgb_target else None)
        self.out_fbo = self.ctx.framebuffer([self.out_tex])

    def _output_size(self, scene) -> tuple:
        return tuple(self.options.size_override or (scene.output.width, scene.output.height))

    def source_region(self, eye: int = 0) -> tuple:
        """uv (offset x, y, scale x, y) of an eye's image in the uploaded frame (v from the top)."""
        return source_region(self.options.packed_source, eye)

    def scene_view(self, scene=None) -> View:
        """The scene's own view into :attr:`out_fbo`: its camera, its stereo eyes (the left eye on
        top or on the left; GL rows count from the bottom), or the equirect image."""
        return scene_view(scene or self.effective_scene(), self._size, self.out_fbo, self.options.packed_source)

    # -- the video ---------------------------------------------------------------------------
    def upload(self, image: np.ndarray, view: View | None = None, t: float | None = None) -> None:
        """Upload a video frame: (h, w, 4) uint8 sRGB, or float linear HDR (``view``: as
        :meth:`prepare`'s, for the mip chain's choice; ``t``: its time, for an orientation track)."""
        scene = self.effective_scene()
        packed, eye = self._view_source(scene, view)
        self._last_image, self.image_t = image, t
        self.analysis.upload(image, self._minification_of(scene, packed, eye), packed, self.orientation(scene, t))

    def _minification_of(self, scene, packed, eye):
        return lambda tex: self.analysis.minification(scene, tex.width, source_region(packed, 0), eye)

    def relevel(self, view: View | None = None) -> None:
        """The uploaded frame kept (a still, a video frame shown again): levelled again when the
        orientation or the packing changed since (the window's sliders); nothing to do otherwise."""
        scene = self.effective_scene()
        packed, eye = self._view_source(scene, view)
        self.analysis.level_for(packed, self.orientation(scene, self.image_t), self._minification_of(scene, packed, eye))

    @property
    def last_image(self):
        """The video frame uploaded last (as given to :meth:`upload`)."""
        return self._last_image

    def orientation(self, scene=None, t=None) -> tuple:
        """The filming camera's [yaw, pitch, roll] the video frame at ``t`` is levelled by
        (:func:`uwmr.render.orientation.filmed_orientation`: the track's, else the fixed one)."""
        return filmed_orientation(scene or self.effective_scene(), self.options, t)

    @property
    def video_mipmapped(self) -> bool:
        return self.analysis.video_mipmapped

    def minification(self) -> float:
        """Video texels per output pixel at the view's centre (> 1: the video is shrunk)."""
        scene = self.effective_scene()
        return self.analysis.minification(scene, self.video_tex.width, self.source_region(0),
                                          eye_size(scene, self._output_size(scene)))

    def needed_source_width(self, source_width: int):
        """The eye width (px) of video frames this view needs: enough for one texel per output
        pixel at the view's centre, or ``None`` when that is the source's own width or more."""
        scene = self.effective_scene()
        return self.analysis.needed_source_width(scene, self._output_size(scene), source_width)

    # -- split renders -----------------------------------------------------------------------
    def warm_up(self, image, t: float) -> None:
        """Feed the sun smoothing the video frame at ``t`` without drawing anything.

        A chunk of a split render calls this for the frames before its first one (the sun's
        window, :attr:`sun_window` frames), so that its frames equal those of one process.
        ``image=None`` keeps the uploaded frame (a still)."""
        scene = self.effective_scene()
        if image is not None or self.video_tex is None:
            self.upload(image, t=t)
        else:
            self.relevel()
        small = self.analysis.expand(scene, self.analysis.analysis_image(scene, self.source_region(0)))
        self.analysis.lighting_for(scene, small, t)

    @property
    def sun_window(self) -> int:
        """Frames before a frame that its smoothed sun depends on (0 when the sun is not detected)."""
        return self.analysis.sun_window(self.scene)

    def lead_in(self, first: int) -> tuple:
        """What a chunk of a split render starting at output frame ``first`` does before it.

        Returns ``(warm, draw)``: it feeds the sun smoothing the frames from ``warm``
        (:meth:`warm_up`) and draws, without output, the frames from ``draw``: the start of the
        ``caustics.update_every`` slot holding ``first``, whose water and caustic map (made with
        that frame's sun) the frames up to ``first`` reuse. Then its frames equal one process's."""
        return self.analysis.lead_in(self.effective_scene(), first)

    # -- a frame -----------------------------------------------------------------------------
    def render(self, image: np.ndarray, t: float, index: int = 0, readback: bool = True):
        """Render one output frame over video frame ``image`` at time ``t``; (h, w, 4) uint8 RGBA.

        ``readback=False`` leaves the result in :attr:`out_tex` (rows bottom-up) and returns ``None``
        (the viewer shows the texture directly). ``image=None`` keeps the uploaded frame.
        """
        prepared = self.prepare(image, t, index)
        self.draw(prepared, self.scene_view(prepared.frame.scene))
        return self.read() if readback else None

    def prepare(self, image, t: float, index: int = 0, view: View | None = None, light=None) -> Prepared:
        """The per-frame work of output frame ``index`` at time ``t`` over video frame ``image``,
        done once whatever the views: upload, analysis (IBL, sun, fog), the objects' poses, water,
        caustic map and shadow map. ``image=None`` keeps the uploaded frame.

        ``view``: the view the frame will be drawn into when it is not the scene's own (a headset's
        eyes): its eyes' size and its stereo-packed source (``View.packed_source``) are used, and
        the renderer's own output target is left alone. ``light``: the
        :class:`~uwmr.render.playback.FrameLight` of the shown video frame, computed off this
        thread (the headset, the window); ``None`` analyses the uploaded frame here, as an export
        and a still do (the frame's own light).

        Returns
        -------
        Prepared
            The frame and its per-frame targets, for :meth:`draw` (as many views as wanted).
        """
        scene = own = self.effective_scene()
        L = scene.lighting
        packed, eye_size = self._view_source(scene, view)
        if view is None:
            self.resize(*self._output_size(scene))
        if self.options.profile:
            self.schedule.times = PassTimes()
        self.schedule.profile = self.options.profile
        timed = self.schedule.timed
        with timed("upload"):
            if image is not None or self.video_tex is None:
                self.upload(image, view, t)
            else:
                self.relevel(view)
        estimates = self.frame_estimates(t, light)      # the footage's, of the slot holding t (uploaded: its width)
        draws = self.cache.draws(scene, t, self.options.pose_hook)
        with timed("ibl"):
            if light is None:
                linear_small = self.analysis.analysis_image(scene, source_region(packed, 0))
                light = self.light_for(scene, linear_small, t, fog=False)
            if light is not self._light_used:   # once per video frame's light
                self._light_used = light
                self._specular_lods = self.analysis.specular(light.lighting.specular)
            lighting, specular_lods = light.lighting, self._specular_lods
        # The estimates' overrides (auto modes, render/footage.py): fog, caustics, god rays, water.
        scene = self.estimated_scene(own, estimates, lighting)

        naive = L.mode == "naive"
        sun = lighting.sun
        sun_dir, irr = sun_light(L, sun)
        shadows = bool(L.shadows and not naive and draws and float(np.max(irr)) > 0)
        light_vp = np.eye(4)
        if shadows:
            center, radius = self.cache.shadow_bounds(draws)
            light_vp = ShadowPass.light_matrix(sun_dir, center, radius)
        ew, eh = eye_size
        cam = scene_camera(scene.camera, ew / eh)
        effects = Effects.of(scene, float(np.max(irr)) > 0)
        frame = Frame(scene, t, index, cam, self.video_tex, lighting.sh9, sun_dir, irr,
                      L.ambient_intensity, shadows, light_vp, specular_lods, lighting, sun,
                      effects=effects, fog_tex=self.analysis.fog_tex, caustic_tex=self.caustics.tex,
                      video_mipmapped=self.video_mipmapped, soft_shadows=L.soft_shadows,
                      godrays_bilateral=scene.godrays.bilateral, draws=draws,
                      file_size=tuple(self.analysis.file_tex.size),
                      shown=shown_rotation(scene, self.options, self.image_t))
        with timed("camera_estimate"):
            frame.camera_match = self.camera_estimate(t, draws, estimates, packed, light.live)
            frame.grain_frame = int(round((t - scene.video.start) * scene.output.fps))
        with timed("particle_estimate"):  # live: made on a worker and given with the light
            frame.particle_estimate = light.particles if light.live else self.particle_estimate(t, estimates)
            frame.particle_auto = auto_particles(frame.particle_estimate, scene)
            frame.estimates = estimates
        with timed("fog"):
            fog_key = (effects.fog, scene.fog.darken, scene.fog.overexposure)
            if light is not self._fog_used or fog_key != self._fog_uploaded:
                self._fog_used, self._fog_uploaded = light, fog_key
                # A live light's texture has the scene's own darken: made again under the estimate's.
                own_fog = scene.fog == own.fog
                self.analysis.set_fog_input(light.linear_small, scene.fog.darken, scene.fog.overexposure,
                                            effects.fog, fog=light.fog if own_fog else None)
        if effects.water:
            frame.water_due, frame.water_t = self.analysis.water_due(scene, t)
        targets = FrameTargets(specular=self.analysis.specular_tex)
        self.schedule.prepare(frame, targets)
        return Prepared(frame, targets)

    def _view_source(self, scene, view) -> tuple:
        """(the packed layout of the uploaded frame, one eye's size) for ``view`` (None: the scene's)."""
        if view is None or not view.eyes:
            return self.options.packed_source, eye_size(scene, self._output_size(scene))
        return view.packing(self.options), tuple(int(v) for v in view.eyes[0].viewport[2:])

    def light_for(self, scene, linear_small, t: float, fog: bool = True):
        """The light of a video frame from its small linear analysis image: the inverse tone
        mapping, IBL, SH and the smoothed sun (fed to the sun tracker), and with ``fog`` the fog
        texture. CPU only: the headset and the window run it on a worker
        (:mod:`uwmr.render.playback`), an export here, in order."""
        import time as _time
        t0 = _time.thread_time()
        small = self.analysis.expand(scene, linear_small)
        lighting = self.analysis.lighting_for(scene, small, t)
        fog_tex = fog_texture(linear_small, scene.fog.darken, scene.fog.overexposure) if fog else None
        from .playback import FrameLight
        return FrameLight(t, lighting, linear_small, fog_tex, _time.thread_time() - t0)

    def draw(self, prepared: Prepared, view: View) -> None:
        """Draw a prepared frame into ``view`` through the one pass list.

        A perspective view's eyes each have their own camera (pose and possibly asymmetric field of
        view), viewport in ``view.target`` and ``source_eye`` (which eye of a stereo-packed source,
        :attr:`options` ``packed_source``, is its background). A headset draws its two eyes side by
        side into one swapchain image::

            prepared = renderer.prepare(image, t, index)
            renderer.draw(prepared, View([Eye(Camera.from_pose(p0, q0, fov0), (0, 0, w, h), 0),
                                          Eye(Camera.from_pose(p1, q1, fov1), (w, 0, w, h), 1)],
                                         target=swapchain_fbo))

        The output pass encodes sRGB on store when the renderer was made with ``srgb_target``
        (give it an sRGB target then), else in the shader.
        """
        if view.target is None:
            view = dataclasses.replace(view, target=self.out_fbo)
        self.last_targets = self.schedule.draw(prepared.frame, prepared.targets, view, self.options)
        self.last_frame = prepared.frame

    def read(self, target=None) -> np.ndarray:
        """The image in ``target`` (default :attr:`out_fbo`) as (h, w, 4) uint8 RGBA, top row first."""
        target = self.out_fbo if target is None else target
        with self.schedule.timed("readback"):
            data = target.read(components=4)
        w, h = target.size
        return np.frombuffer(data, np.uint8).reshape(h, w, 4)[::-1].copy()

    def textures(self) -> dict:
        """The textures generated for the last rendered frame (:func:`uwmr.render.textures.frame_textures`)."""
        from .textures import frame_textures
        return frame_textures(self)

    def release(self) -> None:
        self.release_footage()
        self.schedule.release()
        self.analysis.release()
        self.cache.release()
        self.out_fbo.release()
        self.out_tex.release()


def make_renderer(ctx, scene: Scene, live: bool = False, until: float | None = None) -> Renderer:
    """A :class:`Renderer` for ``scene``, told what its source is before any frame: the file's pose
    (``options.file_pose``), its orientation track up to ``until`` (the last video time rendered,
    :func:`~uwmr.render.orientation.moving_track`; with ``live``, a headset, the footage's estimate
    is left to the live worker, :mod:`uwmr.render.orientation_live`) and, when its frames hold both
    eyes of a stereo source (:func:`uwmr.video.source.needs_packed_source`), their packing.

    Warns (:class:`uwmr.errors.OverrideWarning`) when the software-renderer budget caps values given."""
    import warnings

    from ..errors import OverrideWarning
    from ..video.source import needs_packed_source, source_facts
    from .budget import capped
    renderer = Renderer(ctx, scene)
    layout, renderer.options.file_pose = source_facts(scene)
    renderer.options.orientation_track = moving_track(scene, live=live, until=until)   # a moving camera's
    if needs_packed_source(scene):
        renderer.options.packed_source = layout
    if scene.video.path:  # the estimates read the frames they need from the source themselves
        renderer.estimates.frames = SourceFrames(scene)
    changed = capped(scene, renderer.software)
    if changed:
        where = " on a software renderer" if scene.output.quality == "auto" else ""
        warnings.warn(OverrideWarning(
            f"{', '.join(changed)} under output.quality = \"{scene.output.quality}\"{where} "
            "(set output.quality=full to render as given)"), stacklevel=2)
    return renderer
