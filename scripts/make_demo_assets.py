"""Regenerate the built-in demo assets in src/uwmr/assets/ from ../shared/data (downscaled copies).

Run from the repository root: ``.venv/bin/python scripts/make_demo_assets.py``. The sources and their
licences are listed in src/uwmr/assets/ATTRIBUTION.md.
"""

import json
import shutil
import sys
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
ASSETS = ROOT / "src" / "uwmr" / "assets"
MAX_TEXTURE = 1024


def main() -> int:
    if not DATA.is_dir():
        print(f"error: {DATA} not found; the demo assets are made from the shared test data", file=sys.stderr)
        return 1
    # The top eye of the over/under stereo photo (rows 0-1023), a 2:1 equirectangular frame.
    coral = Image.open(DATA / "panoramas" / "coral.jpg").convert("RGB")
    coral.crop((0, 0, coral.width, coral.height // 2)).save(ASSETS / "coral_top.jpg", quality=90)

    src = DATA / "models" / "red_finned_fish"
    dst = ASSETS / "red_finned_fish"
    (dst / "textures").mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src / "scene.bin", dst / "scene.bin")
    gltf = json.loads((src / "scene.gltf").read_text())
    for image in gltf["images"]:
        name = image["uri"]
        img = Image.open(src / name)
        if "baseColor" in name:
            img = img.convert("RGBA")
            rgb = img.convert("RGB").resize((MAX_TEXTURE, MAX_TEXTURE), Image.Resampling.BOX)
            # Keep alpha 1 wherever any source texel of the block was opaque: the material's
            # alphaCutoff is 1.0, so averaged alpha at UV-island borders would punch holes.
            alpha = img.getchannel("A").reduce(img.width // MAX_TEXTURE)
            out = rgb.convert("RGBA")
            out.putalpha(alpha)
        else:
            out = img.convert("RGB").resize((MAX_TEXTURE, MAX_TEXTURE), Image.Resampling.BOX)
        out.save(dst / name, optimize=True)
    (dst / "scene.gltf").write_text(json.dumps(gltf, indent=1))
    print(f"wrote {ASSETS}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
