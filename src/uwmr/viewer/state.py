"""The toolkit's state and actions, without any UI: the window's panel calls these, and so do the
tests (the panel's own actions). One scene (the same schema and TOML file as ``uwmr render``), the
video, the renderer drawing into the window's GL context, playback, selection, errors, export."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from ..errors import UwmrError
from ..interaction import Interaction
from ..model import MODEL_EXTENSIONS
from ..render.camera import Camera
from ..render.orientation import turn_camera
from ..render.pipeline import Renderer
from ..scene import SECTIONS, ObjectParams, Scene, check_scene, coerce, load_scene, relocated, save_scene
from ..video import STILL_EXTENSIONS, VIDEO_EXTENSIONS, VideoSource
from .export import ExportJob

#: Parameters whose change reopens the video.
VIDEO_KEYS = {"video.path", "video.layout", "video.eye"}


class ViewerState:
    """Everything the window shows and changes.

    Parameters
    ----------
    ctx : moderngl.Context
        The window's context (or a standalone one in tests).
    scene : Scene
        The scene to start from; its video is opened now (an ``InputError`` for a bad one).
    """

    def __init__(self, ctx, scene: Scene, scene_path=None, sound_output=None):
        self.ctx = ctx
        #: ``output(rate, clock)`` for the video's sound (uwmr.video.sound; the window passes the
        #: system's), or None: silent. ``sound_clock``: its clock (tests run it fast).
        self.sound_output = sound_output
        self.sound_clock = time.monotonic
        self.sound = None
        self._silent = set()  # videos without sound, or with no output to play it
        self.scene = scene
        self.scene_path = Path(scene_path) if scene_path else None
        self.errors: list[str] = []
        self.status = ""
        self.t = scene.video.start
        self.playing = True
        self.speed = 1.0
        self.selected = 0 if scene.objects else None
        self.export: ExportJob | None = None
        #: A headset session started from the panel (uwmr.viewer.headset), or None.
        self.headset = None
        self.interaction = Interaction()
        self.render_ms = 0.0
        #: Preview resolution relative to ``output.width/height`` (a software renderer is slow).
        self.preview_scale = 1.0
        self.source = self._open(scene)
        self.renderer = self._new_renderer(scene)
        #: The live pipeline (uwmr.render.playback): made again when the video or renderer changes.
        self.playback = None
        #: The video's orientation track, (N, 4) [t, yaw, pitch, roll] degrees, where one is known.
        self.orientation_track = None
        self._try(self._follow_track, scene)

    def _follow_track(self, scene) -> None:
        """Level each frame with the video's moving orientation track, if it has one (issue 32);
        the footage's estimate is made live by the pipeline's worker (``Playback.orientation``)."""
        from ..render.orientation import moving_track
        track = self.renderer.options.orientation_track = moving_track(scene, self.source, live=True)
        self.orientation_track = None if track is None else np.asarray(track.rows(), float)

    def track(self) -> np.ndarray:
        """The (N, 4) track the window plots (:func:`uwmr.viewer.estimate_views.shown_track`)."""
        from .estimate_views import shown_track
        return shown_track(self)

    def _new_renderer(self, scene):
        # The panel shows out_tex through ImGui, which must not sRGB-decode it: a plain RGBA8
        # target, encoded in the shader (the same bytes as an export's, within a level).
        renderer = Renderer(self.ctx, scene, srgb_target=False)
        renderer.options.pose_hook = self.interaction.pose_hook
        renderer.options.file_pose = self.source.pose  # the file's own orientation, if it has one
        if scene.video.path:   # the estimates read their frames from the source (as make_renderer's)
            from ..estimators.scheduler import SourceFrames
            renderer.estimates.frames = SourceFrames(scene)
        return renderer

    # -- messages ----------------------------------------------------------------------------
    def error(self, message: str) -> None:
        """Show ``message`` in the window (the newest first; the window keeps running)."""
        self.errors.insert(0, message)
        del self.errors[8:]
        self.status = message

    def _try(self, fn, *args) -> bool:
        try:
            fn(*args)
            return True
        except UwmrError as exc:
            self.error(str(exc))
            return False

    # -- video -------------------------------------------------------------------------------
    @staticmethod
    def _open(scene: Scene) -> VideoSource:
        from ..video.source import open_video
        return open_video(scene)

    def load_video(self, path) -> bool:
        """Play ``path`` (video or image) instead; on a bad file the old video stays."""
        def load():
            trial = self.scene.copy()
            trial.video.path = str(Path(path).resolve())
            source = self._open(trial)
            source.frame_at(0.0)  # decode one frame now: a broken file fails here, not mid-play
            self._stop_playback()
            self.source.close()
            self.source, self.scene.video.path = source, trial.video.path
            self.renderer.options.file_pose = source.pose
            self._follow_track(self.scene)
            self.t = self.scene.video.start
            self.status = f"playing {Path(path).name}"
        return self._try(load)

    @property
    def duration(self) -> float:
        return 0.0 if self.source.is_still else float(self.source.duration)

    def seek(self, t: float) -> None:
        self.t = min(max(float(t), 0.0), self.duration) if self.duration else 0.0
        if self.playback is not None:
            self.playback.seek(self.t)  # the decoder's buffer flushed; the shown frame stays till then

    def step(self, dt: float) -> None:
        """Advance playback by ``dt`` wall seconds (times the speed) when playing."""
        if not self.playing:
            return
        t = self.t + dt * self.speed
        d = self.duration
        if d and t > d:
            t = (t % d) if self.scene.video.loop else d
            if not self.scene.video.loop:
                self.playing = False
        self.t = t if d else self.t + dt * self.speed  # stills: time still drives waves and fish

    # -- parameters --------------------------------------------------------------------------
    def get(self, key: str):
        section, name = key.split(".")
        return getattr(getattr(self.scene, section), name)

    def set(self, key: str, value) -> bool:
        """Set ``section.key`` (checked against the schema); the next frame shows it."""
        section, name = key.split(".")
        if section not in SECTIONS:
            self.error(f"{key}: unknown section")
            return False
        old = getattr(getattr(self.scene, section), name)
        try:
            v = coerce(SECTIONS[section], name, value, key)
            if section == "output" and name in ("width", "height") and v % 2:
                v += 1  # a slider's odd value: the next even size (H.264 needs even sizes)
            setattr(getattr(self.scene, section), name, v)
            check_scene(self.scene)  # the checks across fields, as for a scene file or --set
        except UwmrError as exc:
            setattr(getattr(self.scene, section), name, old)
            self.error(str(exc))
            return False
        if self.headset is not None:
            self.headset.send(key, v)
        if key in VIDEO_KEYS and v != old:
            try:
                source = self._open(self.scene)
                source.frame_at(0.0)
            except UwmrError as exc:
                setattr(getattr(self.scene, section), name, old)
                self.error(str(exc))
                return False
            self._stop_playback()
            self.source.close()
            self.source = source
        return True

    def set_object(self, index: int, name: str, value) -> bool:
        obj = self.scene.objects[index]
        old = getattr(obj, name)
        try:
            setattr(obj, name, coerce(ObjectParams, name, value, f"objects.{index}.{name}"))
            if name == "clip":
                self.renderer.clip_of(index)  # a clip the model does not have is refused now
            if self.headset is not None:
                self.headset.send(f"objects.{index}.{name}", getattr(obj, name))
            return True
        except UwmrError as exc:
            setattr(obj, name, old)
            self.error(str(exc))
            return False

    def clip_names(self, index: int) -> list:
        """The animation clips of object ``index``'s model (empty for a static model)."""
        try:
            return self.renderer.model_of(self.scene.objects[index]).clip_names
        except UwmrError:
            return []

    def clip_status(self, index: int) -> str:
        """What object ``index`` plays at the current time: "NAME 0.42 / 2.29 s", or "rest pose"."""
        names = self.clip_names(index)
        if not names:
            return "static model (no clips)"
        try:
            clip = self.renderer.clip_of(index)
        except UwmrError as exc:
            return str(exc)
        if clip is None:
            return "rest pose"
        rig = self.renderer.model_of(self.scene.objects[index]).rig
        return (f"{names[clip]}  {self.renderer.clip_time(index, self.t) - rig.clips[clip].start:.2f} / "
                f"{rig.clips[clip].duration:.2f} s")

    # -- objects -----------------------------------------------------------------------------
    def add_model(self, path) -> bool:
        """Add ``path`` 0.5 m long and side-on (:func:`uwmr.api.placed_model`), 2 m in front of the
        camera: right of the models already in view, a gap from their boxes, or in the middle when
        there is no room (:func:`uwmr.placement.arrange`, as ``--model`` places them)."""
        def add():
            from ..api import placed_model
            from ..model import load_model
            from ..placement import arrange, fits_in_view, image_right_edge

            obj = placed_model(path, [0.0, 0.0, 0.0])  # a broken file fails here
            cam = self.camera()
            shown = [o for o in self.scene.objects if o.visible and o.animation == "none"]
            edge = image_right_edge(shown, [self.renderer.model_of(o) for o in shown], cam)
            model = load_model(Path(obj.model), textures=False)
            end = arrange([obj], [model], cam, start=edge)
            if edge is not None and not fits_in_view(end, cam):
                arrange([obj], [model], cam)  # no room beside them: in the middle
            self.scene.objects.append(obj)
            self.selected = len(self.scene.objects) - 1
            self.status = f"added {Path(path).name}"
        return self._try(add)

    def remove_object(self, index: int) -> None:
        if 0 <= index < len(self.scene.objects):
            del self.scene.objects[index]
            n = len(self.scene.objects)
            self.selected = None if n == 0 else min(self.selected or 0, n - 1)

    def drop(self, paths) -> None:
        """Files dropped on the window: videos and images play, models are added, scenes load."""
        for p in paths:
            suffix = Path(p).suffix.lower()
            if suffix in VIDEO_EXTENSIONS | STILL_EXTENSIONS:
                self.load_video(p)
            elif suffix in MODEL_EXTENSIONS:
                self.add_model(p)
            elif suffix == ".toml":
                self.load_preset(p)
            else:
                known = sorted(VIDEO_EXTENSIONS | STILL_EXTENSIONS | MODEL_EXTENSIONS | {".toml"})
                self.error(f"{p}: not a video, image, model or scene file ({' '.join(known)})")

    # -- presets -----------------------------------------------------------------------------
    def save_preset(self, path) -> bool:
        """Save the scene as TOML, the file ``uwmr render`` and ``uwmr still`` read."""
        def save():
            p = Path(path)
            if not p.resolve().parent.is_dir():
                raise UwmrError(f"{p}: the folder {p.resolve().parent} does not exist")
            scene = self.scene.copy()
            scene.video.start = self.t if self.source.is_still else scene.video.start
            save_scene(scene, p)
            self.scene_path = p
            self.status = f"saved {p}"
        return self._try(save)

    def load_preset(self, path) -> bool:
        def load():
            scene = load_scene(path)
            source = self._open(scene)
            source.frame_at(0.0)
            self._stop_playback()
            self.source.close()
            self.renderer.release()
            self.scene, self.source, self.scene_path = scene, source, Path(path)
            self.renderer = self._new_renderer(scene)
            self.t = scene.video.start
            self.selected = 0 if scene.objects else None
            self.status = f"loaded {Path(path).name}"
        return self._try(load)

    # -- view --------------------------------------------------------------------------------
    def camera(self) -> Camera:
        """The view's camera in the world: turned by the shown frame's S where a moving camera is
        stabilised (``video.stabilize``, render/orientation.py), so clicks pick and feed in the world."""
        c = self.scene.camera
        cam = Camera(c.yaw, c.pitch, c.fov, self.scene.output.width / self.scene.output.height)
        shown = getattr(self.renderer.last_frame, "shown", None)
        return cam if shown is None else turn_camera(cam, shown)

    def look(self, dx: float, dy: float) -> None:
        """Drag by (dx, dy) shares of the preview's height: the view turns with the drag."""
        c = self.scene.camera
        c.yaw = ((c.yaw - dx * c.fov) + 180.0) % 360.0 - 180.0
        c.pitch = float(np.clip(c.pitch + dy * c.fov, -89.0, 89.0))

    def zoom(self, wheel: float) -> None:
        c = self.scene.camera
        c.fov = float(np.clip(c.fov * math.pow(0.92, wheel), 10.0, 150.0))

    def ray(self, ndc_x: float, ndc_y: float) -> np.ndarray:
        cam = self.camera()
        tx, ty = cam.tan_half()
        d = cam.forward + ndc_x * tx * cam.right + ndc_y * ty * cam.up
        return d / np.linalg.norm(d)

    def drop_food(self, ndc_x: float, ndc_y: float, distance: float = 2.5) -> None:
        """Food where the user clicked, ``distance`` m into the water: the fish turn to it."""
        self.interaction.drop_food(self.ray(ndc_x, ndc_y) * distance, self.t)
        self.status = "food dropped"

    def pick(self, ndc_x: float, ndc_y: float, radius: float = 0.12):
        """The object whose posed mesh (as drawn this frame, skinned and undulated) comes nearest
        to the click, within ``radius`` in NDC, or ``None``."""
        cam = self.camera()
        vp = cam.view_proj()
        best, best_d = None, radius
        for draw_index, draw in enumerate(self.renderer.draws(self.t)):
            pts = np.concatenate(self.renderer.posed_vertices(draw))
            h = np.concatenate([pts, np.ones((len(pts), 1))], axis=1) @ vp.T
            h = h[h[:, 3] > 1e-6]
            if not len(h):
                continue
            d = float(np.min(np.hypot(h[:, 0] / h[:, 3] - ndc_x, h[:, 1] / h[:, 3] - ndc_y)))
            if d < best_d:
                best, best_d = draw_index, d
        if best is None:
            return None
        visible = [i for i, o in enumerate(self.scene.objects) if o.visible]
        return visible[best]

    def grab(self, ndc_x: float, ndc_y: float) -> bool:
        i = self.pick(ndc_x, ndc_y)
        if i is None:
            return False
        self.selected = i
        dist = float(np.linalg.norm(self.scene.objects[i].position))
        self.interaction.grabbed = (i, max(dist, 0.3))
        return True

    def drag_grabbed(self, ndc_x: float, ndc_y: float) -> None:
        if self.interaction.grabbed is None:
            return
        i, dist = self.interaction.grabbed
        self.scene.objects[i].position = (self.ray(ndc_x, ndc_y) * dist).tolist()

    def release_grab(self) -> None:
        self.interaction.grabbed = None

    # -- frames ------------------------------------------------------------------------------
    def _sync_sound(self) -> None:
        """The video's sound on the shown time :attr:`t` (started with the video; re-synced on a
        seek, the loop, a pause)."""
        if self.sound_output is None or self.source.is_still:
            return
        path = self.scene.resolve(self.scene.video.path)
        if self.sound is not None and (self.sound.path != str(path) or not self.playing):
            self.sound.stop()
            self.sound = None
        if self.sound is None and self.playing:
            from ..video.sound import SoundPlayer, has_audio
            if path in self._silent:
                return
            self._silent.add(path)
            if not has_audio(path):
                return
            player = SoundPlayer(path, self.t, self.scene.video.loop, self.error, self.sound_output,
                                 duration=self.duration, clock=self.sound_clock)
            if not player.start():
                return
            self._silent.discard(path)
            self.sound = player
        if self.sound is not None:
            self.sound.sync(self.t)

    def _stop_playback(self) -> None:
        """Stop the pipeline's threads (its decoder owns the source, and the sound) before the
        source or the renderer goes."""
        if self.sound is not None:
            self.sound.stop()
            self.sound = None
        if self.playback is not None:
            self.playback.close()
            self.playback = None

    def _pipeline(self):
        """The live pipeline over the current video and renderer (made again when either changes)."""
        p = self.playback
        if p is None or p.decoder.source is not self.source or p.renderer is not self.renderer:
            if p is not None:
                p.close()
            from ..render.playback import Playback
            self.playback = Playback(self.renderer, self.source)
        return self.playback

    def render(self, readback: bool = False):
        """Render the frame at :attr:`t` into ``renderer.out_tex`` (and return it as RGBA with
        ``readback``) through the live pipeline: the video decoded ahead, the upload and the light
        once per video frame (the light on a worker, up to one video frame behind), no wait for the
        GPU unless ``readback``. Errors from the scene (a model that fails to load) and a decode
        error (one line; the last good frame stays) are shown, not raised."""
        start = time.perf_counter()
        try:
            w, h = self.scene.output.width, self.scene.output.height
            s = self.preview_scale
            self.renderer.options.size_override = None if s == 1.0 else (
                max(2, round(w * s / 2) * 2), max(2, round(h * s / 2) * 2))
            self._sync_sound()   # at the time the step gave, before this frame's work
            playback = self._pipeline()
            prepared = playback.frame(self.t)
            self.renderer.draw(prepared, self.renderer.scene_view(prepared.frame.scene))
            out = self.renderer.read() if readback else None
            for message in playback.errors():
                self.error(message)
        except UwmrError as exc:
            self.error(str(exc))
            out = None
        self.render_ms = (time.perf_counter() - start) * 1000.0
        return out

    # -- export ------------------------------------------------------------------------------
    def start_export(self, path, duration: float | None = None) -> bool:
        """Render the current scene to ``path`` in a child process (the window keeps running)."""
        if self.export is not None and not self.export.finished:
            self.error("an export is already running")
            return False
        from ..api import check_output
        if not self._try(check_output, path, (".mp4",)):
            return False
        scene = relocated(self.scene, Path(path).resolve().parent)
        self.export = ExportJob(scene, path, duration)
        self.status = f"exporting {path}"
        return True

    # -- headset -----------------------------------------------------------------------------
    def start_headset(self, runtime: str = "system", extra_args=()) -> bool:
        """Show the current scene in a headset (``uwmr xr`` in a child process); the window keeps
        its preview and every parameter changed here is streamed to the session."""
        from .headset import HeadsetJob
        if self.headset is not None and not self.headset.finished:
            self.error("a headset session is already running")
            return False
        self.headset = HeadsetJob(self.scene, runtime, extra_args)
        self.status = "starting the headset session"
        return True

    def stop_headset(self) -> None:
        if self.headset is not None:
            self.headset.stop()

    def release(self) -> None:
        if self.headset is not None and not self.headset.finished:
            self.headset.stop()
            self.headset.wait(10.0)
        if self.export is not None and not self.export.finished:
            self.export.cancel()  # the child removes its partial file
            self.export.wait(10.0)
        self._stop_playback()
        self.renderer.release()
        self.source.close()
