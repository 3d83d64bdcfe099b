"""The footage's orientation estimated live (issue 32: ``render/orientation_live.py``): how many
frames the worker tracks, skips and refines while a display loop shows the video in real time,
its CPU, the error of each frame shown as it was uploaded (half a display frame after its
``show``) and the track's error over the clip when the run ends.

    PYTHONPATH=src python benchmarks/orientation_live.py [--seconds S] [--display-hz H]
        [--shares 1,0.2] [--run S] [--output FILE]

A clip of the coral photo on the wobble track (``tests/orientation_footage.py``), 30 fps H.264,
512 px wide, looping; a loop at ``--display-hz`` (a software renderer's window: 3 Hz) tells the
worker the frame shown (``show``) for ``--run`` wall seconds, with no renderer (the worker alone:
the window's frame times with it are ``benchmarks/window_realtime.py``'s), at each share of a
core (``SOFTWARE_SHARE`` beside a software renderer, 1 with a GPU).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import report

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the footage: tests/orientation_footage.py

from tests import orientation_footage as of  # noqa: E402
from tests.particle_footage import write_h264  # noqa: E402

from uwmr.api import build_scene  # noqa: E402
from uwmr.render.orientation_live import LiveOrientation  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="the clip's length")
    ap.add_argument("--display-hz", type=float, default=3.0)
    ap.add_argument("--shares", default="1,0.2")
    ap.add_argument("--run", type=float, default=20.0, help="wall seconds of each run")
    ap.add_argument("--output", type=Path)
    args = ap.parse_args(argv)
    fps = 30.0
    times = np.arange(int(round(args.seconds * fps))) / fps
    true = of.wobble_track(times)
    result = {"clip": {"seconds": args.seconds, "fps": fps, "eye": [512, 256]},
              "display_hz": args.display_hz, "run_s": args.run, "shares": {}}
    with tempfile.TemporaryDirectory() as tmp:
        path = write_h264(Path(tmp) / "turn.mp4", of.film(of.coral(768), true, w=512), fps)
        scene = build_scene(None, video=path, overrides=["video.motion=footage"])
        for share in (float(s) for s in args.shares.split(",")):
            live = LiveOrientation(scene, fps, args.seconds, share=share)
            t0 = time.perf_counter()
            refined_at, shown = None, []
            try:
                while (w := time.perf_counter() - t0) < args.run:
                    live.show(w % args.seconds)
                    k = min(int((w % args.seconds) * fps), len(times) - 1)
                    time.sleep(0.5 / args.display_hz)     # the upload half a display frame later
                    shown.append(of.rotation_errors(np.array([live.at(0.0), live.at(times[k])]),
                                                    true[[0, k]])[1])
                    if refined_at is None and live.tracked == len(times) and not live.skipped:
                        refined_at = w
                    time.sleep(0.5 / args.display_hz)
                rows = np.asarray(live.rows())
                est = np.array([live.at(t) for t in times])
            finally:
                live.close()
            err = of.rotation_errors(est, true)
            result["shares"][f"{share:g}"] = {
                "tracked": live.tracked, "skipped": live.skipped, "refined": live.refined, "late": live.late,
                "cpu_s": round(live.seconds, 2), "cpu_ms_per_frame": round(1e3 * live.seconds / max(1, live.tracked
                                                                                                + live.refined), 1),
                "every_frame_tracked_after_s": None if refined_at is None else round(refined_at, 1),
                "rows": len(rows),
                "error_deg": {"rms": round(float(np.sqrt(np.mean(err ** 2))), 3), "max": round(float(err.max()), 3)},
                "shown_error_deg": {"rms": round(float(np.sqrt(np.mean(np.square(shown)))), 3),
                                    "max": round(float(np.max(shown)), 3)}}
    return report(result, args.output)


if __name__ == "__main__":
    raise SystemExit(main())
