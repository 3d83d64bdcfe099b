"""``uwmr xr``: the OpenXR session and its frame loop.

Per frame (OpenXR 1.0 §10): ``xrWaitFrame`` gives the predicted display time; the video frame for
that time (:class:`~uwmr.xr.clock.VideoClock`); ``xrLocateViews`` each eye's pose and field of
view in a LOCAL space (the head's starting place, the 360° camera's); the controllers; each eye
drawn into its half of the swapchain image, the per-frame work once (:func:`~uwmr.render.eyes.draw_eyes`)
through the live pipeline (:class:`~uwmr.render.playback.Playback`: the video decoded ahead, the
upload and the light once per video frame, the light made on a worker, no wait for the GPU);
``xrEndFrame`` with one projection layer of two views. The session goes IDLE -> READY (begun) ->
SYNCHRONIZED -> VISIBLE -> FOCUSED, and on exit STOPPING (ended) -> IDLE -> EXITING.
"""

from __future__ import annotations

import collections
import ctypes
import signal
import time
from dataclasses import dataclass, field

from ..errors import UwmrError
from .runtime import SessionLostError, XrUnavailableError

#: Seconds to wait for the runtime to take the session through STOPPING to EXITING at the end.
EXIT_WAIT = 5.0
#: Frames whose timings a session without ``frames`` keeps (the last ones): a headset session runs
#: for hours at 90 Hz, and lists of every frame's timings grew by 17 KB a second (issue 30's soak).
TIMINGS_KEPT = 600
TIMINGS = ("prepare_s", "eyes_s", "frame_s", "display_times", "display_periods", "cpu_s")


@dataclass
class SessionResult:
    """What a session did: ``exit_code`` (0 done or the runtime's exit request, 130 Ctrl-C),
    the states it went through, frames rendered, and per-frame timings (s): of every frame when the
    session was given ``frames``, else of the last :data:`TIMINGS_KEPT`; ``missed`` is counted
    over the frames whose timings are kept."""

    exit_code: int = 0
    states: list = field(default_factory=list)
    frames: int = 0
    missed: int = 0
    runtime: str = ""
    binding: str = ""
    swapchain_format: int = 0
    view_size: tuple = (0, 0)
    accepted_profiles: list = field(default_factory=list)
    prepare_s: list = field(default_factory=list)
    eyes_s: list = field(default_factory=list)
    frame_s: list = field(default_factory=list)
    display_times: list = field(default_factory=list)   # ns, of the frames rendered
    display_periods: list = field(default_factory=list)  # ns, the runtime's predicted period each
    cpu_s: list = field(default_factory=list)     # the render thread's CPU time per frame (thread_time)
    pipeline: dict = field(default_factory=dict)  # the live pipeline's counters (Playback.stats)
    samples: list = field(default_factory=list)   # a soak run's (``seconds``): procinfo.soak_sample each second


def _import_xr():
    try:
        import xr
    except ImportError:
        raise XrUnavailableError("uwmr xr needs pyopenxr: pip install 'uwmr[xr]'") from None
    return xr


class Stop:
    """Ctrl-C during a session asks it to end cleanly (a second one interrupts at once)."""

    def __init__(self):
        self.requested = False
        self._previous = None

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True
        try:
            self._previous = signal.signal(signal.SIGINT, handler)
        except ValueError:  # not the main thread: Ctrl-C is the embedding program's
            self._previous = None
        return self

    def __exit__(self, *exc):
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)


