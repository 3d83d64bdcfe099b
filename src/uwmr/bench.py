"""``uwmr bench``: per-pass milliseconds, the paper's Table 1 rows, and export throughput.

Profiled frames finish the GPU after each pass (so a pass's wall time includes its GPU work, on a
software renderer its CPU work) and also read a GL timer query per pass where the driver has one;
the frame rate is measured separately without those stalls. The scene is the demo's lighting over a
3840×1920 frame (the demo photo upscaled, as the paper's 4K video) with N models of about T
triangles (the demo fish's texture on a fish-shaped body), as the paper's §6.3 measures them.

The paper's Table 1 rows (§6.3: the textures generated each frame) are formed from the passes:

* IBL textures: ``ibl`` (the GPU downsample, inverse tone mapping, the 64×32 radiance map, SH9,
  the sun, and the specular mips);
* caustic map: ``water`` + ``caustics`` (the Gerstner surface texture and the caustic triangles);
* god rays: ``godrays`` (the ray march at ``godrays.scale``; its upsampling is in ``output``);
* fog texture: ``fog``.

``--export`` also times a real export of a 3840×1920 H.264 video to 1280×720 with every effect on,
split into decode, upload, render, read-back and encode, beside decoding and encoding the same
video alone (the floor a CPU export is measured against, ARCHITECTURE "Measured facts").

``--export --workers 1,2`` (:func:`run_workers_bench`): split-render throughput and the overheads
of a chunk. For each worker count N the same export runs once in one process and once split over a
local Ray runtime of N workers, and reports frames per second of both and where a split render's
extra time goes: starting the Ray runtime, each chunk's start-up (a worker's GL context, the
models, opening the source), its seek and warm-up (the frames before it that its first frames
depend on), and the join (the remux, audio and metadata). These are the terms of the time model in
docs/SCALING.md: ``time(N) ≈ runtime + (T1 + chunks × (start-up + warm-up)) / N + join``.
"""

from __future__ import annotations

import math
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from .api import ASSETS, build_scene, parse_size
from .gl.context import create_context, renderer_name
from .model import Material, Model, Primitive, compute_tangents, load_model
from .render.meshes import GpuModel
from .render.pipeline import Renderer
from .scene import ObjectParams, apply_override
from .video.source import open_video

TABLE1 = {
    "ibl_textures": ("ibl",),
    "caustic_map": ("water", "caustics"),
    "god_rays": ("godrays",),
    "fog_texture": ("fog",),
}
#: The paper's Table 1 on a GTX 1070 (ms), for the report.
PAPER_TABLE1 = {"ibl_textures": 0.051, "caustic_map": 0.275, "god_rays": 0.062, "fog_texture": 0.041,
                "total": 0.429}
#: The other rows the issue asks for, from the passes (composite = the background with shadows; ibl =
#: the GPU downsample, the expansion of saturated regions, the sun's split, SH9 and the specular mips).
ROWS = {"ibl": ("ibl",), "water": ("water",), "shadow": ("shadow",), "objects": ("objects",),
        "composite": ("background", "composite"),
        "particles": ("particles",)}
BENCH_VIDEO = (3840, 1920)
BENCH_MODEL = "bench-fish"


def table1(passes: dict) -> dict:
    """The Table 1 rows (ms) from per-pass times."""
    rows = {row: sum(passes.get(p, 0.0) for p in names) for row, names in TABLE1.items()}
    rows["total"] = sum(rows.values())
    return rows


def bench_model(triangles: int = 14000) -> Model:
    """A fish-shaped body (a stretched sphere) of about ``triangles`` triangles, with the demo
    fish's textures mapped around it, so its fragments cost what a real textured model costs."""
    import trimesh
    n = max(4, int(round(math.sqrt(triangles / 4.0))))  # uv_sphere(count=[n, n+1]): ~4n² triangles
    mesh = trimesh.creation.uv_sphere(radius=1.0, count=[n, n + 1])
    v = np.asarray(mesh.vertices, np.float32)
    pos = v * np.array([0.35, 0.12, 0.06], np.float32)  # 70 cm long, like the demo's scaled fish
    nrm = v / np.linalg.norm(v, axis=1, keepdims=True)
    nrm = nrm / np.array([0.35, 0.12, 0.06])
    nrm = (nrm / np.linalg.norm(nrm, axis=1, keepdims=True)).astype(np.float32)
    uv = np.stack([0.5 + np.arctan2(v[:, 2], v[:, 0]) / (2 * np.pi), 0.5 - np.arcsin(np.clip(v[:, 1], -1, 1)) / np.pi],
                  axis=1).astype(np.float32)
    idx = np.asarray(mesh.faces, np.uint32).ravel()
    fish = load_model(ASSETS / "red_finned_fish" / "scene.gltf")
    material = Material(**{**fish.primitives[0].material.__dict__, "alpha_mode": "OPAQUE",
                           "double_sided": False})
    prim = Primitive(pos, nrm, uv, compute_tangents(pos, nrm, uv, idx), idx, material)
    return Model(Path(BENCH_MODEL), [prim], np.array([pos.min(0), pos.max(0)]))


