"""Issue 23's measured "Done when" on the simulated runtime: ``uwmr xr --frames 90 --record DIR``
over the Bled video with the default settings, and from the recorded display times (the first 5
frames aside) the median frame interval, the longest over the median and the share of frames
over 1.3× the median (the goal: ≤ 1.5 and ≤ 5 %).

    UWMR_XR_RUNTIME_CACHE=... python benchmarks/xr_realtime.py [DIR] [FRAMES]
    python benchmarks/xr_realtime.py --analyse DIR     # the figures of a recording made before
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLED = ROOT.parent / "shared" / "data" / "panoramas" / "bled_lake_360.webm"


def analyse(folder, skip: int = 5) -> dict:
    import numpy as np
    metas = sorted(Path(folder).glob("frame_*.json"))
    times = np.array([json.loads(p.read_text())["display_time"] for p in metas], float) * 1e-9
    video = [json.loads(p.read_text())["video_time"] for p in metas]
    dt = np.diff(times)[skip:]
    med = float(np.median(dt))
    return {"frames": len(metas), "median_ms": med * 1e3, "p99_ms": float(np.percentile(dt, 99)) * 1e3,
            "longest_ms": float(dt.max()) * 1e3, "longest_over_median": float(dt.max() / med),
            "over_1.3x_share": float((dt > 1.3 * med).mean()), "video_span_s": video[-1] - video[0]}


def main(argv) -> None:
    if argv[:1] == ["--analyse"]:
        print(json.dumps(analyse(argv[1]), indent=1))
        return
    folder = Path(argv[0]) if argv else Path(tempfile.mkdtemp(prefix="uwmr-xr-"))
    frames = int(argv[1]) if len(argv) > 1 else 90
    subprocess.run([sys.executable, "-m", "uwmr", "xr", "--runtime", "simulated", "--video", str(BLED),
                    "--frames", str(frames), "--record", str(folder)], check=True)
    print(json.dumps(analyse(folder), indent=1))


if __name__ == "__main__":
    main(sys.argv[1:])