def run_session(scene, runtime: str = "system", binding: str = "auto", frames=None, record=None,
                view_size=None, on_frame=None, on_state=None, on_warning=None, sound: bool = True,
                stop: Stop | None = None, profile=False, seconds=None) -> SessionResult:
    """Show ``scene`` in the headset until ``frames`` frames were rendered, the runtime asks to
    exit, or Ctrl-C.

    Parameters
    ----------
    scene : Scene
    runtime : str
        ``"system"`` (the active OpenXR runtime) or ``"simulated"`` (``make xr-runtime``'s Monado).
    binding : str
        ``auto``, ``egl``, ``glx`` or ``wgl`` (:mod:`uwmr.xr.bindings`).
    frames : int or None
        Frames to render (with a projection layer) before ending the session.
    record : path or None
        Folder for :class:`~uwmr.xr.record.Recorder`.
    view_size : (int, int) or None
        Per-eye image size instead of the runtime's recommended one (``uwmr bench --xr``).
    on_frame : callable or None
        ``on_frame(scene, t)`` before each frame: parameter changes streamed in (the window).
    on_state : callable or None
        ``on_state(name)`` on each session state change (e.g. ``"FOCUSED"``).
    on_warning : callable or None
        ``on_warning(message)`` for a one-line warning (no sound output).
    sound : bool
        Play the video's sound through the system output (:mod:`uwmr.xr.sound`).
    profile : bool or "alternate"
        Finish the GPU after the per-frame part and after the eyes (``uwmr bench --xr``'s split);
        ``"alternate"``: on even frames only (the odd ones run as a headset runs them); otherwise
        the loop never waits for the GPU (only ``record`` reads the eyes back).
    seconds : float or None
        End the session after this many seconds (a soak run), sampling resident memory, threads,
        open files, live GL objects and the pipeline's buffers every second into ``samples``.

    Raises
    ------
    XrUnavailableError, SessionLostError, UwmrError
        One line each.
    """
    from .bindings import check_gl_requirements, choose_binding, extensions_for, make_binding
    from .runtime import available_extensions, create_instance, get_system, use_runtime
    check_inputs(scene)  # the errors of `uwmr still`, before any runtime starts
    use_runtime(runtime)
    xr = _import_xr()
    extensions = available_extensions()
    binding = choose_binding(binding, extensions)
    instance, runtime_name = create_instance(extensions_for(binding))
    result = SessionResult(runtime=runtime_name, binding=binding)
    if frames is None:  # open-ended: the last frames' timings only
        for name in TIMINGS:
            setattr(result, name, collections.deque(maxlen=TIMINGS_KEPT))
    resources = []   # (release function) in creation order, undone in reverse
    try:
        system = get_system(instance, runtime_name)
        stereo = xr.ViewConfigurationType.PRIMARY_STEREO
        config_views = xr.enumerate_view_configuration_views(instance, system, stereo)
        w, h = view_size or (config_views[0].recommended_image_rect_width,
                             config_views[0].recommended_image_rect_height)
        result.view_size = (w, h)
        blend_modes = list(xr.enumerate_environment_blend_modes(instance, system, stereo))
        blend = xr.EnvironmentBlendMode.OPAQUE if xr.EnvironmentBlendMode.OPAQUE in blend_modes \
            else xr.EnvironmentBlendMode(blend_modes[0])
        gl = make_binding(binding)
        resources.append(gl.release)
        check_gl_requirements(instance, system, gl.ctx, runtime_name)
        session = xr.create_session(instance, xr.SessionCreateInfo(system_id=system, next=gl.pointer))
        resources.append(lambda: xr.destroy_session(session))
        space = xr.create_reference_space(session, xr.ReferenceSpaceCreateInfo(
            reference_space_type=xr.ReferenceSpaceType.LOCAL))
        resources.append(lambda: xr.destroy_space(space))
        from .actions import Controllers
        controllers = Controllers(instance, session)
        resources.append(controllers.destroy)
        result.accepted_profiles = list(controllers.accepted)
        from .swapchain import StereoSwapchain
        chain = StereoSwapchain(session, gl.ctx, w, h, xr.enumerate_swapchain_formats(session))
        resources.append(chain.destroy)
        result.swapchain_format = chain.format
        loop = FrameLoop(xr, instance, scene, gl.ctx, session, space, chain, controllers, blend, record,
                         on_frame)
        loop.on_state = on_state
        loop.on_warning = on_warning
        loop.sound_wanted = sound
        loop.profile = profile
        loop.seconds = seconds
        resources.append(loop.release)
        with (stop or Stop()) as stopper:
            loop.run(result, frames, stopper)
        # Once, at the end: counted every frame, it cost O(frames) a frame (23 ms after 10 min at 90 Hz).
        result.missed = missed_frames(list(result.display_times), list(result.display_periods))
        result.pipeline = loop.playback.stats()
    except xr.SessionLostError:
        raise SessionLostError(f"{runtime_name} lost the session (headset disconnected or the runtime "
                               "stopped)") from None
    except xr.XrException as exc:
        from ..errors import first_line
        raise UwmrError(f"{runtime_name}: {type(exc).__name__} ({first_line(exc)})") from None
    finally:
        for release in reversed(resources):
            try:
                release()
            except Exception:  # the runtime may already have torn down what it owns
                pass
        xr.destroy_instance(instance)
    return result


def missed_frames(display_times, periods) -> int:
    """Display refreshes that showed no new frame: between consecutive rendered frames, the
    refreshes of the display's nominal period (the shortest period the runtime predicted; Monado
    lengthens its prediction for a slow application) beyond the first."""
    if len(display_times) < 2 or not any(p > 0 for p in periods):
        return 0
    nominal = min(p for p in periods if p > 0)
    return int(sum(max(0, round((b - a) / nominal) - 1) for a, b in zip(display_times, display_times[1:])))


