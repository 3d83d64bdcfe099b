"""Issue 23's window "Done when": 10 s of playback of the Bled video under Xvfb with
``camera_match.mode = auto``; the longest frame over the median (the goal: ≤ 1.5). The window
needs several seconds to start (programs, the first frame and its light): pass more SECONDS on a
software renderer to have 10 s of playback.

    python benchmarks/window_realtime.py [SECONDS]
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLED = ROOT.parent / "shared" / "data" / "panoramas" / "bled_lake_360.webm"


def main(seconds="10"):
    stats = Path(tempfile.mkdtemp()) / "stats.json"
    subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1600x900x24", sys.executable, "-m", "uwmr", "view",
                    "--video", str(BLED), "--set", "camera_match.mode=auto", "--seconds", str(seconds),
                    "--stats-json", str(stats)], check=True)
    s = json.loads(stats.read_text())
    t = s["frame_ms"]  # the first two frames (start-up) are not in it
    med = statistics.median(t)
    print(json.dumps({"frames": len(t), "median_ms": med, "mean_ms": statistics.fmean(t), "max_ms": max(t),
                      "longest_over_median": max(t) / med,
                      "over_1.3x_share": sum(v > 1.3 * med for v in t) / len(t),
                      "render_ms_mean": s["mean_render_ms"], "errors": s["errors"]}, indent=1))


if __name__ == "__main__":
    main(*sys.argv[1:])
