"""The Underwater Toolkit window (paper §4, Figure 7): imgui-bundle (GLFW + OpenGL 3) with
moderngl drawing the preview into the window's own GL context."""

from __future__ import annotations

import collections
import statistics
import time

import numpy as np

from ..errors import GLUnavailableError, UwmrError
from ..procinfo import soak_sample
from ..scene import Scene

WINDOW_SIZE = (1600, 900)
#: Frame times kept without ``frames`` (the last ones): the window may stay open for hours.
TIMINGS_KEPT = 600


def _check_display() -> None:
    """Fail in one line when GLFW cannot start (no display), before hello_imgui's GLFW error
    callback prints a line of its own and asserts."""
    try:
        import glfw
    except ImportError:  # hello_imgui reports it then
        return
    reporting = glfw.ERROR_REPORTING
    glfw.ERROR_REPORTING = "ignore"
    try:
        if glfw.init():
            glfw.terminate()
            return
        _, why = glfw.get_error()
    finally:
        glfw.ERROR_REPORTING = reporting
    why = why.decode(errors="replace") if isinstance(why, bytes) else str(why)
    raise GLUnavailableError(f"could not open the window ({why}); a display (or Xvfb) and OpenGL "
                             "are needed")


def run(scene: Scene, scene_path=None, screenshot=None, frames: int | None = None, drop=(),
        export=None, preview_scale: float | None = None, seconds: float | None = None) -> dict:
    """Open the window on ``scene`` until it is closed (or for ``frames`` frames).

    ``screenshot``: save the whole window to this PNG at the end. ``drop``: paths handled as if
    dropped on the window after the first frame. ``export``: start an export to this MP4 after
    the first frame (to watch the window stay responsive). ``seconds``: close after this long (a
    soak run). Returns frame-time statistics (of every frame with ``frames``, else of the last
    :data:`TIMINGS_KEPT`) and, with ``seconds``, a :func:`uwmr.procinfo.soak_sample` every second
    (resident memory, threads, open files, the live GL objects of the window's context, the live
    pipeline's buffer and queues)."""
    import moderngl
    from imgui_bundle import hello_imgui, imgui

    from .debug import DebugViews
    from .estimate_views import track_words
    from .panel import Panel
    from .state import ViewerState

    kept = frames if frames is not None else TIMINGS_KEPT
    app = {"frame": 0, "times": collections.deque(maxlen=kept), "render": collections.deque(maxlen=kept),
           "error": None, "export_frames": 0, "memory": [],
           "start": time.perf_counter(), "next_sample": 0.0}

    def post_init():
        try:
            ctx = moderngl.create_context(require=430)
        except Exception as exc:
            app["error"] = GLUnavailableError(f"the window has no OpenGL 4.3 context ({exc})")
            hello_imgui.get_runner_params().app_shall_exit = True
            return
        try:
            from ..video.sound import open_any_output
            state = ViewerState(ctx, scene, scene_path, sound_output=open_any_output)
        except UwmrError as exc:
            app["error"] = exc
            hello_imgui.get_runner_params().app_shall_exit = True
            return
        if preview_scale is not None:
            state.preview_scale = preview_scale
        elif "llvmpipe" in ctx.info["GL_RENDERER"] or "softpipe" in ctx.info["GL_RENDERER"]:
            state.preview_scale = 0.5  # a software renderer: a quarter of the pixels to keep it live
        from ..gl.count import GLObjectCounter
        app["gl"] = GLObjectCounter(ctx)  # counts what is made from here on (a leak grows it)
        app.update(ctx=ctx, state=state, debug=DebugViews(ctx),
                   panel=Panel(state, ctx.info["GL_RENDERER"]))
        try:
            import glfw
            from imgui_bundle import glfw_utils
            glfw.set_drop_callback(glfw_utils.glfw_window_hello_imgui(), lambda _w, paths: state.drop(paths))
        except Exception as exc:  # no python glfw: the path field and the dialog still work
            state.error(f"drag and drop unavailable ({exc})")

    def gui():
        if "state" not in app:
            return
        state, panel, ctx = app["state"], app["panel"], app["ctx"]
        io = imgui.get_io()
        dt = io.delta_time if app["frame"] else 0.0
        state.step(dt)
        state.render()
        if panel.show_debug and state.renderer.last_frame is not None:
            app["debug"].update(state.renderer, track=state.track(), track_words=track_words(state))
        ctx.screen.use()  # the UI draws into the window again
        panel.frame_ms = dt * 1000.0
        panel.draw(app["debug"])
        app["frame"] += 1
        if app["frame"] > 2:
            app["times"].append(dt * 1000.0)
            app["render"].append(state.render_ms)
        if app["frame"] == 2:
            for p in drop:
                state.drop([str(p)])
            if export:
                state.start_export(export, duration=1.0)
        if state.export is not None and not state.export.finished:
            app["export_frames"] += 1
        elapsed = time.perf_counter() - app["start"]
        if seconds is not None and elapsed >= app["next_sample"]:  # a soak run
            counts = state.playback.counts() if state.playback is not None else {}
            video = state.scene.resolve(state.scene.video.path) if state.scene.video.path else None
            app["memory"].append(soak_sample(elapsed, app["gl"], video, frames=app["frame"],
                                             timings_kept=len(app["times"]), **counts))
            app["next_sample"] = elapsed + 1.0
        if (frames is not None and app["frame"] >= frames) or (seconds is not None and elapsed >= seconds):
            hello_imgui.get_runner_params().app_shall_exit = True

    def before_exit():
        if "state" in app:
            pb = app["state"].playback   # its counters per thread, for --stats-json
            app["pipeline"] = pb.stats() if pb is not None else {}
            app["debug"].release()
            app["state"].release()

    rp = hello_imgui.RunnerParams()
    rp.app_window_params.window_title = "uwmr - Underwater Toolkit"
    rp.app_window_params.window_geometry.size = WINDOW_SIZE
    # The panel draws its own full-window ImGui window; hello_imgui's default one would cover it.
    rp.imgui_window_params.default_imgui_window_type = hello_imgui.DefaultImGuiWindowType.no_default_window
    rp.callbacks.post_init = post_init
    rp.callbacks.show_gui = gui
    rp.callbacks.before_exit = before_exit
    rp.fps_idling.enable_idling = False  # the video plays: draw every frame
    rp.ini_folder_type = hello_imgui.IniFolderType.temp_folder  # no .ini in the user's folder
    rp.ini_filename = "uwmr-view.ini"
    _check_display()
    try:
        hello_imgui.run(rp)
    except Exception as exc:
        # A start-up error (a missing video or model) closes the window before its first frame;
        # hello_imgui's teardown screenshot then asserts. The saved error is the one to report.
        if app["error"] is not None:
            raise app["error"] from None
        raise GLUnavailableError(f"could not open the window ({exc}); a display (or Xvfb) and OpenGL "
                                 "are needed") from None
    if app["error"] is not None:
        raise app["error"]
    if screenshot is not None:
        from PIL import Image
        img = np.asarray(hello_imgui.final_app_window_screenshot())
        Image.fromarray(np.ascontiguousarray(img[..., :3])).save(screenshot)
    t = list(app["times"])
    return {"frames": app["frame"], "mean_frame_ms": statistics.fmean(t) if t else 0.0,
            "median_frame_ms": statistics.median(t) if t else 0.0,
            "max_frame_ms": max(t) if t else 0.0,
            "frame_ms": [round(v, 2) for v in t],
            "mean_render_ms": statistics.fmean(app["render"]) if app["render"] else 0.0,
            "export_frames": app["export_frames"],
            "pipeline": app.get("pipeline", {}),
            "memory": app["memory"],
            "errors": list(app["state"].errors) if "state" in app else []}
