"""The scripting API: build a scene, render a still or a video. The CLI is a thin layer over this.

Example
-------
>>> from uwmr import api
>>> scene = api.demo_scene()
>>> api.render_still(scene, "still.png", t=1.0)          # doctest: +SKIP
>>> api.render_video(scene, "out.mp4", duration=5.0)      # doctest: +SKIP
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from importlib import resources
from pathlib import Path

import numpy as np

from .errors import GLUnavailableError, InputError, ParameterError
from .scene import EQUIRECT_ASPECT, ObjectParams, Scene, apply_override, check_scene, load_scene

ASSETS = Path(str(resources.files("uwmr").joinpath("assets")))
DEMO_SCENE = ASSETS / "demo.toml"
DEFAULT_STILL_DURATION = 5.0
#: Refuse to start an output in a folder with less free space than this (a full disk is known
#: before rendering; running out during an export is caught too and leaves no half file).
MIN_FREE_BYTES = 20_000_000


def demo_scene() -> Scene:
    """The built-in demo scene (coral reef photo, four swimming fish)."""
    return load_scene(DEMO_SCENE)


def build_scene(scene_path=None, video=None, models=(), overrides=(), camera=None, size=None,
                mode=None, fps=None) -> Scene:
    """A scene from a file (or the demo), then ``--video``, ``--model``, ``--set`` and flags on top.

    With no scene file and no video, the built-in demo scene. With a video and no scene file, the
    demo's fish swim in that video unless models are given.
    """
    if scene_path is not None:
        scene = load_scene(scene_path, check=False)  # checked once the flags below are applied
    else:
        scene = demo_scene()
        scene.source_file = None  # built in: errors name the parameter, not the demo's file
        scene.given = {}  # nor did the user give the demo's values (no warnings about them)
        if video is not None or models:
            # The user's video and/or models replace the demo's; its fish stay only in a user's
            # video given without models.
            keep_fish = video is not None and not models
            scene.objects = [_demo_object(o) for o in scene.objects] if keep_fish else []
            scene.base_dir = Path.cwd() if video is not None else scene.base_dir
    if video is not None:
        # The scene file's video.layout (and eye) stay: the new video is packed as its own was.
        scene.video.path = str(Path(video).resolve())
        scene.given["video.path"] = "command line"
    added = []
    for m in models:
        scene.objects.append(placed_model(m, [0.0, 0.0, 0.0]))
        added.append(scene.objects[-1])
    for text in overrides:
        apply_override(scene, text, check=False)
    if camera:
        for key, value in camera.items():
            if value is not None:
                apply_override(scene, f"camera.{key}={value!r}", check=False)
    if mode is not None:
        apply_override(scene, f'lighting.mode="{mode}"', check=False)
    if size is not None:
        w, h = parse_size(size)
        apply_override(scene, f"output.width={w}", check=False)
        apply_override(scene, f"output.height={h}", check=False)
    elif scene.camera.projection == "equirect":
        _fit_equirect_size(scene)
    if fps is not None:
        apply_override(scene, f"output.fps={float(fps)!r}", check=False)
    _place_in_view(scene, added)
    return check_scene(scene)


def _place_in_view(scene: Scene, objects: list, distance: float = 2.0, spacing: float = 0.7) -> None:
    """Models added with ``--model``: in a row across the view, ``distance`` m along the camera's
    forward direction (the final camera, after --set and the view flags), unless --set gave their
    position."""
    from .render.camera import Camera

    mine = [o for o in objects if o.position == [0.0, 0.0, 0.0]]
    cam = Camera(scene.camera.yaw, scene.camera.pitch, scene.camera.fov)
    for i, o in enumerate(mine):
        p = cam.forward * distance + cam.right * spacing * (i - (len(mine) - 1) / 2)
        o.position = [round(float(v), 4) for v in p]


#: Longest side (m) of a model added with ``--model`` or the window's *Add model*.
ADDED_MODEL_FIT = 0.5


def placed_model(path, position) -> ObjectParams:
    """An object for a model the user adds: ``fit`` 0.5 m (its rest pose's longest side), centred
    on ``position``, turned side-on to a camera looking along -Z (its longest horizontal side along
    X; a model whose nose points along +Z is turned by 90° about Y). A model that fails to load
    raises its one-line InputError here."""
    from .render.model import load_model

    full = Path(path).resolve()
    b = load_model(full, textures=False).bounds
    ext = b[1] - b[0]
    rotation = [0.0, 90.0, 0.0] if ext[2] > ext[0] else [0.0, 0.0, 0.0]
    return ObjectParams(model=str(full), position=list(position), rotation=rotation, fit=ADDED_MODEL_FIT)


def _fit_equirect_size(scene: Scene) -> None:
    """An equirect output with no size given: the source's own size per eye (its pixels are kept)."""
    c, o = scene.camera, scene.output
    want = EQUIRECT_ASPECT[c.stereo]
    if o.width == want * o.height or not scene.video.path:
        return
    with open_video(scene) as source:
        w = source.width
    w -= w % 2
    o.height = w // 2 if c.stereo != "top-bottom" else w  # each eye 2:1 at the source's width
    o.width = want * o.height


def needs_packed_source(scene: Scene) -> bool:
    """A stereo equirect output from a stereo source: each eye's background from its own half."""
    return (scene.camera.projection == "equirect" and scene.camera.stereo != "mono"
            and scene.video.layout != "mono")


def _demo_object(obj: ObjectParams) -> ObjectParams:
    obj.model = str((ASSETS / obj.model).resolve())
    return obj


def parse_size(text: str) -> tuple:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    return w, h


def open_video(scene: Scene, packed: bool = False):
    """The scene's video as a :class:`uwmr.video.VideoSource` (checked now, before any output).

    ``packed``: the whole stereo-packed frame (both eyes) rather than ``video.eye``'s half."""
    from .video import VideoSource
    if not scene.video.path:
        raise ParameterError(f"{scene.where('video.path')}: the scene has no video; pass --video or set "
                             "video.path")
    try:
        if packed:
            return VideoSource(scene.resolve(scene.video.path), layout="mono", loop=scene.video.loop,
                               require_equirect=False)
        return VideoSource(scene.resolve(scene.video.path), layout=scene.video.layout,
                           eye=scene.video.eye, loop=scene.video.loop)
    except InputError as exc:
        if scene.source_file is None or scene.given.get("video.path") == "command line":
            raise  # the message names the video, which the scene file did not
        raise InputError(f"{scene.where('video.path')}: {exc}") from None


def make_renderer(ctx, scene: Scene):
    """A :class:`Renderer` for ``scene`` (told when its frames hold both eyes of a stereo source).

    Warns (:class:`uwmr.errors.OverrideWarning`) when the software-renderer budget caps values the
    user gave."""
    import warnings

    from .errors import OverrideWarning
    from .render.budget import capped
    from .render.pipeline import Renderer
    renderer = Renderer(ctx, scene)
    if needs_packed_source(scene):
        renderer.options.packed_source = scene.video.layout
    changed = capped(scene, renderer.software)
    if changed:
        where = " on a software renderer" if scene.output.quality == "auto" else ""
        warnings.warn(OverrideWarning(
            f"{', '.join(changed)} under output.quality = \"{scene.output.quality}\"{where} "
            "(set output.quality=full to render as given)"), stacklevel=2)
    return renderer


def _context():
    from .render.context import create_context
    return create_context()


def check_output(path, suffixes) -> Path:
    """Check an output path before any work: known suffix, existing writable folder, not a folder."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{path}: output must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected an output file name")
    folder = path.resolve().parent
    if not folder.is_dir():
        raise InputError(f"{path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{path}: the folder {folder} is not writable")
    import shutil
    free = shutil.disk_usage(folder).free
    if free < MIN_FREE_BYTES:
        raise InputError(f"{path}: only {free / 1e6:.1f} MB free in {folder}; at least "
                         f"{MIN_FREE_BYTES / 1e6:.0f} MB are needed to write an output")
    return path


def check_time(scene: Scene, source, t: float, flag: str = "--time") -> None:
    """Refuse a frame time past the end of the video (a still has every time: waves and fish move)."""
    if source.is_still or source.duration <= 0:
        return
    if scene.video.start + t >= source.duration:
        start = f" (after video.start = {scene.video.start:g} s)" if scene.video.start else ""
        raise ParameterError(f"{flag} {t:g}{start}: past the end of {source.path}, which is "
                             f"{source.duration:.2f} s long")


def frame_times(scene: Scene, source, frames=None, duration=None) -> list:
    """Output frame times: ``frames`` or ``duration`` at ``output.fps``, else the video's length."""
    fps = scene.output.fps
    if frames is None:
        if duration is None:
            duration = DEFAULT_STILL_DURATION if source.is_still else source.duration - scene.video.start
        frames = max(1, int(round(duration * fps)))
    if frames < 1:
        raise ParameterError(f"--frames {frames}: expected at least 1")
    return [scene.video.start + i / fps for i in range(frames)]


def _render_one(scene: Scene, t: float, ctx=None, textures: bool = False):
    """One frame at ``scene.video.start + t``: (RGBA image, the frame's textures or None)."""
    # A headset eye of a stereo source (camera.fov_angles) is drawn as `uwmr xr` draws it: the whole
    # packed frame uploaded, the light from its left eye, the background from video.eye's half.
    headset_eye = (any(scene.camera.fov_angles) and scene.video.layout != "mono"
                   and scene.camera.projection == "perspective" and scene.camera.stereo == "mono")
    with open_video(scene, packed=needs_packed_source(scene) or headset_eye) as source:
        check_time(scene, source, t)
        ctx = ctx or _context()
        with _gl_errors():
            renderer = make_renderer(ctx, scene)
        try:
            with _gl_errors():
                t = scene.video.start + t
                if headset_eye:
                    from .xr.eyes import draw_eye
                    image = draw_eye(renderer, source.frame_at(t), t, scene.video.layout,
                                     ("left", "right").index(scene.video.eye))
                else:
                    image = renderer.render(source.frame_at(t), t)
                return image, (renderer.textures() if textures else None)
        finally:
            renderer.release()


def render_still(scene: Scene, out, t: float = 0.0, ctx=None) -> np.ndarray:
    """Render one frame at time ``t`` to a PNG (written atomically); returns the RGBA array."""
    from PIL import Image

    out = check_output(out, (".png",)) if out is not None else None
    image, _ = _render_one(scene, t, ctx)
    if out is not None:
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".part.png", dir=out.resolve().parent)
        os.close(fd)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; the result is an ordinary file
        try:
            Image.fromarray(image[..., :3]).save(tmp, format="PNG")
            os.replace(tmp, out)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return image


