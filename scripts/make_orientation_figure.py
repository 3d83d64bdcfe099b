"""Regenerate docs/orientation.png: the senses of ``video.orientation = [yaw, pitch, roll]``.

The demo's level photo, and what a 360° camera held at yaw +30°, pitch +20° and roll +20° films
of the same world (the file's pixel in camera direction f shows world direction R f, with
R = Ry(-yaw) Rx(pitch) Rz(-roll)), each with the world's horizon (magenta) and the world's
forward direction (-Z, a white ring) drawn where the file shows them. Setting the file's
orientation levels it back to the first panel.

Run from the repository root: ``.venv/bin/python scripts/make_orientation_figure.py``.
"""

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from uwmr.analysis.color import linear_to_srgb, srgb_to_linear
from uwmr.analysis.equirect import camera_to_world, direction_to_uv, equirect_directions, equirect_lookup

ROOT = Path(__file__).resolve().parents[1]
W, H = 320, 160
PANELS = [((0, 0, 0), "level: video.orientation = [0, 0, 0]"),
          ((30, 0, 0), "yaw +30: turned right (the scene moves left)"),
          ((0, 20, 0), "pitch +20: looking up (the horizon sinks)"),
          ((0, 0, 20), "roll +20: clockwise from behind (horizon rises right)")]


def filmed(level: np.ndarray, orientation) -> np.ndarray:
    f = equirect_directions(W, H).astype(float)
    lin = equirect_lookup(srgb_to_linear(level), f @ camera_to_world(orientation).T)
    return np.clip(linear_to_srgb(lin) * 255 + 0.5, 0, 255).astype(np.uint8)


def main() -> None:
    level = np.asarray(Image.open(ROOT / "src/uwmr/assets/coral_top.jpg").convert("RGB").resize((W, H), Image.LANCZOS))
    sheet = Image.new("RGB", (2 * W, 2 * (H + 18)), (0, 0, 0))
    for k, (o, label) in enumerate(PANELS):
        tile = Image.fromarray(filmed(level, o))
        draw = ImageDraw.Draw(tile)
        r_t = camera_to_world(o).T  # world -> camera
        az = np.radians(np.linspace(-180, 180, 721))
        horizon = np.stack([np.sin(az), np.zeros_like(az), -np.cos(az)], -1) @ r_t.T
        uv = direction_to_uv(horizon) * [W, H]
        for a, b in zip(uv[:-1], uv[1:]):
            if abs(a[0] - b[0]) < W / 2:  # not across the seam
                draw.line([tuple(a), tuple(b)], fill=(255, 40, 200), width=2)
        fx, fy = direction_to_uv(r_t @ [0, 0, -1]) * [W, H]
        draw.ellipse((fx - 6, fy - 6, fx + 6, fy + 6), outline=(255, 255, 255), width=2)
        x, y = (k % 2) * W, (k // 2) * (H + 18)
        sheet.paste(tile, (x, y + 18))
        ImageDraw.Draw(sheet).text((x + 4, y + 3), label, fill=(255, 255, 255))
    out = ROOT / "docs/orientation.png"
    sheet.quantize(colors=128).save(out, optimize=True)
    print(f"wrote {out} ({out.stat().st_size // 1024} kB)")


if __name__ == "__main__":
    main()
