"""Thread or process for the light worker (issue 23): how much a worker running the CPU analysis
and the camera estimate (numpy) slows a render thread's own Python work, with the worker as a
thread of the same process (the GIL shared) against a separate process.

    python benchmarks/gil_worker.py [SECONDS]
"""

from __future__ import annotations

import multiprocessing as mp
import statistics
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLED = ROOT.parent / "shared" / "data" / "panoramas" / "bled_lake_360.webm"


def _frame():
    from uwmr.video import VideoSource
    with VideoSource(BLED) as s:
        return s.frame_at(1.0).copy()


def work(stop, frame, counts):
    """The worker's jobs in a loop: the light of a frame (ITM, IBL, SH, sun) and its camera estimate."""
    import numpy as np

    from uwmr.analysis import analyse_frame
    from uwmr.analysis.camera_match import estimate_camera
    small = (frame[::5, ::5, :3].astype(np.float32) / 255.0) ** 2.2
    small = np.ascontiguousarray(small[:128, :256])
    n = 0
    while not stop.is_set():
        analyse_frame(small)
        # A new frame each job (the estimate is kept by content): a column turned, as video moves.
        estimate_camera(np.roll(frame, n + 1, axis=1))
        n += 1
    counts.append(n) if isinstance(counts, list) else counts.put(n)


def render_loop(seconds):
    """A render thread's CPU work: a Python loop of small numpy calls (what prepare/draw do), timed
    per 'frame' of about 5 ms."""
    import numpy as np
    a = np.random.default_rng(0).random((64, 64))
    times = []
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        t0 = time.perf_counter()
        for _ in range(400):
            a = a * 1.0001 + 0.0001
            float(a[0, 0])
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3, max(times) * 1e3


def main(seconds=6.0):
    seconds = float(seconds)
    frame = _frame()
    base = render_loop(seconds)
    stop = threading.Event()
    counts = []
    th = threading.Thread(target=work, args=(stop, frame, counts))
    th.start()
    thread = render_loop(seconds)
    stop.set()
    th.join()
    ev = mp.Event()
    q = mp.Queue()
    pr = mp.Process(target=work, args=(ev, frame, q))
    pr.start()
    time.sleep(1.0)  # its imports
    proc = render_loop(seconds)
    ev.set()
    pn = q.get()
    pr.join()
    print(f"render 'frame' ms (median, max): alone {base[0]:.2f} / {base[1]:.1f}; worker thread "
          f"{thread[0]:.2f} / {thread[1]:.1f} ({counts[0]} jobs in {seconds:.0f} s); worker process "
          f"{proc[0]:.2f} / {proc[1]:.1f} ({pn} jobs in {seconds:.0f} s)")


if __name__ == "__main__":
    main(*sys.argv[1:])