def _preview(name: str, a: np.ndarray) -> np.ndarray:
    """An 8-bit preview of texture ``name`` (linear colours tone-mapped, maps normalised)."""
    from .analysis.color import linear_to_srgb
    if name in ("ibl_radiance", "fog"):
        rgb = linear_to_srgb(np.clip(a / (1.0 + a) if name == "ibl_radiance" else a, 0.0, 1.0))
        return (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8)
    if name == "water_height":
        span = float(np.ptp(a)) or 1.0
        return ((a - a.min()) / span * 255 + 0.5).astype(np.uint8)
    if name == "water_normal":
        return ((a * 0.5 + 0.5).clip(0, 1) * 255 + 0.5).astype(np.uint8)
    return (np.sqrt(np.clip(a / 4.0, 0, 1)) * 255 + 0.5).astype(np.uint8)  # caustics: 4 = white


#: Names that are files, not the folder write_textures makes (``-o t.png`` is a mistake).
FILE_SUFFIXES = {".png", ".jpg", ".jpeg", ".npy", ".npz", ".json", ".exr", ".hdr", ".tif", ".tiff",
                 ".mp4", ".toml"}


def write_textures(scene: Scene, out_dir, t: float = 0.0, ctx=None) -> dict:
    """Write the textures generated for the frame at ``t`` to ``out_dir`` (created if missing).

    Each texture ``NAME`` becomes ``NAME.npy`` (float32) and ``NAME.png`` (a preview); the sun is
    ``sun.json``. Files are written under temporary names and renamed, so none is ever half-written.
    Returns ``{file name: path}``.
    """
    import json

    from PIL import Image

    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir}: exists and is not a folder")
    if not out_dir.exists() and out_dir.suffix.lower() in FILE_SUFFIXES:
        raise InputError(f"{out_dir}: looks like a file name; the textures are several files written "
                         f"into a folder, e.g. -o {out_dir.with_suffix('')}")
    if not out_dir.resolve().parent.is_dir():
        raise InputError(f"{out_dir}: the folder {out_dir.resolve().parent} does not exist")
    _, textures = _render_one(scene, t, ctx, textures=True)
    out_dir.mkdir(exist_ok=True)
    if not os.access(out_dir, os.W_OK):
        raise InputError(f"{out_dir}: the folder is not writable")
    written = {}

    def put(path: Path, write) -> None:
        tmp = path.with_name(f".{path.name}.part")
        try:
            write(tmp)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                tmp.unlink()
        written[path.name] = path

    for name, a in textures.items():
        if name == "sun":
            put(out_dir / "sun.json", lambda p, a=a: p.write_text(json.dumps(a, indent=2) + "\n"))
            continue
        def save_npy(p, a=a):
            with open(p, "wb") as f:
                np.save(f, a)
        put(out_dir / f"{name}.npy", save_npy)
        put(out_dir / f"{name}.png", lambda p, n=name, a=a: Image.fromarray(_preview(n, a)).save(p, format="PNG"))
    return written


