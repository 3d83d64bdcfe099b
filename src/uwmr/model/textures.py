"""Texture images as RGBA uint8 arrays, downscaled on load (shared by the glTF and trimesh loaders)."""

from __future__ import annotations

import warnings

import numpy as np
from PIL import Image


def texture_array(img, max_size: int) -> np.ndarray | None:
    """A PIL texture as RGBA uint8, downscaled so its longer side is at most ``max_size``."""
    if img is None:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", Image.DecompressionBombWarning)
        img.load()
    scale = max(img.size) / max_size
    if scale <= 1:
        return np.asarray(img.convert("RGBA"), dtype=np.uint8)
    size = (max(1, round(img.width / scale)), max(1, round(img.height / scale)))
    if img.mode not in ("RGB", "RGBA", "L", "LA"):
        img = img.convert("RGBA")  # palette, 16-bit, CMYK: into a mode that reduce() takes
    # A box average by the integer part of the scale first, in the image's own mode (for an 8K
    # texture 15x cheaper than converting it whole), then a box resize to the exact size.
    f = (max(1, min(int(scale), img.width)), max(1, min(int(scale), img.height)))
    colour = img if img.mode in ("RGB", "L") else Image.merge(
        "RGB" if img.mode == "RGBA" else "L", img.split()[:-1])  # colour averaged without alpha weights
    rgb = colour.reduce(f).convert("RGB").resize(size, Image.Resampling.BOX)
    out = rgb.convert("RGBA")
    if img.mode in ("RGBA", "LA"):
        # Alpha keeps the block maximum, so UV islands of an alpha-MASK texture keep alpha 1 at
        # their borders (a cutoff of 1.0, as in the demo fish, would eat averaged edges).
        a = np.asarray(img.getchannel("A"))
        h, w = a.shape[0] // f[1] * f[1], a.shape[1] // f[0] * f[0]
        a = a[:h, :w].reshape(h // f[1], f[1], w // f[0], f[0]).max(axis=(1, 3))
        out.putalpha(Image.fromarray(np.ascontiguousarray(a)).resize(size, Image.Resampling.NEAREST))
    return np.asarray(out, dtype=np.uint8)
