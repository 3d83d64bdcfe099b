"""``uwmr bench``: per-pass milliseconds and frames per second of the demo scene.

Profiled frames finish the GPU after each pass (so a pass's time includes its GPU work, on a
software renderer its CPU work); the frame rate is measured separately without those stalls.
The paper's Table 1 rows (§6.3: the textures generated each frame) are formed from the passes:

* IBL textures: ``ibl`` (the GPU downsample, inverse tone mapping, the 64×32 radiance map, SH9,
  the sun, and the specular mips);
* caustic map: ``water`` + ``caustics`` (the Gerstner surface texture and the caustic triangles);
* god rays: ``godrays`` (the ray march at ``godrays.scale``; its upsampling is in ``output``);
* fog texture: ``fog``.
"""

from __future__ import annotations

import statistics
import time

from .api import build_scene, open_video
from .render.context import create_context, renderer_name
from .render.pipeline import Renderer
from .scene import apply_override

TABLE1 = {
    "ibl_textures": ("ibl",),
    "caustic_map": ("water", "caustics"),
    "god_rays": ("godrays",),
    "fog_texture": ("fog",),
}
#: The paper's Table 1 on a GTX 1070 (ms), for the report.
PAPER_TABLE1 = {"ibl_textures": 0.051, "caustic_map": 0.275, "god_rays": 0.062, "fog_texture": 0.041,
                "total": 0.429}


def table1(passes: dict) -> dict:
    """The Table 1 rows (ms) from per-pass times."""
    rows = {row: sum(passes.get(p, 0.0) for p in names) for row, names in TABLE1.items()}
    rows["total"] = sum(rows.values())
    return rows


def _time_scene(ctx, scene, image, frames: int, warmup: int) -> dict:
    fps = scene.output.fps
    renderer = Renderer(ctx, scene, profile=True)
    try:
        samples: dict = {}
        for i in range(warmup + frames):
            renderer.render(image, i / fps, i)
            if i >= warmup:
                for name, ms in renderer.times.ms.items():
                    samples.setdefault(name, []).append(ms)
        renderer.profile = False
        start = time.perf_counter()
        for i in range(frames):
            renderer.render(image, i / fps, i)
        frame_s = (time.perf_counter() - start) / frames
        triangles = sum(renderer._gpu_model(o.model).model.triangle_count for o in scene.objects)
    finally:
        renderer.release()
    passes = {name: statistics.median(v) for name, v in samples.items()}
    return {"passes_ms": passes, "table1_ms": table1(passes), "profiled_total_ms": sum(passes.values()),
            "frame_ms": frame_s * 1000.0, "fps": 1.0 / frame_s, "triangles": triangles}


def run_bench(size: str = "1280x720", frames: int = 30, warmup: int = 3, grids=(256, 128)) -> dict:
    """Time the demo scene over ``frames`` frames at ``size``, once per caustic grid; a JSON-ready dict."""
    ctx = create_context()
    runs = []
    for grid in grids:
        scene = build_scene(size=size)
        apply_override(scene, f"caustics.grid={int(grid)}")
        with open_video(scene) as source:
            image = source.frame_at(0.0)
            video = f"{source.width}x{source.height}"
        run = _time_scene(ctx, scene, image, frames, warmup)
        run["caustic_grid"] = int(grid)
        runs.append(run)
    return {
        "renderer": renderer_name(ctx),
        "scene": "demo",
        "width": scene.output.width,
        "height": scene.output.height,
        "video": video,
        "objects": len(scene.objects),
        "triangles": runs[0]["triangles"],
        "frames": frames,
        "runs": runs,
        "paper_table1_ms": PAPER_TABLE1,
    }