def encoder_options(scene: Scene) -> dict:
    """The encoder settings of a render (``output.crf``, ``output.preset``) as VideoWriter options."""
    return {"crf": scene.output.crf, "preset": scene.output.preset}


def _writer_options(spherical, audio, start) -> dict:
    """VideoWriter options for 360° metadata and the source's audio (from the render's start)."""
    opts = {}
    if spherical is not None:
        opts["spherical"] = spherical
    if audio is not None:
        opts["audio_from"] = audio
        if start:
            opts["audio_start"] = start
    return opts


def render_video(scene: Scene, out, frames=None, duration=None, progress=None, ctx=None, *,
                 workers=None, cluster=None, **chunked) -> Path:
    """Render the scene to an H.264 MP4 (temporary file renamed into place when complete).

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(done, total)`` after each frame.
    workers : int, optional
        Split the render into time chunks over a local Ray runtime with this many workers
        (needs ``uwmr[cluster]``); the frames are those of one process.
    cluster : str, optional
        Split it over the existing Ray cluster at this address instead.
    **chunked
        ``chunk_frames``, ``ship_inputs``, ``gpus_per_worker``, ``chunk_progress``: see
        :func:`uwmr.distributed.render_chunked`.
    """
    if workers is not None or cluster is not None or chunked:
        from .distributed import render_chunked
        return render_chunked(scene, out, frames, duration, progress, workers=workers, cluster=cluster,
                              **chunked)
    from .video import FramePrefetcher, VideoWriter

    out = check_output(out, (".mp4",))
    with open_video(scene, packed=needs_packed_source(scene)) as source:
        times = frame_times(scene, source, frames, duration)
        ctx = ctx or _context()
        with _gl_errors():
            renderer = make_renderer(ctx, scene)
        if not source.is_still and renderer.options.packed_source is None:
            source.decode_width = renderer.needed_source_width(source.width)
        prefetch = FramePrefetcher(source, times)
        c = scene.camera
        spherical = c.stereo if c.projection == "equirect" else None
        audio = None if source.is_still or not source.has_audio else source.path
        try:
            with VideoWriter(out, scene.output.width, scene.output.height, scene.output.fps,
                             **_writer_options(spherical, audio, scene.video.start),
                             **encoder_options(scene)) as writer:
                for i, (t, image) in enumerate(prefetch):
                    # A still is uploaded once; the renderer keeps its texture.
                    with _gl_errors():
                        frame = renderer.render(image if i == 0 or not source.is_still else None, t, i)
                    writer.write(frame)
                    if progress:
                        progress(i + 1, len(times))
        except OSError as exc:  # the disk filled up, the folder went away: the temp file is gone
            raise InputError(f"{out}: could not be written ({exc.strerror or exc}); nothing was written") from None
        finally:
            prefetch.close()
            renderer.release()
    return out


@contextmanager
def _gl_errors():
    """A GL failure mid-render (a lost context, a driver error) as one clear line."""
    import moderngl
    try:
        yield
    except moderngl.Error as exc:
        raise GLUnavailableError(f"OpenGL failed while rendering ({exc}); the GPU driver or Mesa "
                                 "may have reset: check the driver, or run on Mesa's llvmpipe "
                                 "(libegl1 libegl-mesa0 libgl1-mesa-dri)") from None
