"""The figures of docs/LIGHTING.md: the frame lighting against the brute-force diffuse sphere.

Run from the repository root: ``.venv/bin/python scripts/lighting_figures.py [--figure PATH]``.
Prints the Markdown tables (shape and level of every case of the generated set and of
quarry_01_1k.hdr when ../shared/data has it) and writes the sphere figure (default
docs/lighting_spheres.png). Nothing here is random; a run takes about a minute on 2 cores.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from uwmr.analysis import downsample_area
from uwmr.analysis.color import linear_to_srgb
from uwmr.analysis.reference import (
    CURVES,
    LINEAR_CURVES,
    TEST_SKIES,
    analytic_sky,
    brute_force_irradiance,
    camera_copy,
    direction,
    renderer_irradiance,
    shape_and_level,
    sphere_normals,
    yaw_panorama,
)

ROOT = Path(__file__).resolve().parents[1]
QUARRY = ROOT.parent / "shared" / "data" / "hdri" / "quarry_01_1k.hdr"
PERCENTILES = (95.0, 98.0, 99.5)
N = sphere_normals(40)
FIG_N = sphere_normals(64)
COLUMNS = ("truth", "from HDR", "8-bit p98", "itm off")


def panoramas() -> dict:
    """The generated skies (512x256) and, when present, quarry at four camera yaws."""
    out = {s.name: (analytic_sky(s, 512), direction(s.sun_elevation, s.sun_azimuth)) for s in TEST_SKIES}
    if QUARRY.exists():
        from uwmr.video.reader import VideoSource

        with VideoSource(QUARRY) as src:
            q = downsample_area(src.frame_at(0)[..., :3], 512, 256)
        for yaw in (0, 90, 180, 270):
            out[f"quarry yaw {yaw}"] = (yaw_panorama(q, yaw), None)
    else:
        print(f"note: {QUARRY} not found; quarry rows left out", file=sys.stderr)
    return out


def angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(float(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def sun_truth(pano, known):
    if known is not None:
        return known
    from uwmr.analysis.color import luminance
    from uwmr.analysis.equirect import equirect_directions

    y = luminance(pano)
    return equirect_directions(pano.shape[1], pano.shape[0])[np.unravel_index(np.argmax(y), y.shape)]


def shade(e: np.ndarray, scale: float) -> np.ndarray:
    """A white Lambertian sphere's radiance E/pi, exposed by ``scale`` and sRGB-encoded."""
    img = np.nan_to_num(e / np.pi * scale, nan=0.0)
    return (np.clip(linear_to_srgb(np.clip(img, 0, 1).astype(np.float32)), 0, 1) * 255 + 0.5).astype(np.uint8)


def figure(rows) -> Image.Image:
    """Rows of spheres (reference, from the HDR, from its 8-bit copy clipped at p98 with the
    default and with itm off), labelled; each sphere exposed like its reference."""
    cell, label_w, head = 70, 96, 16
    img = Image.new("RGB", (label_w + cell * len(COLUMNS), head + cell * len(rows)), (24, 24, 24))
    draw = ImageDraw.Draw(img)
    for j, title in enumerate(COLUMNS):
        draw.text((label_w + j * cell + 3, 3), title if len(title) < 12 else title[:11], fill=(230, 230, 230))
    for i, (name, spheres) in enumerate(rows):
        y = head + i * cell
        draw.text((4, y + cell // 2 - 6), name, fill=(230, 230, 230))
        for j, sph in enumerate(spheres):
            img.paste(Image.fromarray(sph), (label_w + j * cell + 3, y + 3))
    return img


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--figure", type=Path, default=ROOT / "docs" / "lighting_spheres.png")
    args = ap.parse_args()
    pans = panoramas()
    hdr_rows, ldr_rows, fig_rows = [], [], []
    for name, (pano, known) in pans.items():
        small = downsample_area(pano, 256, 128)
        truth = brute_force_irradiance(small, N)
        sun = sun_truth(small, known)
        ours, lit = renderer_irradiance(pano, N)
        shape, level = shape_and_level(ours, truth)
        hdr_rows.append(f"| {name} | {shape:.1%} | {level:.3f} | {angle(lit.sun.direction, sun):.1f}° |")
        norm = 0.8 / float(np.nanmax(truth / np.pi))
        fig = [shade(brute_force_irradiance(small, FIG_N), norm),
               shade(renderer_irradiance(pano, FIG_N)[0], norm)]
        for curve in CURVES:
            for pc in PERCENTILES:
                img, k = camera_copy(pano, curve, pc)
                on, lon = renderer_irradiance(img, N)
                off, _ = renderer_irradiance(img, N, itm=False)
                s_on, l_on = shape_and_level(on, k * truth)
                s_off, l_off = shape_and_level(off, k * truth)
                d = f"{angle(lon.sun.direction, sun):.1f}°" if lon.sun.found else "none"
                lin = curve in LINEAR_CURVES
                ldr_rows.append(f"| {name} | {curve} | p{pc:g} | {s_on:.1%} | "
                                f"{l_on:.2f}{'' if lin else '*'} | {s_off:.1%} | "
                                f"{l_off:.2f}{'' if lin else '*'} | {d} |")
                if curve == "clip" and pc == 98.0:
                    fig += [shade(renderer_irradiance(img, FIG_N)[0], norm / k),
                            shade(renderer_irradiance(img, FIG_N, itm=False)[0], norm / k)]
        fig_rows.append((name, fig))
        print(f"{name}: done", file=sys.stderr)
    print("| panorama (HDR) | shape | level | sun direction error |\n|---|---|---|---|")
    print("\n".join(hdr_rows))
    print("\n| panorama | curve | exposure | shape (default) | level (default) | shape (itm = false) "
          "| level (itm = false) | sun error (default) |\n|---|---|---|---|---|---|---|---|")
    print("\n".join(ldr_rows))
    figure(fig_rows).save(args.figure, optimize=True)
    print(f"\nwrote {args.figure}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