def check_inputs(scene) -> None:
    """Open the scene's video and read its models (one :class:`~uwmr.errors.InputError` line
    each, as for ``uwmr still``), so that a bad input is refused before the runtime starts."""
    from ..errors import InputError
    from ..model import load_model
    from ..video.source import open_video, source_layout
    open_video(scene, packed=source_layout(scene) != "mono").close()
    for i, obj in enumerate(scene.objects):
        try:
            load_model(scene.resolve(obj.model), textures=False)
        except InputError as exc:
            if getattr(scene, "source_file", None) is None:
                raise
            raise InputError(f"{scene.where(f'objects[{i}].model')}: {exc}") from None


class FrameLoop:
    """The event handling and frames of one session (see the module's description)."""

    def __init__(self, xr, instance, scene, ctx, session, space, chain, controllers, blend, record,
                 on_frame):
        from ..render.pipeline import make_renderer
        from ..render.playback import Playback
        from ..video.source import open_video, source_layout
        from .clock import VideoClock
        from .interaction import HandInteraction
        from .record import Recorder
        self.xr, self.instance, self.scene, self.ctx = xr, instance, scene, ctx
        self.session, self.space = session, space
        self.chain, self.controllers, self.blend, self.on_frame = chain, controllers, blend, on_frame
        self.layout = source_layout(scene)
        self.source = open_video(scene, packed=self.layout != "mono")
        from ..gl.count import GLObjectCounter
        self.gl_objects = GLObjectCounter(ctx)  # counts what is made from here on (a leak grows it)
        self.renderer = make_renderer(ctx, scene, live=True)   # a footage track: estimated on a worker
        self.hands = HandInteraction()
        self.renderer.options.pose_hook = self.hands.interaction.pose_hook
        self.playback = Playback(self.renderer, self.source)
        duration = 0.0 if self.source.is_still else float(self.source.duration)
        self.clock = VideoClock(scene.video.start, duration, scene.video.loop)
        self.recorder = Recorder(record) if record is not None else None
        self.running = False
        self.state = None

    def release(self) -> None:
        if self.sound is not None:
            self.sound.stop()
        self.playback.close()
        self.renderer.release()
        self.source.close()

    # -- events ------------------------------------------------------------------------------
    def poll(self, result) -> str | None:
        """Handle the queued events; 'exit' when the session is over, 'lost' when it was lost."""
        xr = self.xr
        while True:
            try:
                event = xr.poll_event(self.instance)
            except xr.EventUnavailable:
                return None
            kind = xr.StructureType(event.type)
            if kind == xr.StructureType.EVENT_DATA_INSTANCE_LOSS_PENDING:
                return "lost"
            if kind != xr.StructureType.EVENT_DATA_SESSION_STATE_CHANGED:
                continue
            e = ctypes.cast(ctypes.byref(event), ctypes.POINTER(xr.EventDataSessionStateChanged)).contents
            self.state = xr.SessionState(e.state)
            result.states.append(self.state.name)
            if self.on_state is not None:
                self.on_state(self.state.name)
            if self.state == xr.SessionState.READY:
                xr.begin_session(self.session, xr.SessionBeginInfo(
                    primary_view_configuration_type=xr.ViewConfigurationType.PRIMARY_STEREO))
                self.running = True
            elif self.state == xr.SessionState.STOPPING:
                xr.end_session(self.session)
                self.running = False
            elif self.state == xr.SessionState.LOSS_PENDING:
                return "lost"
            elif self.state == xr.SessionState.EXITING:
                return "exit"

    def run(self, result, frames, stopper) -> None:
        xr, seconds = self.xr, self.seconds
        deadline = None   # set once the session is asked to end
        start = next_sample = time.perf_counter()
        while True:
            what = self.poll(result)
            if what == "lost":
                raise xr.SessionLostError()
            if what == "exit":
                return
            elapsed = time.perf_counter() - start
            if seconds is not None and deadline is None and time.perf_counter() >= next_sample:
                self.sample(result, elapsed)
                next_sample = time.perf_counter() + 1.0
            if deadline is None and (stopper.requested or (frames is not None and result.frames >= frames)
                                     or (seconds is not None and elapsed >= seconds)):
                result.exit_code = 130 if stopper.requested else 0
                if not self.running:
                    return   # never begun: nothing to end
                xr.request_exit_session(self.session)  # -> STOPPING -> IDLE -> EXITING
                deadline = time.monotonic() + EXIT_WAIT
            if deadline is not None or not self.running:
                if deadline is not None and time.monotonic() > deadline:
                    return
                time.sleep(0.01)
                continue
            self.frame(result)

    def sample(self, result, elapsed: float) -> None:
        """One soak sample (:func:`uwmr.procinfo.soak_sample`) into ``result.samples``."""
        from ..procinfo import soak_sample
        video = self.scene.resolve(self.scene.video.path) if self.scene.video.path else None
        result.samples.append(soak_sample(elapsed, self.gl_objects, video, frames=result.frames,
                                          timings_kept=len(result.frame_s), **self.playback.counts()))

    def frame(self, result) -> None:
        xr = self.xr
        start, cpu = time.perf_counter(), time.thread_time()
        state = xr.wait_frame(self.session)
        xr.begin_frame(self.session)
        layers = []
        if state.should_render:
            layer = self._render(state, result)
            if layer is not None:
                layers = [ctypes.byref(layer)]
        xr.end_frame(self.session, xr.FrameEndInfo(display_time=state.predicted_display_time,
                                                   environment_blend_mode=self.blend, layers=layers))
        if layers:
            result.frames += 1
            result.frame_s.append(time.perf_counter() - start)
            result.cpu_s.append(time.thread_time() - cpu)

    def _render(self, state, result):
        from ..render.eyes import draw_eyes
        from .interaction import fish_positions, turned_hands
        from .views import EyeView
        xr = self.xr
        t_display = state.predicted_display_time
        view_state, views = xr.locate_views(self.session, xr.ViewLocateInfo(
            view_configuration_type=xr.ViewConfigurationType.PRIMARY_STEREO,
            display_time=t_display, space=self.space))
        if not view_state.view_state_flags & xr.VIEW_STATE_ORIENTATION_VALID_BIT:
            return None  # no head pose yet: nothing to draw this frame
        t = self.clock.video_time(t_display)
        if self.sound is None and self.sound_wanted:
            self._start_sound(t)
        if self.sound is not None:
            self.sound.sync(t)  # the sound on the shown video time (re-synced after the loop)
        if self.on_frame is not None:
            self.on_frame(self.scene, t)
        eyes = [EyeView.from_xr(v) for v in views]
        hands = self.controllers.read(self.space, t_display)
        if (shown := getattr(self.renderer.last_frame, "shown", None)) is not None:
            hands = turned_hands(hands, shown)  # a stabilised moving camera: the hands in the world
        positions = fish_positions(self.scene, t, lambda o: self.renderer.model_of(o).bounds,
                                   self.hands.interaction)
        for kind, hand, _ in self.hands.update(hands, t, positions, self.scene):
            if kind == "grab":
                self.controllers.pulse(hand)
        fbo = self.chain.acquire()
        try:
            times = draw_eyes(self.renderer, None, t, result.frames, eyes, fbo, self.chain.rects,
                              self.layout, playback=self.playback,
                              profile=self.profile is True or (self.profile == "alternate" and result.frames % 2 == 0))
            for message in self.playback.errors():  # a decode error: one line, the last frame stays
                (self.on_warning or (lambda m: None))(message)
            result.prepare_s.append(times["prepare_s"])
            result.eyes_s.append(times["eyes_s"])
            if self.recorder is not None:
                self.recorder.write([self.chain.read(k) for k in range(len(eyes))], t_display, t, eyes,
                                    hands)
        finally:
            self.chain.release_image()
        result.display_times.append(int(t_display))
        result.display_periods.append(int(state.predicted_display_period))
        pviews = (xr.CompositionLayerProjectionView * len(views))()
        for k, (v, rect) in enumerate(zip(views, self.chain.rects)):
            pv = pviews[k]
            pv.type = xr.StructureType.COMPOSITION_LAYER_PROJECTION_VIEW
            pv.pose, pv.fov = v.pose, v.fov
            pv.sub_image.swapchain = self.chain.handle
            pv.sub_image.image_rect.offset.x, pv.sub_image.image_rect.offset.y = rect.x, 0
            pv.sub_image.image_rect.extent.width = rect.width
            pv.sub_image.image_rect.extent.height = rect.height
        self._layer = xr.CompositionLayerProjection(space=self.space, views=pviews)
        self._pviews = pviews  # the layer points into it until xrEndFrame
        return self._layer

    on_state = on_warning = sound = seconds = None
    sound_wanted = profile = False

    def _start_sound(self, t: float) -> None:
        """The video's sound from the first frame's video time (none for a still or a silent video)."""
        from .sound import SoundPlayer, has_audio
        self.sound_wanted = False
        path = self.scene.resolve(self.scene.video.path)
        if self.source.is_still or not has_audio(path):
            return
        player = SoundPlayer(path, t, self.scene.video.loop, self.on_warning or (lambda m: None),
                             duration=float(self.source.duration))
        if player.start():
            self.sound = player
