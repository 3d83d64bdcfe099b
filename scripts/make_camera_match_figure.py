"""docs/camera_match.jpg (the README's crop: camera matching off / on, close to a fish) and the
demo still docs/demo_still.png with camera matching as the demo has it (auto).

Run from the repository root: ``.venv/bin/python scripts/make_camera_match_figure.py``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

from uwmr import api

ROOT = Path(__file__).resolve().parents[1]
T = 1.0


def main() -> int:
    frames = {}
    for mode in ("off", "auto"):
        scene = api.build_scene(size="1280x720", overrides=[f"camera_match.mode={mode}"])
        frames[mode] = api.render_still(scene, None, t=T)[..., :3]
    diff = np.abs(frames["auto"].astype(int) - frames["off"].astype(int)).max(axis=2) > 8
    ys, xs = np.nonzero(diff)
    # The crop around the largest fish's middle (the median of the changed pixels), 240 x 150 px.
    cy, cx = int(np.median(ys)), int(np.median(xs))
    h, w = 150, 240
    y0 = int(np.clip(cy - h // 2, 0, 720 - h))
    x0 = int(np.clip(cx - w // 2, 0, 1280 - w))
    tiles = [Image.fromarray(frames[m][y0:y0 + h, x0:x0 + w]).resize((2 * w, 2 * h), Image.NEAREST)
             for m in ("off", "auto")]
    out = Image.new("RGB", (4 * w + 8, 2 * h), (255, 255, 255))
    out.paste(tiles[0], (0, 0))
    out.paste(tiles[1], (2 * w + 8, 0))
    out.save(ROOT / "docs" / "camera_match.jpg", quality=88)
    still = api.build_scene(size="640x360")
    api.render_still(still, ROOT / "docs" / "demo_still.png", t=T)
    print(f"crop at x {x0}, y {y0}; wrote docs/camera_match.jpg and docs/demo_still.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
