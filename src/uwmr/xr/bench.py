"""``uwmr bench --xr``: milliseconds per stereo frame of a headset session on the simulated
runtime (Monado, null compositor), split into the per-frame part (upload, analysis, water, caustic
map, shadow map: once for both eyes) and the per-eye part, with the display refreshes that showed
no new frame (from the runtime's predicted display times), at the runtime's recommended eye size
and at a Quest 3's 1832x1920.
"""

from __future__ import annotations

import numpy as np

#: 90 Hz: the frame budget of most current headsets.
BUDGET_MS = 1000.0 / 90.0
QUEST3_EYE = (1832, 1920)


def bench_xr(sizes=(None, QUEST3_EYE), frames: int = 20, warmup: int = 3, binding: str = "auto",
             video=None) -> dict:
    """One simulated session per eye size (``None``: the runtime's recommended one) over the demo
    scene (or ``video`` under its lighting), its frames alternately profiled (the GPU finished
    after the per-frame part and after the eyes: the split) and run as a headset runs them (no GPU
    wait: the real-time figures, :func:`~uwmr.render.live_figures.live_figures`); the first ``warmup``
    frames (shader compiles) are not counted."""
    from ..api import demo_scene
    from ..render.budget import is_software
    from ..render.live_figures import live_figures
    from .session import run_session
    def scene_of():
        scene = demo_scene()
        if video is not None:
            scene.video.path = str(video)
        return scene
    runs = []
    for size in sizes:
        result = run_session(scene_of(), runtime="simulated", binding=binding,
                             frames=2 * frames + warmup, view_size=size, profile="alternate")
        even = [i for i in range(warmup, len(result.frame_s)) if i % 2 == 0]   # profiled
        odd = [i for i in range(warmup, len(result.frame_s)) if i % 2 == 1]    # as a headset runs
        prepare = np.array([result.prepare_s[i] for i in even]) * 1000
        eyes = np.array([result.eyes_s[i] for i in even]) * 1000
        frame = np.array([result.frame_s[i] for i in even]) * 1000
        live = ([result.frame_s[i] for i in odd], [result.cpu_s[i] for i in odd])
        runs.append({"eye_size": list(result.view_size), "frames": len(frame),
                     "frame_ms": float(frame.mean()), "per_frame_ms": float(prepare.mean()),
                     "per_eye_ms": float(eyes.mean() / 2), "missed": int(result.missed),
                     "display_hz": float(1e9 / min(p for p in result.display_periods if p > 0)),
                     "runtime": result.runtime, "binding": result.binding,
                     "live": live_figures(live[0], live[1], result.pipeline)})
    renderer = _renderer_name()
    return {"renderer": renderer, "software": is_software(renderer), "budget_ms": BUDGET_MS, "runs": runs}


def _renderer_name() -> str:
    from ..gl.context import create_context, renderer_name
    ctx = create_context()
    try:
        return renderer_name(ctx)
    finally:
        ctx.release()


def print_bench(result: dict) -> None:
    print(f"renderer: {result['renderer']}; runtime: {result['runs'][0]['runtime']} "
          f"({result['runs'][0]['binding']}), demo scene")
    print(f"  {'eye size':<12}{'frames':>7}{'stereo frame ms':>17}{'per frame ms':>14}{'per eye ms':>12}"
          f"{'missed':>8}   budget at 90 Hz")
    for r in result["runs"]:
        w, h = r["eye_size"]
        print(f"  {f'{w}x{h}':<12}{r['frames']:>7}{r['frame_ms']:>17.1f}{r['per_frame_ms']:>14.1f}"
              f"{r['per_eye_ms']:>12.1f}{r['missed']:>8}   {result['budget_ms']:.1f} ms")
    print("  missed: display refreshes (the runtime's nominal "
          f"{result['runs'][0]['display_hz']:.1f} Hz) that showed no new frame")
    from ..render.live_figures import print_live
    for r in result["runs"]:
        w, h = r["eye_size"]
        print(f"  {w}x{h} as a headset runs it (no GPU wait):")
        print_live(r["live"], "    ")
