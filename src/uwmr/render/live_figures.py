"""The live pipeline's real-time figures (``uwmr bench``, the headset's bench): display frame
times, the render thread's CPU, and each worker's counters from a
:meth:`uwmr.render.playback.Playback.stats`."""

from __future__ import annotations

import numpy as np

__all__ = ["live_figures", "print_live"]


def live_figures(frame_s, cpu_s, stats: dict) -> dict:
    """``uwmr bench``'s real-time figures from per display frame wall and render-thread CPU
    seconds and a :meth:`Playback.stats`: frame time median / p99 / max (ms), the render thread's
    CPU ms a frame, late video frames, uploads and analyses per video frame, and the workers'
    (light, decode) CPU ms per video frame."""
    f = np.asarray(frame_s, float) * 1e3
    c = np.asarray(cpu_s, float) * 1e3
    shown = max(1, stats.get("video_frames", 0))
    return {"display_frames": int(len(f)),
            "frame_ms_median": float(np.median(f)) if len(f) else 0.0,
            "frame_ms_p99": float(np.percentile(f, 99)) if len(f) else 0.0,
            "frame_ms_max": float(f.max()) if len(f) else 0.0,
            "render_cpu_ms_median": float(np.median(c)) if len(c) else 0.0,
            "late_video_frames": int(stats.get("late", 0)),
            "video_frames": int(stats.get("video_frames", 0)),
            "uploads_per_video_frame": stats.get("uploads", 0) / shown,
            "analyses_per_video_frame": stats.get("analyses", 0) / shown,
            "light_worker_ms_per_video_frame": 1e3 * stats.get("worker_s", 0.0) / max(1, stats.get("lights", 0)),
            "decode_ms_per_video_frame": 1e3 * stats.get("decode_s", 0.0) / shown,
            "lights_skipped": int(stats.get("lights_skipped", 0)),
            "estimates": int(stats.get("estimates", 0)),
            "estimate_ms_each": 1e3 * stats.get("estimate_s", 0.0) / max(1, stats.get("estimates", 0)),
            **({"orientation_tracked": stats["orientation_tracked"],
                "orientation_skipped": stats["orientation_skipped"], "orientation_late": stats["orientation_late"],
                "orientation_refined": stats.get("orientation_refined", 0),
                "orientation_ms_per_frame": 1e3 * stats["orientation_s"] / max(
                    1, stats["orientation_tracked"] + stats.get("orientation_refined", 0))}
               if "orientation_tracked" in stats else {})}


def print_live(figures: dict, indent: str = "  ") -> None:
    """The figures of :func:`live_figures` in a few lines."""
    g = figures
    print(f"{indent}display frame ms: median {g['frame_ms_median']:.1f}, p99 {g['frame_ms_p99']:.1f}, "
          f"max {g['frame_ms_max']:.1f}; render thread CPU {g['render_cpu_ms_median']:.1f} ms a frame")
    print(f"{indent}video frames {g['video_frames']}, late {g['late_video_frames']}; uploads "
          f"{g['uploads_per_video_frame']:.2f} and analyses {g['analyses_per_video_frame']:.2f} a video frame "
          f"({g['lights_skipped']} lights skipped)")
    print(f"{indent}workers per video frame: light {g['light_worker_ms_per_video_frame']:.1f} ms CPU, "
          f"decode {g['decode_ms_per_video_frame']:.1f} ms CPU; camera estimates {g['estimates']} "
          f"({g['estimate_ms_each']:.0f} ms each, on the estimates worker)")
    if "orientation_tracked" in g:
        print(f"{indent}orientation from the footage (its own worker): {g['orientation_tracked']} frames "
              f"tracked, {g['orientation_skipped']} skipped to keep up ({g['orientation_refined']} refined), "
              f"{g['orientation_late']} uploaded before theirs was tracked, "
              f"{g['orientation_ms_per_frame']:.1f} ms CPU a frame tracked")