def skinned_bench_model(triangles: int = 14000, joints: int = 24) -> Model:
    """The bench fish skinned to a chain of ``joints`` bones along its length, with a clip
    ("Swim", 1 s) that sends a travelling wave of 1.5° turns about +Y down the chain: the same mesh as
    :func:`bench_model`, so the two differ only by skinning."""
    from .model.pose import posed_primitives
    from .model.rig import Clip, Node, Rig, Skin
    from .model.sampling import Channel

    model = bench_model(triangles)
    prim = model.primitives[0]
    x = prim.positions[:, 0].astype(np.float64)
    xs = np.linspace(x.min(), x.max(), joints)
    seg = np.clip((x - xs[0]) / (xs[1] - xs[0]), 0.0, joints - 1 - 1e-6)
    k = np.floor(seg)
    f = seg - k
    zero = np.zeros_like(k)
    prim.joints = np.stack([k, np.minimum(k + 1, joints - 1), zero, zero], axis=1).astype(np.float32)
    prim.weights = np.stack([1.0 - f, f, zero, zero], axis=1).astype(np.float32)
    nodes = [Node(f"joint{i}", parent=i - 1 if i else None,
                  translation=np.array([xs[0] if i == 0 else xs[1] - xs[0], 0.0, 0.0])) for i in range(joints)]
    nodes.append(Node("fish", mesh=0, skin=0))
    ibm = np.tile(np.eye(4), (joints, 1, 1))
    ibm[:, 0, 3] = -xs
    times = np.linspace(0.0, 1.0, 9)
    channels = []
    for i in range(joints):
        angle = np.radians(1.5) * np.sin(2 * np.pi * (times - i / joints))  # a gentle S: ~the same area
        q = np.stack([np.zeros_like(angle), np.sin(angle / 2), np.zeros_like(angle), np.cos(angle / 2)], axis=1)
        channels.append(Channel(i, "rotation", times, q, "LINEAR"))
    prim.offset, prim.node = 0, joints
    model.rig = Rig(nodes, [Skin("chain", np.arange(joints), ibm)], [Clip("Swim", channels)])
    pos = np.concatenate([p for p, _ in posed_primitives(model)])
    model.bounds = np.stack([pos.min(0), pos.max(0)])
    return model


def run_skinning_bench(size: str = "3840x1920", models: int = 20, frames: int = 10, warmup: int = 2,
                       triangles: int = 14000, joints: int = 24, rounds: int = 3) -> dict:
    """The object and shadow passes with ``models`` skinned fish against the same mesh static (issue
    10: skinning should cost at most 1.3x). The two alternate ``rounds`` times and each keeps its
    fastest round, so that load from elsewhere on a shared machine does not decide the ratio."""
    ctx = create_context()
    image = bench_frame()
    out = {"renderer": renderer_name(ctx), "size": size, "models": models, "joints": joints,
           "rounds": rounds, "runs": {}}
    variants = (("static", bench_model(triangles)), ("skinned", skinned_bench_model(triangles, joints)))
    best: dict = {}
    for _ in range(rounds):
        for name, model in variants:
            scene, objects = bench_scene(size, models, 128, triangles)
            for o in objects:  # only the skinning differs: no procedural undulation on either
                o.clip = "" if model.rig is not None else "none"
                o.undulation = 0.0
            run = _time_scene(ctx, scene, objects, model, image, frames, warmup)
            row = {"objects_ms": run["passes_ms"].get("objects", 0.0),
                   "shadow_ms": run["passes_ms"].get("shadow", 0.0), "frame_ms": run["frame_ms"]}
            keep = best.setdefault(name, row)
            for k, v in row.items():
                keep[k] = min(keep[k], v)
            out["triangles_per_model"] = model.triangle_count
    out["runs"] = best
    s, k = best["static"], best["skinned"]
    out["ratio"] = {p: k[f"{p}_ms"] / max(s[f"{p}_ms"], 1e-9) for p in ("objects", "shadow")}
    return out


