"""The export ratio before/after (issue 23): fps of an export (``api.render_video``) over fps of
decoding + encoding the same video alone, the code before (``OLD_SRC``) and now run alternately
in one run, each in its own process.

    python benchmarks/export_ratio.py OLD_SRC [ROUNDS] [FRAMES] [SIZE]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLED = ROOT.parent / "shared" / "data" / "panoramas" / "bled_lake_360.webm"

ONE = r"""
import json, sys, tempfile, time
from pathlib import Path
from uwmr import api
from uwmr.bench import _decode_encode_only
video, frames, size = sys.argv[1], int(sys.argv[2]), sys.argv[3]
w, h = (int(v) for v in size.split("x"))
tmp = Path(tempfile.mkdtemp())
floor = _decode_encode_only(Path(video), (w, h))
scene = api.build_scene(None, video, [], [], size=size)
t0 = time.perf_counter()
api.render_video(scene, tmp / "out.mp4", frames=frames)
fps = frames / (time.perf_counter() - t0)
print(json.dumps({"export_fps": fps, "floor_fps": floor, "ratio": fps / floor}))
"""


def main(old_src, rounds=2, frames=60, size="640x320"):
    rows = []
    for r in range(int(rounds)):
        for name, path in (("before", old_src), ("after", str(ROOT / "src"))):
            env = dict(os.environ, PYTHONPATH=path)
            p = subprocess.run([sys.executable, "-c", ONE, str(BLED), str(frames), size], env=env,
                               capture_output=True, text=True, check=True)
            row = dict(json.loads(p.stdout.strip().splitlines()[-1]), code=name, round=r)
            print(json.dumps(row), flush=True)
            rows.append(row)
    print(json.dumps(rows))


if __name__ == "__main__":
    main(*sys.argv[1:])
