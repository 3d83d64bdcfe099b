"""The real-panorama tables of docs/LIGHTING.md (issue 18): seven Poly Haven skies in ../shared/data.

Run from the repository root: ``.venv/bin/python scripts/lighting_real.py``. For every panorama at
camera yaws 0 and 180 deg: the white sphere lit from the HDR and from its 8-bit copies (hard clip at
the 95th, 98th and 99.5th luminance percentile, sRGB) with the default and with ``itm = false``,
against the brute-force truth; the sun's direction error of the 8-bit default; where the sun's
energy came from (``uwmr.analysis.shadows.sun_energy``) and the shadow estimate against the HDR's
sun. The development part (used for every choice) and the held-out part are printed apart.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

from uwmr.analysis.color import luminance
from uwmr.analysis.equirect import downsample_equirect, equirect_directions, solid_angles
from uwmr.analysis.frame import analyse_frame
from uwmr.analysis.reference import (
    brute_force_irradiance,
    camera_copy,
    renderer_irradiance,
    shape_and_level,
    sphere_normals,
    yaw_panorama,
)
from uwmr.analysis.shadows import sun_energy

HDRI = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "hdri"
DEV = ("quarry_01", "hilly_terrain_01", "kloppenheim_05", "immenstadter_horn", "aristea_wreck_puresky")
HELD_OUT = ("chinese_garden", "kloofendal_overcast")
#: A sun is "in the frame" when its peak is this many times the median (aristea 135, overcast 6).
SUN_CONTRAST = 1000.0
YAWS = (0, 180)
PERCENTILES = (95.0, 98.0, 99.5)
N = sphere_normals(24)


def load(name: str) -> np.ndarray:
    from uwmr.video.reader import VideoSource

    with VideoSource(HDRI / f"{name}_1k.hdr") as src:
        return downsample_equirect(src.frame_at(0)[..., :3], 512, 256)


def angle(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return math.degrees(math.acos(float(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1))))


def true_sun(p: np.ndarray):
    """The luminance-weighted centroid of the pixels >= half the peak, and peak / median."""
    y = luminance(p)
    m = y >= 0.5 * y.max()
    d = (equirect_directions(*p.shape[1::-1])[m] * (y * solid_angles(*p.shape[1::-1]))[m][:, None]).sum(0)
    return d / np.linalg.norm(d), float(y.max() / np.median(y))


def rows(names):
    out = []
    for name in names:
        pano = load(name)
        for yaw in YAWS:
            p = yaw_panorama(pano, yaw)
            truth = brute_force_irradiance(downsample_equirect(p, 256, 128), N)
            sd, contrast = true_sun(p)
            has_sun = contrast >= SUN_CONTRAST
            hdr = shape_and_level(renderer_irradiance(p, N)[0], truth)
            lit_hdr = analyse_frame(downsample_equirect(p, 256, 128)).sun
            r = {"name": name, "yaw": yaw, "sun": has_sun, "hdr": hdr, "el": math.degrees(math.asin(sd[1]))}
            for pc in PERCENTILES:
                img, k = camera_copy(p, "clip", pc)
                on, lon = renderer_irradiance(img, N)
                off, _ = renderer_irradiance(img, N, itm=False)
                err = angle(lon.sun.direction, sd) if (lon.sun.found and has_sun) else None
                _, sh, source = sun_energy(img)
                ratio = None
                if sh.irradiance is not None and lit_hdr.found and has_sun:
                    ratio = float(luminance(sh.irradiance)) / (k * lit_hdr.intensity)
                r[pc] = {"on": shape_and_level(on, k * truth), "off": shape_and_level(off, k * truth),
                         "found": lon.sun.found, "err": err, "source": source, "pairs": sh.pairs,
                         "shadow": ratio}
            out.append(r)
            print(f"{name} yaw {yaw}: done", file=sys.stderr)
    return out


def table(rs, title):
    print(f"\n#### {title}\n")
    print("| panorama | yaw | HDR shape / level | 8-bit p98 default: shape / level | itm = false | "
          "sun error (p95 / p98 / p99.5) | energy source (p98) | shadows / HDR sun (p98) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rs:
        q = r[98.0]
        errs = " / ".join("–" if r[pc]["err"] is None else f"{r[pc]['err']:.1f}°" for pc in PERCENTILES)
        if not r["sun"]:
            errs = "no sun in the HDR"
        sh = "–" if q["shadow"] is None else f"{q['shadow']:.2f}"
        print(f"| {r['name']} | {r['yaw']} | {r['hdr'][0]:.1%} / {r['hdr'][1]:.3f} | "
              f"{q['on'][0]:.1%} / {q['on'][1]:.2f} | {q['off'][0]:.1%} / {q['off'][1]:.2f} | {errs} | "
              f"{q['source']} ({q['pairs']} pairs) | {sh} |")


def summary(rs, title):
    cases = [(r, r[pc]) for r in rs for pc in PERCENTILES]
    lv = np.array([c["on"][1] for _, c in cases])
    sh = np.array([c["on"][0] for _, c in cases])
    sunless = [(c["on"][1], c["off"][1]) for r, c in cases if not r["sun"]]
    worse = sum(abs(a - 1) > abs(b - 1) + 0.05 for a, b in sunless)
    hdr_ok = sum(r["hdr"][0] <= 0.03 and abs(r["hdr"][1] - 1) <= 0.05 for r in rs)
    shadow = [c["shadow"] for _, c in cases if c["shadow"] is not None]
    within = sum(1 / 1.5 <= s <= 1.5 for s in shadow)
    abstained = sum(c["source"] != "shadows" for _, c in cases)
    print(f"\n{title}: HDR within 3 % / 5 %: {hdr_ok} of {len(rs)}; 8-bit default (3 exposures x "
          f"{len(rs)}): level within ±25 % {np.mean(np.abs(lv - 1) <= 0.25):.0%}, within x1.5 "
          f"{np.mean((lv >= 1 / 1.5) & (lv <= 1.5)):.0%} (range {lv.min():.2f}-{lv.max():.2f}), shape <= 15 % "
          f"{np.mean(sh <= 0.15):.0%}; sunless cases worse than itm = false by > 5 %: {worse} of "
          f"{len(sunless)}; shadow estimates within x1.5: {within} of {len(shadow)} "
          f"(abstained on {abstained} of {len(cases)})")


def main() -> int:
    if not HDRI.exists():
        print(f"note: {HDRI} not found", file=sys.stderr)
        return 1
    dev, held = rows(DEV), rows(HELD_OUT)
    table(dev, "Development part (every choice was made on these)")
    table(held, "Held-out part (not looked at while choosing)")
    summary(dev, "development")
    summary(held, "held-out")
    summary(dev + held, "all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
