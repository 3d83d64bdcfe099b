"""``uwmr bench``: per-pass milliseconds and frames per second of the demo scene.

Profiled frames finish the GPU after each pass (so a pass's time includes its GPU work, on a
software renderer its CPU work); the frame rate is measured separately without those stalls.
"""

from __future__ import annotations

import statistics
import time

from .api import build_scene, open_video
from .render.context import create_context, renderer_name
from .render.pipeline import Renderer


def run_bench(size: str = "1280x720", frames: int = 30, warmup: int = 3) -> dict:
    """Time the demo scene over ``frames`` frames at ``size``; a JSON-ready dict."""
    scene = build_scene(size=size)
    ctx = create_context()
    with open_video(scene) as source:
        image = source.frame_at(0.0)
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
    return {
        "renderer": renderer_name(ctx),
        "scene": "demo",
        "width": scene.output.width,
        "height": scene.output.height,
        "video": f"{source.width}x{source.height}",
        "objects": len(scene.objects),
        "triangles": triangles,
        "frames": frames,
        "passes_ms": passes,
        "profiled_total_ms": sum(passes.values()),
        "frame_ms": frame_s * 1000.0,
        "fps": 1.0 / frame_s,
    }