def bench_frame() -> np.ndarray:
    """The demo photo upscaled to 3840×1920 RGBA (the paper's 4K video)."""
    from PIL import Image
    img = Image.open(ASSETS / "coral_top.jpg").convert("RGB").resize(BENCH_VIDEO, Image.BICUBIC)
    rgb = np.asarray(img)
    return np.concatenate([rgb, np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=2)


def bench_scene(size: str, models: int, grid: int, triangles: int, overrides=()):
    """The demo's look with ``models`` bench fish swimming in front of the camera (``overrides``:
    ``section.key=value`` strings, e.g. an equirect stereo view)."""
    scene = build_scene(size=size, overrides=list(overrides))
    apply_override(scene, f"caustics.grid={int(grid)}")
    # The scene as asked: the software budget would cap the grid (the export run keeps "auto").
    apply_override(scene, 'output.quality="full"')
    scene.objects = []
    return scene, [ObjectParams(model=BENCH_MODEL, position=[(i % 5 - 2) * 0.7, (i // 5 % 2) * 0.4 - 0.4,
                                                             -2.2 - 0.5 * (i // 10)],
                                rotation=[0.0, 0.0, 0.0], animation="swim",
                                swim_extent=[0.6, 0.2, 0.2], seed=i + 1)
                   for i in range(models)]


def _time_scene(ctx, scene, objects, model, image, frames: int, warmup: int) -> dict:
    fps = scene.output.fps
    renderer = Renderer(ctx, scene, profile=True)
    renderer.models[BENCH_MODEL] = GpuModel(ctx, model)
    scene.objects = objects
    try:
        samples: dict = {}
        gpu: dict = {}
        for i in range(warmup + frames):
            renderer.render(image, i / fps, i)
            if i >= warmup:
                for name, ms in renderer.times.ms.items():
                    samples.setdefault(name, []).append(ms)
                for name, ms in renderer.times.gpu_ms.items():
                    gpu.setdefault(name, []).append(ms)
        renderer.options.profile = False
        start = time.perf_counter()
        for i in range(frames):
            renderer.render(image, i / fps, i)
        frame_s = (time.perf_counter() - start) / frames
    finally:
        renderer.release()
    passes = {name: statistics.median(v) for name, v in samples.items()}
    rows = {row: sum(passes.get(p, 0.0) for p in names) for row, names in ROWS.items()}
    return {"passes_ms": passes, "gpu_timer_ms": {n: statistics.median(v) for n, v in gpu.items()},
            "table1_ms": table1(passes), "rows_ms": rows, "profiled_total_ms": sum(passes.values()),
            "frame_ms": frame_s * 1000.0, "fps": 1.0 / frame_s}


def run_bench(size: str = "1280x720", frames: int = 10, warmup: int = 2, grids=(256, 128),
              models=(4, 20), triangles: int = 14000, export: bool = False,
              export_frames: int = 90, overrides=()) -> dict:
    """Time the bench scene once per (model count, caustic grid); a JSON-ready dict
    (``overrides``: ``section.key=value`` strings for the scene, e.g. its projection)."""
    ctx = create_context()
    model = bench_model(triangles)
    image = bench_frame()
    runs = []
    for n in models:
        for grid in grids:
            scene, objects = bench_scene(size, n, grid, triangles, overrides)
            run = _time_scene(ctx, scene, objects, model, image, frames, warmup)
            run.update(models=int(n), caustic_grid=int(grid), triangles_per_model=model.triangle_count)
            runs.append(run)
    w, h = parse_size(size)
    result = {
        "renderer": renderer_name(ctx),
        "video": f"{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]}",
        "width": w,
        "height": h,
        "triangles_per_model": model.triangle_count,
        "frames": frames,
        "view": list(overrides),
        "runs": runs,
        "paper_table1_ms": PAPER_TABLE1,
    }
    if export:
        result["export"] = run_export_bench(ctx, export_frames)
    return result


# -- the live pipeline ---------------------------------------------------------------------------

def run_live_bench(video=None, frames: int = 90, eye=(320, 240), display_hz: float = 90.0) -> dict:
    """Play ``video`` (default: the bench's 3840x1920 one) through the live pipeline of the headset
    and the window (:class:`~uwmr.render.playback.Playback`) on a fake ``display_hz`` clock paced
    to the wall, two ``eye``-sized eyes headless, for ``frames`` display frames; the first frame
    (its light waited for once) aside. Returns :func:`~uwmr.render.live_figures.live_figures`."""
    from .render.eyes import draw_eyes
    from .render.live_figures import live_figures
    from .render.playback import Playback

    class _Eye:  # an EyeView without importing uwmr.xr (same layer)
        def __init__(self, x):
            self.position, self.orientation, self.fov = (x, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0), (-0.8, 0.8, 0.7, -0.7)

    class _Rect:
        def __init__(self, x):
            self.x, self.y, self.width, self.height = x, 0, eye[0], eye[1]
    if video is None:
        video = bench_video(Path(tempfile.gettempdir()) / f"uwmr-bench-{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]}-90.mp4", 90)
    ctx = create_context()
    scene = build_scene(video=str(video), size=f"{eye[0]}x{eye[1]}")
    tex = ctx.texture((2 * eye[0], eye[1]), 4)
    fbo = ctx.framebuffer([tex])
    eyes, rects = [_Eye(-0.032), _Eye(0.032)], [_Rect(0), _Rect(eye[0])]
    with open_video(scene) as source:
        renderer = Renderer(ctx, scene)
        playback = Playback(renderer, source)
        frame_s, cpu_s = [], []
        try:
            draw_eyes(renderer, None, 0.0, 0, eyes, fbo, rects, playback=playback)
            start = time.perf_counter()
            for k in range(1, frames + 1):
                t0, c0 = time.perf_counter(), time.thread_time()
                draw_eyes(renderer, None, k / display_hz, k, eyes, fbo, rects, playback=playback)
                frame_s.append(time.perf_counter() - t0)
                cpu_s.append(time.thread_time() - c0)
                time.sleep(max(0.0, start + k / display_hz - time.perf_counter()))
            ctx.finish()
        finally:
            playback.close()
            renderer.release()
            fbo.release()
            tex.release()
    return {"renderer": renderer_name(ctx), "video": Path(video).name, "eye_size": f"{eye[0]}x{eye[1]}",
            "display_hz": display_hz, "figures": live_figures(frame_s, cpu_s, playback.stats())}


# -- export throughput ---------------------------------------------------------------------------

def bench_video(path: Path, frames: int, fps: float = 30.0) -> Path:
    """A 3840×1920 H.264 video of ``frames`` frames: the demo photo, slowly panning (so that the
    decoder has real motion to decode), encoded once and cached."""
    import av
    if path.exists():
        return path
    base = bench_frame()[..., :3]
    tmp = path.with_name(f".{path.name}.part")
    with av.open(str(tmp), "w", format="mp4") as c:
        s = c.add_stream("libx264", rate=int(fps), options={"crf": "23", "preset": "veryfast"})
        s.width, s.height, s.pix_fmt = BENCH_VIDEO[0], BENCH_VIDEO[1], "yuv420p"
        for i in range(frames):
            img = np.roll(base, i * 8, axis=1)  # 8 px a frame: a slow turn, like a drifting diver
            for pkt in s.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(img), format="rgb24")):
                c.mux(pkt)
        for pkt in s.encode():
            c.mux(pkt)
    tmp.replace(path)
    return path


def _decode_encode_only(path: Path, size) -> float:
    """Frames per second of decoding ``path`` and encoding it at ``size`` (scaled), nothing else."""
    import av

    from .video import VideoWriter
    out = Path(tempfile.mkdtemp()) / "floor.mp4"
    start = time.perf_counter()
    n = 0
    with av.open(str(path)) as c, VideoWriter(out, size[0], size[1], 30.0) as writer:
        for frame in c.decode(video=0):
            rgba = frame.reformat(width=size[0], height=size[1], format="rgba").to_ndarray()
            writer.write(rgba)
            n += 1
    dt = time.perf_counter() - start
    out.unlink(missing_ok=True)
    return n / dt


def run_export_bench(ctx, frames: int = 90, size=(1280, 720), overrides=()) -> dict:
    """Export throughput and its split, against decode + encode alone of the same video
    (``overrides``: ``section.key=value`` for the exported scene, e.g. to time one mode)."""
    from .video import FramePrefetcher, VideoWriter
    cache = Path(tempfile.gettempdir()) / f"uwmr-bench-{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]}-{frames}.mp4"
    video = bench_video(cache, frames)
    floor_fps = _decode_encode_only(video, size)

    scene = build_scene(video=str(video), size=f"{size[0]}x{size[1]}",  # output.quality "auto"
                        overrides=list(overrides))
    out = Path(tempfile.mkdtemp()) / "export.mp4"
    split = {"decode_wait": 0.0, "render": 0.0, "readback": 0.0, "encode_wait": 0.0}
    with open_video(scene) as source:
        times = [i / source.fps for i in range(frames)]
        renderer = Renderer(ctx, scene)
        source.decode_width = renderer.needed_source_width(source.width)
        prefetch = FramePrefetcher(source, times)
        start = time.perf_counter()
        try:
            with VideoWriter(out, size[0], size[1], source.fps) as writer:
                it = iter(prefetch)
                for i in range(frames):
                    t0 = time.perf_counter()
                    t, image = next(it)
                    t1 = time.perf_counter()
                    renderer.render(image, t, i, readback=False)
                    t2 = time.perf_counter()
                    data = renderer.out_fbo.read(components=4)
                    rgba = np.frombuffer(data, np.uint8).reshape(size[1], size[0], 4)[::-1]
                    t3 = time.perf_counter()
                    writer.write(rgba)
                    t4 = time.perf_counter()
                    split["decode_wait"] += t1 - t0
                    split["render"] += t2 - t1
                    split["readback"] += t3 - t2
                    split["encode_wait"] += t4 - t3
        finally:
            prefetch.close()
            renderer.release()
        total = time.perf_counter() - start
    out.unlink(missing_ok=True)
    export_fps = frames / total
    return {
        "source": f"{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]} H.264, {frames} frames",
        "output": f"{size[0]}x{size[1]} H.264 (libx264 veryfast), every effect on",
        "export_fps": export_fps,
        "decode_encode_only_fps": floor_fps,
        "ratio": export_fps / floor_fps,
        "split_ms_per_frame": {k: v * 1000.0 / frames for k, v in split.items()},
        "quality": "auto (the software budget on a CPU renderer)",
    }


def run_workers_bench(workers: list, frames: int = 90, size=(1280, 720), chunk_frames=None,
                      overrides=()) -> dict:
    """Time a one-process export and a split one for each count in ``workers``; returns a dict."""
    from . import api
    from .distributed import render_chunked
    from .distributed.split import chunk_ranges

    cache = Path(tempfile.gettempdir()) / f"uwmr-bench-{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]}-{frames}.mp4"
    video = bench_video(cache, frames)
    scene = api.build_scene(video=str(video), size=f"{size[0]}x{size[1]}", overrides=list(overrides))
    folder = Path(tempfile.mkdtemp(prefix="uwmr-bench-workers-"))
    runs = []
    try:
        start = time.perf_counter()
        api.render_video(scene, folder / "one.mp4", frames=frames)
        one_s = time.perf_counter() - start
        for n in workers:
            stats: list = []
            start = time.perf_counter()
            render_chunked(scene, folder / f"split-{n}.mp4", frames=frames, workers=n,
                           chunk_frames=chunk_frames, stats=stats)
            wall = time.perf_counter() - start
            chunks = [s for s in stats if "frames" in s]
            extra = {k: v for s in stats if "frames" not in s for k, v in s.items()}
            render = sum(c["render"] for c in chunks)
            runs.append({
                "workers": n,
                "chunks": len(chunks),
                "chunk_frames": [c["frames"] for c in chunks],
                "wall_s": wall,
                "fps": frames / wall,
                "speedup": one_s / wall,
                "runtime_start_s": extra.get("runtime_start", 0.0),
                "chunk_startup_s": statistics.mean(c["startup"] for c in chunks),
                "chunk_warmup_s": statistics.mean(c["warmup"] for c in chunks),
                "chunk_render_fps": sum(c["frames"] for c in chunks) / render if render else 0.0,
                "join_s": extra.get("join", 0.0),
                "default_chunks": len(chunk_ranges(frames, n, chunk_frames)),
            })
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "source": f"{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]} H.264, {frames} frames",
        "output": f"{size[0]}x{size[1]} H.264 (crf {scene.output.crf}, {scene.output.preset})",
        "one_process_s": one_s,
        "one_process_fps": frames / one_s,
        "runs": runs,
    }
