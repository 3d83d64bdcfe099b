"""Issue 18, items 2 and the 8-bit shape: what the clipped region says, and what limits the shape.

Run from the repository root: ``.venv/bin/python scripts/lighting_cues.py`` (about two minutes).

1. For the near-saturated region nearest the HDR's sun (the largest one where there is none) of
   each 8-bit copy (hard clip at the 95th, 98th, 99.5th
   percentile; 256x128 as the analysis sees it) of the generated skies and the real panoramas: its
   size (sr), compactness (area over the cap through its farthest pixel), the steepness of its
   unclipped halo (mean luminance 0-3 deg outside its equivalent radius over 10-20 deg outside),
   the contrast of that inner ring to the sky's median, and the ring's median saturation (the cue
   in use, :func:`uwmr.analysis.itm.sun_like_regions`).
2. For the sunny development panoramas: the 8-bit default's shape and level as it is, with the
   HDR's sun direction, with the HDR's sun energy, and with both (the rest of the light unchanged).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from lighting_real import DEV, HELD_OUT, N, load, true_sun

from uwmr.analysis.color import luminance, srgb_to_linear
from uwmr.analysis.equirect import downsample_equirect, equirect_directions, solid_angles
from uwmr.analysis.frame import analyse_frame
from uwmr.analysis.reference import (
    TEST_SKIES,
    analytic_sky,
    brute_force_irradiance,
    camera_copy,
    model_irradiance,
    renderer_irradiance,
    shape_and_level,
    yaw_panorama,
)
from uwmr.analysis.sphere_regions import label_sphere

W, H = 256, 128
PCS = (95.0, 98.0, 99.5)


def cues(small: np.ndarray, sun=None) -> dict | None:
    d, dw = equirect_directions(W, H), np.broadcast_to(solid_angles(W, H), (H, W))
    y = luminance(small)
    mx, mn = small.max(-1), small.min(-1)
    sat = (mx - mn) / np.maximum(mx, 1e-6)
    clipped = y > 0.9
    clipped[H // 2:] = False
    lab, n = label_sphere(clipped)
    if n == 0:
        return None
    areas = np.bincount(lab.ravel(), dw.ravel())[1:]
    pick = 1 + int(np.argmax(areas))  # the largest region, or the one nearest the HDR's sun
    if sun is not None:
        near_sun = np.argsort(-(d[lab > 0] @ sun))[:1]
        pick = int(lab[lab > 0][near_sun][0])
    reg = lab == pick
    a = float(dw[reg].sum())
    c = (d[reg] * dw[reg][:, None]).sum(0)
    c /= np.linalg.norm(c)
    ang = np.degrees(np.arccos(np.clip(d @ c, -1, 1)))
    cap = 2 * math.pi * (1 - math.cos(math.radians(max(float(ang[reg].max()), 0.5))))
    req = math.degrees(math.acos(1 - a / (2 * math.pi)))
    sky = ~clipped & (np.arange(H)[:, None] < H // 2) & (y < 0.9)

    def ring(lo, hi):
        m = sky & (ang >= req + lo) & (ang < req + hi)
        return float((y[m] * dw[m]).sum() / dw[m].sum()) if m.any() else float("nan")

    inner = ring(0, 3)
    near = sky & (ang < req + 10)
    return {"area": a, "compact": a / cap, "steep": inner / ring(10, 20),
            "contrast": inner / float(np.median(y[sky])), "sat": float(np.median(sat[near]))}


def cue_table(cases, title):
    print(f"\n{title}\n\n| sky | sun in HDR | p | area (sr) | compactness | halo steepness | "
          "contrast to sky median | ring saturation |\n|---|---|---|---|---|---|---|---|")
    for name, p, has in cases:
        sun = true_sun(p)[0] if has else None
        for pc in PCS:
            img, _ = camera_copy(p, "clip", pc)
            f = cues(downsample_equirect(srgb_to_linear(img), W, H), sun)
            if f is None:
                continue
            print(f"| {name} | {'yes' if has else 'no'} | {pc:g} | {f['area']:.3f} | {f['compact']:.2f} | "
                  f"{f['steep']:.2f} | {f['contrast']:.2f} | {f['sat']:.2f} |")


def energy_table():
    print("\n| panorama | yaw | p | expansion's sun / HDR's | as is | HDR direction | HDR energy | both |"
          "\n|---|---|---|---|---|---|---|---|")
    for name in DEV[:4]:
        pano = load(name)
        for yaw in (0, 180):
            p = yaw_panorama(pano, yaw)
            truth = brute_force_irradiance(downsample_equirect(p, W, H), N)
            hs = analyse_frame(downsample_equirect(p, W, H)).sun
            for pc in PCS:
                img, k = camera_copy(p, "clip", pc)
                on, lg = renderer_irradiance(img, N)
                s = lg.sun
                irr = np.asarray(s.color) * s.intensity if s.found else np.zeros(3)
                true_irr = np.asarray(hs.color) * hs.intensity * k
                own = s.direction if s.found else hs.direction
                res = [shape_and_level(on, k * truth),
                       shape_and_level(model_irradiance(lg.sh9, hs.direction, irr, N), k * truth),
                       shape_and_level(model_irradiance(lg.sh9, own, true_irr, N), k * truth),
                       shape_and_level(model_irradiance(lg.sh9, hs.direction, true_irr, N), k * truth)]
                ratio = (s.intensity if s.found else 0.0) / (k * hs.intensity)
                print(f"| {name} | {yaw} | {pc:g} | {ratio:.2f} | " +
                      " | ".join(f"{a:.1%} / {b:.2f}" for a, b in res) + " |")


def main() -> int:
    gen = [(spec.name, analytic_sky(spec, 512), True) for spec in TEST_SKIES]
    dev = [(n, load(n), True) for n in DEV]
    dev = [(n, p, true_sun(p)[1] >= 1000.0) for n, p, _ in dev]
    cue_table(gen + dev, "Cues of the clipped region: generated and development")
    energy_table()
    held = [(n, load(n)) for n in HELD_OUT]
    cue_table([(n, p, true_sun(p)[1] >= 1000.0) for n, p in held], "Held out")
    return 0


if __name__ == "__main__":
    sys.exit(main())
