"""Which clips the footage's estimate takes for a still camera (issue 32: ``estimators/orientation.py``
``STILL``, ``SUPPORT``, ``UP_LEVEL``, the rule of ``TrackEstimate.result``).

    PYTHONPATH=src python benchmarks/orientation_still.py [--only NAME,...] [--bled] [--output FILE]

Generated clips through H.264 (512 px wide unless said, ``tests/orientation_footage.py``,
``particle_footage.py``, ``water_footage.py``): static cameras with sensor noise, drifting
particles, moving caustics, god-ray shafts, a rippling Snell's window, a tilted one; cameras
turning slowly (yaw 0.25-2°/s, wobbles of ±0.2-1°), with moving light or particles too. Per clip:
the largest raw turn of the relative track (before the rule), the fit of the frames turned over
``STILL`` (with their turns / without, weighted by the turn: ``TrackEstimate.fit``, ``SUPPORT``),
the verdict, the result's largest angle (absolute: the level pass is skipped only at 0), what
fixed the up and the tilt Snell's window read (before ``UP_LEVEL``), the CPU seconds.
``--bled``: the first 3 s of ``../shared/data/panoramas/bled_lake_360.webm`` (a static camera).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _report import report

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the footage generators in tests/

from tests import orientation_footage as of  # noqa: E402
from tests import particle_footage as pf  # noqa: E402
from tests import water_footage as wf  # noqa: E402
from tests.particle_footage import read_frames, write_h264  # noqa: E402

from uwmr.estimators.orientation import TrackEstimate, _angle, _mean_up, up_rotation  # noqa: E402


def yaw(rate, n, fps):
    t = np.arange(n) / fps
    return np.stack([rate * t, 0 * t, 0 * t], -1)


def wobble(amp, n, fps):
    t = np.arange(n) / fps
    return np.stack([0 * t, amp * np.sin(2 * np.pi * 0.7 * t), amp * np.sin(2 * np.pi * 0.5 * t + 1.0)], -1)


def clips():
    """name -> (a function making the frames, fps, whether the camera moves)."""
    cor, sn = of.coral(), of.snell_scene()
    water = lambda n, **kw: wf.frames(n=n, **kw)  # noqa: E731
    return {
        "static coral, noise 2": (lambda: of.film(cor, np.zeros((15, 3)), w=512, noise=2.0), 10, False),
        "static coral, noise 6": (lambda: of.film(cor, np.zeros((30, 3)), w=512, noise=6.0), 10, False),
        "static, particles 64/sr (1024 px)": (lambda: pf.frames(w=1024, h=512, n=10, density=64.0, diameter=1.2,
                                                                 drift=(8.0, -3.0), seed=1), 10, False),
        "static, particles 193/sr (1024 px)": (lambda: pf.frames(w=1024, h=512, n=10, density=193.0, diameter=1.2,
                                                                  drift=(8.0, -3.0), seed=1), 10, False),
        "static, particles 400/sr 2° at 20°/s": (lambda: pf.frames(n=20, density=400.0, diameter=2.0,
                                                                    drift=(20.0, -5.0), seed=2), 10, False),
        "static, caustics 0.3": (lambda: water(32, caustics=(0.3, 0.5, 1.0)), 15, False),
        "static, caustics 0.6": (lambda: water(32, caustics=(0.6, 0.5, 1.0)), 15, False),
        "static, caustics 0.6 + shafts": (lambda: water(30, caustics=(0.6, 0.3, 2.0), shafts=1.0), 15, False),
        "static level, Snell's window": (lambda: of.film(sn, np.zeros((15, 3)), w=512), 10, False),
        "static level, Snell's window rippling": (
            lambda: [of.film(of.snell_scene(phase=0.2 * i), np.zeros((1, 3)), w=512, seed=i)[0]
                     for i in range(20)], 10, False),
        "static tilted 0.2°, Snell's window": (lambda: of.film(sn, np.tile([0, 0.15, 0.13], (15, 1)), w=512), 10, False),
        "static tilted 2.5°, Snell's window": (lambda: of.film(sn, np.tile([0, 2.0, -1.5], (15, 1)), w=512), 10, False),
        "yaw 0.25°/s, coral": (lambda: of.film(cor, yaw(0.25, 15, 10), w=512), 10, True),
        "yaw 0.5°/s, coral": (lambda: of.film(cor, yaw(0.5, 15, 10), w=512), 10, True),
        "yaw 1°/s, coral": (lambda: of.film(cor, yaw(1.0, 15, 10), w=512), 10, True),
        "yaw 2°/s, coral": (lambda: of.film(cor, yaw(2.0, 15, 10), w=512), 10, True),
        "wobble ±0.2°, coral": (lambda: of.film(cor, wobble(0.2, 15, 10), w=512), 10, True),
        "wobble ±0.5°, coral": (lambda: of.film(cor, wobble(0.5, 15, 10), w=512), 10, True),
        "wobble ±1°, coral": (lambda: of.film(cor, wobble(1.0, 15, 10), w=512), 10, True),
        "yaw 0.5°/s, water": (lambda: of.film_each(water(1) * 32, yaw(0.5, 32, 15), 1.0), 15, True),
        "yaw 1°/s, water + caustics 0.3": (lambda: of.film_each(water(32, caustics=(0.3, 0.5, 1.0), noise=0.0),
                                                          yaw(1.0, 32, 15), 1.0), 15, True),
        "wobble ±0.5°, water + caustics 0.6": (lambda: of.film_each(water(32, caustics=(0.6, 0.5, 1.0), noise=0.0),
                                                              wobble(0.5, 32, 15), 1.0), 15, True),
        "wobble ±0.5°, particles 193/sr": (lambda: of.film_each(pf.frames(n=20, density=193.0, diameter=2.0,
                                                                    drift=(8.0, -3.0), noise=0.0, seed=1),
                                                          wobble(0.5, 20, 10), 1.0), 10, True),
        "yaw 1°/s, Snell's window rippling": (
            lambda: [of.film(of.snell_scene(phase=0.2 * i), yaw(1.0, 20, 10)[i:i + 1], w=512, seed=i)[0]
                     for i in range(20)], 10, True),
        "the wobble track (60° turn)": (lambda: of.film(cor, of.wobble_track(np.arange(20) / 10.0), w=512), 10, True),
    }


def measure(frames, times) -> dict:
    c0 = time.process_time()
    est = TrackEstimate()
    for f, t in zip(frames, times):
        est.add(f, t)
    track = est.result()
    cpu = time.process_time() - c0
    raw = max(_angle(Q, np.eye(3)) for Q in est.tracker.rotations)
    still = bool(np.all(track.rotations == track.rotations[0]))
    found = [w[2] for w in est.windows if len(w) == 3]
    tilt = _angle(up_rotation(_mean_up(found)[0]), np.eye(3)) if found else None
    return {"frames": len(times), "raw_turn_deg": round(raw, 3),
            "fit": round(est.fit(), 3) if est.fits else None,
            "still": still, "largest_angle_deg": round(float(np.abs(track.angles).max()), 3),
            "up": track.up, "window_tilt_deg": None if tilt is None else round(tilt, 3), "cpu_s": round(cpu, 2)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma-separated substrings of the clip names")
    ap.add_argument("--bled", action="store_true")
    ap.add_argument("--output", type=Path)
    args = ap.parse_args(argv)
    only = [s for s in args.only.split(",") if s]
    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i, (name, (make, fps, moves)) in enumerate(clips().items()):
            if only and not any(s in name for s in only):
                continue
            frames, _ = read_frames(write_h264(Path(tmp) / f"{i}.mp4", make(), fps))
            result[name] = {"moves": moves, **measure(frames, np.arange(len(frames)) / fps)}
            print(name, result[name], file=sys.stderr, flush=True)
        bled = Path(__file__).resolve().parents[2] / "shared" / "data" / "panoramas" / "bled_lake_360.webm"
        if args.bled and bled.exists():
            from uwmr.video import VideoSource
            with VideoSource(bled) as src:
                src.decode_width = 512
                times = np.arange(int(3 * src.fps)) / src.fps
                frames = [src.frame_at(t)[..., :3] for t in times]
            result["bled_lake_360.webm, 3 s"] = {"moves": None, **measure(frames, times)}
    return report(result, args.output)


if __name__ == "__main__":
    raise SystemExit(main())
