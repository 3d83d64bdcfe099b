"""The scripting API: build a scene, render a still or a video. The CLI is a thin layer over this.

Example
-------
>>> from uwmr import api
>>> scene = api.demo_scene()
>>> api.render_still(scene, "still.png", t=1.0)          # doctest: +SKIP
>>> api.render_video(scene, "out.mp4", duration=5.0)      # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
from importlib import resources
from pathlib import Path

import numpy as np

from .atomic import write_atomically
from .errors import InputError, ParameterError
from .export import check_output, encoder_options, encoding_for, export_frames, frame_times, writer_options
from .gl.context import gl_errors
from .scene import EQUIRECT_ASPECT, ObjectParams, Scene, apply_override, check_scene, load_scene

#: What the API gives of the modules that open a source and make a renderer, imported when first
#: used (PEP 562): a command refused on its arguments never pays for the decoder's and the
#: renderer's imports (av; GL and the analysis).
LAZY = {"open_video": "uwmr.video.source", "needs_packed_source": "uwmr.video.source",
        "make_renderer": "uwmr.render.pipeline"}

ASSETS = Path(str(resources.files("uwmr").joinpath("assets")))
DEMO_SCENE = ASSETS / "demo.toml"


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
            if video is not None:  # the user's video is packed as its own metadata or aspect say
                scene.video.layout = "auto"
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


def _place_in_view(scene: Scene, objects: list, distance: float = 2.0) -> None:
    """Models added with ``--model``: side by side across the view by their fitted boxes, a gap
    apart, ``distance`` m along the camera's forward direction (the final camera, after --set and
    the view flags; :func:`uwmr.placement.arrange`), unless --set gave their position."""
    from .model import load_model
    from .placement import arrange

    mine = [o for o in objects if o.position == [0.0, 0.0, 0.0]]
    if mine:
        cam = view_camera(scene)
        models = [load_model(Path(o.model), textures=False) for o in mine]
        arrange(mine, models, cam, distance, tan_half_width=_row_width(scene, cam))


def view_camera(scene: Scene):
    """The scene's camera (its aspect; an equirect frame's forward view, 2:1)."""
    from .render.camera import Camera
    c, o = scene.camera, scene.output
    aspect = 2.0 if c.projection == "equirect" else o.width / o.height
    return Camera(c.yaw, c.pitch, c.fov, aspect)


def _row_width(scene: Scene, cam) -> float:
    """tan of half the width a row of added models may take: the view's; 60° either side of
    forward in an equirect frame (it sees all round, but a row should stay in front)."""
    return math.tan(math.radians(60.0)) if scene.camera.projection == "equirect" else cam.tan_half()[0]


#: Longest side (m) of a model added with ``--model`` or the window's *Add model*.
ADDED_MODEL_FIT = 0.5


def placed_model(path, position) -> ObjectParams:
    """An object for a model the user adds: ``fit`` 0.5 m (its rest pose's longest side), centred
    on ``position``, turned side-on to a camera looking along -Z (its longest horizontal side along
    X; a model whose nose points along +Z is turned by 90° about Y). A model that fails to load
    raises its one-line InputError here."""
    from .model import load_model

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
    from .video.source import open_video
    with open_video(scene) as source:
        w = source.width
    w -= w % 2
    o.height = w // 2 if c.stereo != "top-bottom" else w  # each eye 2:1 at the source's width
    o.width = want * o.height


def _demo_object(obj: ObjectParams) -> ObjectParams:
    obj.model = str((ASSETS / obj.model).resolve())
    return obj


def parse_size(text: str, flag: str = "--size") -> tuple:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: expected WIDTHxHEIGHT, e.g. 1280x720") from None
    if flag != "--size" and min(w, h) < 1:
        raise ParameterError(f"{flag} {text!r}: expected a positive WIDTHxHEIGHT")
    return w, h


def _context():
    from .gl.context import create_context
    return create_context()


def check_time(scene: Scene, source, t: float, flag: str = "--time") -> None:
    """Refuse a frame time past the end of the video (a still has every time: waves and fish move)."""
    if source.is_still or source.duration <= 0:
        return
    if scene.video.start + t >= source.duration:
        start = f" (after video.start = {scene.video.start:g} s)" if scene.video.start else ""
        raise ParameterError(f"{flag} {t:g}{start}: past the end of {source.path}, which is "
                             f"{source.duration:.2f} s long")


def _render_one(scene: Scene, t: float, ctx=None, textures: bool = False):
    """One frame at ``scene.video.start + t``: (RGBA image, the frame's textures or None)."""
    from .render.pipeline import make_renderer
    from .video.source import needs_packed_source, open_video
    with open_video(scene, packed=needs_packed_source(scene)) as source:
        check_time(scene, source, t)
        ctx = ctx or _context()
        with gl_errors():   # the orientation estimated up to the frame shown, not the whole file
            renderer = make_renderer(ctx, scene, until=scene.video.start + t)
        try:
            with gl_errors():
                t = scene.video.start + t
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
        write_atomically(out, lambda tmp: Image.fromarray(image[..., :3]).save(tmp, format="PNG"),
                         keep_suffix=True)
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
        written[path.name] = write_atomically(path, write)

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
    out = check_output(out, (".mp4",))
    encoding_for(scene)  # a size players cannot decode, an NVENC that is not there: before any work
    from .video.source import needs_packed_source, open_video
    with open_video(scene, packed=needs_packed_source(scene)) as source:
        times = frame_times(scene, source, frames, duration)
        ctx = ctx or _context()
        c = scene.camera
        spherical = c.stereo if c.projection == "equirect" else None
        audio = None if source.is_still or not source.has_audio else source.path
        export_frames(scene, source, ctx, times, out,
                      progress=(lambda done: progress(done, len(times))) if progress else None,
                      **writer_options(spherical, audio, scene.video.start), **encoder_options(scene))
    return out


def __getattr__(name: str):
    """The names of :data:`LAZY`, from their modules."""
    if name in LAZY:
        import importlib
        return getattr(importlib.import_module(LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
