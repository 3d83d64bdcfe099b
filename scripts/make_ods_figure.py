"""Regenerate docs/ods_spheres.png: the sphere field of tests/test_ods.py in both eyes of a stereo
360° still, and each sphere's measured disparity (left minus right centroid azimuth) against the
omni-directional-stereo formula 2 asin(f · ipd / 2r) (issue 25).

Run from the repository root: ``.venv/bin/python scripts/make_ods_figure.py [--width W] [--ipd M]``
(about 10 s on 2 cores). Prints the worst disparity and area errors.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # tests/ods_field.py: the field the test measures

from tests.ods_field import direction, eyes, field_scene, measure, placements, solid_angle  # noqa: E402

from uwmr import api  # noqa: E402
from uwmr.render.ods import disparity  # noqa: E402

PANEL_W = 720


def eye_strip(eye: np.ndarray, label: str) -> Image.Image:
    """One eye, gamma-encoded, scaled to the panel's width, with its label."""
    img = Image.fromarray((np.clip(eye, 0, 1) ** (1 / 2.2) * 255).astype(np.uint8)).convert("RGB")
    img = img.resize((PANEL_W, PANEL_W // 2), Image.LANCZOS)
    d = ImageDraw.Draw(img)
    for az in (-135, -45, 45, 135):  # the cube seams
        x = (az / 360 + 0.5) * PANEL_W
        d.line([(x, 0), (x, PANEL_W // 2)], fill=(90, 60, 60))
    d.text((6, 4), label, fill=(255, 220, 120))
    return img


def scatter(want, got, els) -> Image.Image:
    """Measured against the formula (deg), coloured by elevation, the identity and ±5 % lines."""
    w, h, m = PANEL_W, 300, 40
    img = Image.new("RGB", (w, h), (20, 20, 24))
    d = ImageDraw.Draw(img)
    top = max(want.max(), got.max()) * 1.05

    def xy(a, b):
        return m + a / top * (w - 2 * m), h - m - b / top * (h - 2 * m)

    for k, col in ((1.0, (200, 200, 200)), (1.05, (90, 90, 90)), (0.95, (90, 90, 90))):
        d.line([xy(0, 0), xy(top / max(k, 1), top / max(k, 1) * k)], fill=col)
    for a, b, e in zip(want, got, els):
        t = (abs(e) - 0) / 80
        col = (int(80 + 175 * t), int(200 - 120 * t), int(255 - 200 * t)) if abs(e) <= 60 else (255, 90, 60)
        x, y = xy(a, b)
        d.ellipse([x - 2, y - 2, x + 2, y + 2], fill=col)
    d.text((m, 8), "measured disparity (deg, left - right) against 2 asin(f ipd / 2r); "
           "blue..yellow: |elevation| 0..60, red: in the pole fade (70, 80)", fill=(230, 230, 230))
    d.text((w - m - 60, h - m + 8), "formula (deg)", fill=(200, 200, 200))
    for v in range(0, int(top) + 1, 5):
        x, y = xy(v, 0)
        d.text((x - 4, h - m + 4), str(v), fill=(160, 160, 160))
        x, y = xy(0, v)
        d.text((8, y - 6), str(v), fill=(160, 160, 160))
    return img


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--width", type=int, default=1536, help="output width (top-bottom: width x width)")
    ap.add_argument("--ipd", type=float, default=0.12, help="camera.ipd (m)")
    ap.add_argument("--out", default=str(ROOT / "docs" / "ods_spheres.png"))
    args = ap.parse_args()
    places = placements()
    with tempfile.TemporaryDirectory() as tmp:
        img = api.render_still(field_scene(Path(tmp), args.width, places, ipd=args.ipd), None)
    left, right = eyes(img)
    full = float(np.percentile(left[left > 0.05], 99))
    p = np.array([direction(a, e) * d for a, e, d, _ in places])
    want = disparity(p, args.ipd)
    ml, mr = measure(left, places, full, want / 2), measure(right, places, full, -want / 2)
    got = ml[:, 0] - mr[:, 0]
    sa = solid_angle(places)
    centre = [i for i, (a, e, _, _) in enumerate(places) if e == 0 and a % 90 == 0]
    area = np.concatenate([ml[:, 1], mr[:, 1]]) / np.concatenate([sa, sa])
    area = area / np.mean(area[centre + [i + len(places) for i in centre]])
    print(f"{len(places)} spheres, {args.width}x{args.width} top-bottom, ipd {args.ipd} m: worst disparity "
          f"{np.abs(got / want - 1).max() * 100:.1f} %, worst area against the face centres "
          f"{np.abs(area - 1).max() * 100:.1f} %")
    fig = Image.new("RGB", (PANEL_W, PANEL_W + 300), (0, 0, 0))
    fig.paste(eye_strip(left, "left eye"), (0, 0))
    fig.paste(eye_strip(right, "right eye (cube seams in red)"), (0, PANEL_W // 2))
    fig.paste(scatter(np.degrees(want), np.degrees(got), [e for _, e, _, _ in places]), (0, PANEL_W))
    fig.save(args.out, optimize=True)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
