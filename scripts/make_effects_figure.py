"""Regenerate docs/effects.jpg: one frame of the demo with no underwater effects (MR360), each effect
alone, and all together (the paper's Figure 1), plus the caustics under a sun behind the camera,
a crop close to a fish with camera matching off and on (issue 19), and particles matched to the
footage (issue 26): generated footage of the coral panorama with particles, the ones the estimate
found ringed, beside the clean panorama with the virtual particles auto mode made from them.

Run from the repository root: ``.venv/bin/python scripts/make_effects_figure.py [--time T] [--size WxH]``.
"""

import argparse
import sys
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from uwmr import api
from uwmr.gl.context import create_context
from uwmr.render.pipeline import Renderer
from uwmr.scene import apply_override

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the tests' generated particle footage (tests/particle_footage.py)
EFFECTS = ("caustics", "godrays", "fog", "particles")
# The detected sun of the demo is ahead of the camera, so the fish are backlit and show caustics only
# on their backs; the last two panels light the same frame with a manual sun behind the camera.
# Irradiance 1 x the demo's sun_intensity 7.5: the same light as before the demo's scales were raised.
SUN_BEHIND = ["lighting.detect_sun=false", "lighting.sun_direction=[0.3,0.8,0.5]",
              "lighting.manual_sun_irradiance=1.0"]
PANELS = [("MR360 (no underwater effects)", "mr360", (), []),
          ("caustics", "underwater", ("caustics",), []),
          ("god rays", "underwater", ("godrays",), []),
          ("fog", "underwater", ("fog",), []),
          ("particles", "underwater", ("particles",), []),
          ("all (underwater)", "underwater", EFFECTS, []),
          ("MR360, manual sun behind the camera", "mr360", (), SUN_BEHIND),
          ("caustics, manual sun behind the camera", "underwater", ("caustics",), SUN_BEHIND)]


def labelled(tile, label: str):
    draw = ImageDraw.Draw(tile)
    draw.rectangle((0, 0, 8 + 7 * len(label), 18), fill=(0, 0, 0))
    draw.text((4, 3), label, fill=(255, 255, 255))
    return tile


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--time", type=float, default=1.0, help="demo time in seconds (default 1)")
    parser.add_argument("--size", default="480x270", help="size of each panel (default 480x270)")
    parser.add_argument("--set", action="append", default=["camera.fov=55", "camera.yaw=12", "camera.pitch=-4"],
                        dest="overrides", metavar="KEY=VALUE",
                        help="scene overrides (default: a 55° view of the fish)")
    parser.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "effects.jpg")
    args = parser.parse_args()
    ctx = create_context()

    def render(size, mode, overrides, only):
        scene = api.build_scene(size=size, mode=mode, overrides=args.overrides + overrides)
        for e in EFFECTS:
            apply_override(scene, f"{e}.enabled={str(e in only).lower()}")
        with api.open_video(scene) as src:
            renderer = Renderer(ctx, scene)
            try:
                return renderer.render(src.frame_at(args.time), args.time)[..., :3]
            finally:
                renderer.release()

    tiles = [labelled(Image.fromarray(np.ascontiguousarray(render(args.size, mode, extra, only))), label)
             for label, mode, only, extra in PANELS]
    w, h = tiles[0].size
    # Camera matching (issue 19): the whole look at twice the panel size, off and on, a w x h/2 crop
    # around the fish the matching changed most (the median of its changed pixels), shown at 2x.
    big = f"{2 * w}x{2 * h}"
    off, on = (render(big, "underwater", [f"camera_match.mode={m}"], EFFECTS) for m in ("off", "auto"))
    ys, xs = np.nonzero(np.abs(on.astype(int) - off.astype(int)).max(axis=2) > 8)
    y0 = int(np.clip(np.median(ys) - h // 4, 0, 2 * h - h // 2))
    x0 = int(np.clip(np.median(xs) - w // 2, 0, 2 * w - w))
    for img, label in ((off, "camera matching off (crop, 4x)"), (on, "camera matching on: the footage's blur and grain")):
        crop = Image.fromarray(np.ascontiguousarray(img[y0:y0 + h // 2, x0:x0 + w])).resize((2 * w, h), Image.NEAREST)
        tiles.append(labelled(crop, label))
    tiles += particle_tiles(ctx, w, h)
    sheet = Image.new("RGB", (4 * w, 4 * h))
    for i, tile in enumerate(tiles[:8]):
        sheet.paste(tile, ((i % 4) * w, (i // 4) * h))
    sheet.paste(tiles[8], (0, 2 * h))
    sheet.paste(tiles[9], (2 * w, 2 * h))
    sheet.paste(tiles[10], (0, 3 * h))
    sheet.paste(tiles[11], (2 * w, 3 * h))
    sheet.save(args.output, quality=90, optimize=True)  # a JPEG: the photo sheet is 1.9 MB as a PNG
    print(f"wrote {args.output}")
    return 0


def particle_tiles(ctx, w: int, h: int) -> list:
    """Two 2w x h tiles (issue 26): the footage's particles ringed, and auto mode's virtual ones over
    the clean panorama (both the central rows of a 2w x w equirect view)."""
    from tests import particle_footage as F

    from uwmr.scene import scene_from_dict
    from uwmr.viewer.debug import ring_particles
    ew, eh = 2 * w, w
    frames = F.frames(w=ew, h=eh, n=7, density=60.0, diameter=1.2, contrast=45.0, drift=(6.0, -4.0))
    clean = F.frames(w=ew, h=eh, n=1, still=True)[0]
    scene = scene_from_dict({"output": {"width": ew, "height": eh, "fps": F.FPS},
                             "camera": {"projection": "equirect"}, "fog": {"enabled": False},
                             "godrays": {"enabled": False}, "caustics": {"enabled": False}})
    renderer = Renderer(ctx, scene)
    try:
        for k, img in enumerate(frames[:-1]):
            renderer.render(np.dstack([img, np.full(img.shape[:2], 255, np.uint8)]), k / F.FPS, k)
        est = renderer.last_frame.particle_estimate
        t = (len(frames) - 1) / F.FPS
        virtual = renderer.render(np.dstack([clean, np.full(clean.shape[:2], 255, np.uint8)]), t, len(frames) - 1)
    finally:
        renderer.release()
    ringed = ring_particles(frames[-2], est.detections[-1], color=(255, 70, 40))
    y0 = (eh - h) // 2
    return [labelled(Image.fromarray(np.ascontiguousarray(ringed[y0:y0 + h])),
                     f"footage particles found (ringed): {est.density:.0f}/sr, {est.diameter:.1f} deg, "
                     f"drift [{est.drift[0]:+.1f}, {est.drift[1]:+.1f}] deg/s"),
            labelled(Image.fromarray(np.ascontiguousarray(virtual[y0:y0 + h, :, :3])),
                     "particles.mode = auto: virtual particles made from them, over the clean panorama")]


if __name__ == "__main__":
    sys.exit(main())
