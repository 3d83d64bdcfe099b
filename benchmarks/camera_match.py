"""Cost of camera matching (issue 19): the demo scene's frame with camera_match off and auto, at
1280x720 (perspective) and 3840x1920 (equirect); the estimate on its own (once per refresh slot).

    PYTHONPATH=src python benchmarks/camera_match.py [--frames N]

Profiled passes (the GPU finished after each); the estimate's time is the CPU's, per estimate.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from uwmr import api
from uwmr.analysis.camera_match import estimate_camera
from uwmr.gl.context import create_context
from uwmr.render.pipeline import Renderer
from uwmr.scene import apply_override


def run(ctx, size, projection, mode, frames):
    scene = api.demo_scene()
    for text in (f"output.width={size[0]}", f"output.height={size[1]}", f"camera.projection={projection}",
                 f"camera_match.mode={mode}", "output.quality=full"):
        apply_override(scene, text)
    with api.open_video(scene) as src:
        image = src.frame_at(1.0)
        r = Renderer(ctx, scene, profile=True)
        try:
            r.render(image, 1.0, 0)  # warm-up (shader compiles, the first estimate)
            match, total = [], []
            for i in range(frames):
                t0 = time.perf_counter()
                r.render(None, 1.0 + i / 30, i + 1)
                total.append((time.perf_counter() - t0) * 1000)
                match.append(r.times.ms.get("camera_match", 0.0))
        finally:
            r.release()
    return {"size": f"{size[0]}x{size[1]}", "projection": projection, "mode": mode,
            "camera_match_ms": round(float(np.median(match)), 1), "frame_ms": round(float(np.median(total)), 1)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=3)
    args = ap.parse_args()
    ctx = create_context()
    rows = []
    for size, proj in (((1280, 720), "perspective"), ((3840, 1920), "equirect")):
        for mode in ("off", "auto"):
            rows.append(run(ctx, size, proj, mode, args.frames))
            print(json.dumps(rows[-1]), flush=True)
    with api.open_video(api.demo_scene()) as src:
        img = src.frame_at(0.0)
    t0 = time.perf_counter()
    estimate_camera(img)
    print(json.dumps({"estimate_ms": round((time.perf_counter() - t0) * 1000), "frame": list(img.shape[:2])}))


if __name__ == "__main__":
    main()
