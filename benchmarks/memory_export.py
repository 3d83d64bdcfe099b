"""Peak memory of a long 3840×1920 equirect export stays flat (issue 5).

Renders ``--duration`` seconds (default 60) of a looping 3840×1920 H.264 source to a 3840×1920
equirect MP4 with every effect on and samples the process's resident memory at every frame. Prints
JSON: RSS at 10 s and at the end of the output (peak so far), and the growth between them.

    .venv/bin/python benchmarks/memory_export.py [--duration 60] [--fps 10] [-o out.json]
"""

import argparse
import sys
import tempfile
import time
from pathlib import Path

from _report import report

from uwmr.procinfo import rss_mb


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--fps", type=float, default=10.0)
    ap.add_argument("--source-frames", type=int, default=90, help="frames of the looping source (30 fps)")
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()

    from uwmr import api
    from uwmr.bench import bench_video
    from uwmr.gl.context import create_context, renderer_name

    tmp = Path(tempfile.gettempdir())
    source = bench_video(tmp / f"uwmr-bench-3840x1920-{args.source_frames}.mp4", args.source_frames)
    scene = api.build_scene(video=str(source), size="3840x1920", fps=args.fps,
                            overrides=["camera.projection=equirect"])
    samples = []
    start = time.perf_counter()

    def progress(done, total):
        samples.append((done / args.fps, rss_mb(), time.perf_counter() - start))

    out = tmp / "uwmr-memory-export.mp4"
    ctx = create_context()
    api.render_video(scene, out, duration=args.duration, progress=progress, ctx=ctx)
    out.unlink(missing_ok=True)
    at10 = max(r for t, r, _ in samples if t <= 10.0)
    peak_after = max(r for t, r, _ in samples if t > 10.0)
    end = samples[-1][1]
    result = {
        "renderer": renderer_name(ctx),
        "source": f"3840x1920 H.264, {args.source_frames} frames looped",
        "output": f"3840x1920 equirect, {args.duration:g} s at {args.fps:g} fps, every effect on",
        "frames": len(samples),
        "wall_s": samples[-1][2],
        "rss_peak_to_10s_mb": at10,
        "rss_peak_after_10s_mb": peak_after,
        "rss_at_end_mb": end,
        "growth_10s_to_end_percent": 100.0 * (peak_after - at10) / at10,
        "rss_every_10s_mb": [round(max(r for t, r, _ in samples if k - 10 < t <= k), 1)
                             for k in range(10, int(args.duration) + 1, 10)],
    }
    return report(result, args.output)


if __name__ == "__main__":
    sys.exit(main())
