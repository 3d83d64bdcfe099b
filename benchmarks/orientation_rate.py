"""What tracking the footage's orientation at fewer frames a second costs in error, and what the
estimate costs per second of video (issue 32: ``estimators/motion.py`` ``MAX_RATE``; what
``video.motion = auto`` costs a file without metadata before its first frame).

    PYTHONPATH=src python benchmarks/orientation_rate.py [--seconds S] [--fps F] [--output FILE]

A clip of the coral photo on the wobble track (``tests/orientation_footage.py``: a 60° turn,
pitch and roll wobbles of 0.3-1.5 Hz) filmed at ``--fps``, H.264, 512 px wide (the working size),
is estimated through :func:`uwmr.estimators.motion.estimate_footage` at each rate: the rotation
error of every frame of the file (the slerped track, relative to the first frame) against the
true track, and the wall and CPU seconds per second of video (reading included).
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
from uwmr.estimators.motion import estimate_footage  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--rates", default="30,15,10,5")
    ap.add_argument("--output", type=Path)
    args = ap.parse_args(argv)
    times = np.arange(int(round(args.seconds * args.fps))) / args.fps
    true = of.wobble_track(times)
    result = {"clip": {"seconds": args.seconds, "fps": args.fps, "eye": [512, 256]}, "rates": {}}
    with tempfile.TemporaryDirectory() as tmp:
        path = write_h264(Path(tmp) / "turn.mp4", of.film(of.coral(768), true, w=512), args.fps)
        scene = build_scene(None, video=path, overrides=["video.motion=footage"])
        for rate in (float(r) for r in args.rates.split(",")):
            t0, c0 = time.perf_counter(), time.process_time()
            track = estimate_footage(scene, rate=rate, progress=lambda *_: None)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
            err = of.rotation_errors(track.sampled(times).angles, true)
            result["rates"][f"{rate:g}"] = {
                "tracked": len(track), "error_deg": {"rms": round(float(np.sqrt(np.mean(err ** 2))), 3),
                                                     "max": round(float(err.max()), 3)},
                "wall_s_per_video_s": round(wall / args.seconds, 2), "cpu_s_per_video_s": round(cpu / args.seconds, 2)}
    return report(result, args.output)


if __name__ == "__main__":
    raise SystemExit(main())
