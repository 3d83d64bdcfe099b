"""Soak runs (issue 6): a long export and a long viewer session hold memory flat and leak no GL
objects.

    .venv/bin/python benchmarks/soak.py export --minutes 10 [-o export.json]
    .venv/bin/python benchmarks/soak.py viewer --minutes 10 [-o viewer.json]   # needs xvfb-run

export: renders the demo's look over a looping 3840×1920 H.264 video to 1280×720 with every effect
on for ``--minutes`` of wall time, sampling resident memory and the live GL objects (created minus
released, counted by wrapping the context's factories) every 10 frames. viewer: runs
``uwmr view --seconds`` under Xvfb and reads the same samples from the window. Both print JSON with
the growth of resident memory after the first minute (goal: under 5 %) and of the GL object count
(goal: 0).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _report import report

from uwmr.procinfo import rss_mb


def summary(samples, kind: str) -> dict:
    """samples: (seconds, rss MB, live GL objects)."""
    after_first = [s for s in samples if s[0] >= 60.0] or samples[-1:]
    base = after_first[0]
    peak = max(s[1] for s in after_first)
    return {
        "kind": kind,
        "seconds": samples[-1][0],
        "samples": len(samples),
        "rss_at_1_min_mb": round(base[1], 1),
        "rss_peak_after_1_min_mb": round(peak, 1),
        "rss_growth_after_1_min_percent": round(100.0 * (peak - base[1]) / base[1], 2),
        "gl_objects_at_1_min": base[2],
        "gl_objects_at_end": samples[-1][2],
        "rss_per_minute_mb": [round(max(s[1] for s in samples if m * 60 <= s[0] < (m + 1) * 60), 1)
                              for m in range(int(samples[-1][0] // 60) + 1)
                              if any(m * 60 <= s[0] < (m + 1) * 60 for s in samples)],
    }


class _Done(Exception):
    pass


def soak_export(minutes: float) -> dict:
    from uwmr import api
    from uwmr.bench import bench_video
    from uwmr.gl.context import create_context
    from uwmr.gl.count import GLObjectCounter

    source = bench_video(Path(tempfile.gettempdir()) / "uwmr-bench-3840x1920-90.mp4", 90)
    scene = api.build_scene(video=str(source), size="1280x720")
    ctx = create_context()
    counter = GLObjectCounter(ctx)
    samples, start = [], time.perf_counter()

    def progress(done, total):
        if done % 10 == 0:
            samples.append((time.perf_counter() - start, rss_mb(), counter.total))
        if time.perf_counter() - start >= minutes * 60.0:
            raise _Done

    out = Path(tempfile.mkdtemp()) / "soak.mp4"
    try:
        api.render_video(scene, out, frames=int(minutes * 60 * 30), progress=progress, ctx=ctx)
    except _Done:
        pass
    result = summary(samples, "export 3840x1920 H.264 (looped) -> 1280x720, every effect on")
    result["frames"] = 10 * len(samples)
    result["gl_objects_after_the_export"] = counter.total  # everything released: 0
    result["partial_file_left"] = any(out.parent.iterdir())
    return result


def soak_viewer(minutes: float) -> dict:
    stats = Path(tempfile.mkdtemp()) / "viewer.json"
    cmd = ["xvfb-run", "-a", "-s", "-screen 0 1600x900x24", sys.executable, "-m", "uwmr", "view",
           "--seconds", str(minutes * 60.0), "--stats-json", str(stats)]
    subprocess.run(cmd, check=True, env=dict(os.environ))
    data = json.loads(stats.read_text())
    result = summary([tuple(s) for s in data["memory"]], "uwmr view on the demo under Xvfb")
    result["frames"] = data["frames"]
    result["mean_frame_ms"] = round(data["mean_frame_ms"], 1)
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("export", "viewer"))
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("-o", "--output", type=Path)
    args = ap.parse_args()
    result = soak_export(args.minutes) if args.kind == "export" else soak_viewer(args.minutes)
    return report(result, args.output)


if __name__ == "__main__":
    sys.exit(main())
