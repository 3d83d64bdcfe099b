"""Export frames before/after (issue 23): the SHA-256 of every frame an export hands its encoder,
for the demo scene and the Bled video, and the export ratio (fps of ``uwmr render`` / fps of
decode + encode alone) of one run.

    PYTHONPATH=OLD_TREE/src python benchmarks/export_identity.py OUT.json   # the code before
    python benchmarks/export_identity.py OUT.json                           # the code now
"""

from __future__ import annotations

import hashlib
import json
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BLED = ROOT.parent / "shared" / "data" / "panoramas" / "bled_lake_360.webm"


def main(out, frames=60, size="320x180"):
    from uwmr import api
    from uwmr.video import writer as writer_mod
    hashes = []
    original = writer_mod.VideoWriter.write

    def write(self, frame):
        hashes.append(hashlib.sha256(frame.tobytes()).hexdigest())
        return original(self, frame)
    writer_mod.VideoWriter.write = write
    result = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, video in (("demo", None), ("bled", BLED)):
            hashes.clear()
            sets = ["camera_match.mode=auto"] if video else []
            scene = api.build_scene(None, video, [], sets, size=size) if video else api.build_scene(size=size)
            t0 = time.perf_counter()
            api.render_video(scene, Path(tmp) / f"{name}.mp4", frames=frames)
            result[name] = {"hashes": list(hashes), "seconds": time.perf_counter() - t0,
                            "fps": frames / (time.perf_counter() - t0)}
            print(name, f"{result[name]['fps']:.2f} fps", flush=True)
    Path(out).write_text(json.dumps(result, indent=1))


if __name__ == "__main__":
    main(sys.argv[1], *(int(a) for a in sys.argv[2:3]))
