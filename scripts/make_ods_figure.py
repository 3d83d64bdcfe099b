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


def ratio_plot(az, want, got, els) -> Image.Image:
    """Measured over formula per sphere against its azimuth, coloured by elevation, with the ±5 %
    band and the cube seams."""
    w, h, m = PANEL_W, 300, 40
    img = Image.new("RGB", (w, h), (20, 20, 24))
    d = ImageDraw.Draw(img)
    lo, hi = 0.9, 1.1

    def xy(a, r):
        return m + (a + 180) / 360 * (w - 2 * m), h - m - (r - lo) / (hi - lo) * (h - 2 * m)

    for a in (-135, -45, 45, 135):
        d.line([xy(a, lo), xy(a, hi)], fill=(90, 60, 60))
    for r, col in ((1.0, (200, 200, 200)), (0.95, (110, 110, 110)), (1.05, (110, 110, 110))):
        d.line([xy(-180, r), xy(180, r)], fill=col)
        d.text((4, xy(0, r)[1] - 6), f"{r:.2f}", fill=(170, 170, 170))
    for a, wv, g, e in zip(az, want, got, els):
        t = min(abs(e), 60) / 60
        col = (int(60 + 195 * t), int(160 + 60 * t), int(255 - 195 * t)) if abs(e) <= 60 else (255, 70, 60)
        x, y = xy(((a + 180) % 360) - 180, float(np.clip(g / wv, lo, hi)))
        d.ellipse([x - 2, y - 2, x + 2, y + 2], fill=col)
    d.text((m, 8), "measured disparity / 2 asin(f ipd / 2r), per sphere, against its azimuth (-180..180 deg)",
           fill=(230, 230, 230))
    d.text((m, 22), "blue..yellow: elevation 0..±60, red: in the pole fade (±70, 80); red lines: cube seams",
           fill=(200, 200, 200))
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
    fig.paste(ratio_plot([a for a, _, _, _ in places], want, got, [e for _, e, _, _ in places]), (0, PANEL_W))
    fig.save(args.out, optimize=True)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
