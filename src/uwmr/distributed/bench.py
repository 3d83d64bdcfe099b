"""``uwmr bench --export --workers 1,2``: split-render throughput and the overheads of a chunk.

For each worker count N the same export (the bench's 3840×1920 H.264 source to the output size,
every effect on, the software budget on a CPU renderer) runs once in one process and once split
over a local Ray runtime of N workers, and reports frames per second of both and where a split
render's extra time goes: starting the Ray runtime, each chunk's start-up (a worker's GL context,
the models, opening the source), its seek and warm-up (the frames before it that its first frames
depend on), and the join (the remux, audio and metadata). These are the terms of the time model in
docs/SCALING.md: ``time(N) ≈ runtime + (T1 + chunks × (start-up + warm-up)) / N + join``.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path


def run_workers_bench(workers: list, frames: int = 90, size=(1280, 720), chunk_frames=None,
                      overrides=()) -> dict:
    """Time a one-process export and a split one for each count in ``workers``; returns a dict."""
    from .. import api
    from ..bench import BENCH_VIDEO, bench_video
    from . import render_chunked
    from .split import chunk_ranges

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
        import shutil
        shutil.rmtree(folder, ignore_errors=True)
    return {
        "source": f"{BENCH_VIDEO[0]}x{BENCH_VIDEO[1]} H.264, {frames} frames",
        "output": f"{size[0]}x{size[1]} H.264 (crf {scene.output.crf}, {scene.output.preset})",
        "one_process_s": one_s,
        "one_process_fps": frames / one_s,
        "runs": runs,
    }
