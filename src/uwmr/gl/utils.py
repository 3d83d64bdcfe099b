"""Small helpers for uniforms and textures shared by the passes."""

from __future__ import annotations

import numpy as np

GL_SRGB8_ALPHA8 = 0x8C43
LINEAR_MIPMAP_LINEAR, LINEAR, NEAREST = 0x2703, 0x2601, 0x2600


def build_mipmaps(tex) -> None:
    """Rebuild ``tex``'s mip chain and sample it trilinearly."""
    tex.build_mipmaps()
    tex.filter = (LINEAR_MIPMAP_LINEAR, LINEAR)


def set_uniform(prog, name: str, value) -> None:
    """Set a uniform if the program uses it (drivers drop unused ones), matrices column-major."""
    if name not in prog:
        return
    arr = np.asarray(value, dtype=np.float32) if not isinstance(value, (int, bool)) else value
    if isinstance(arr, np.ndarray) and arr.ndim == 2 and arr.shape[0] == arr.shape[1]:
        prog[name].write(np.ascontiguousarray(arr.T).tobytes())
    elif isinstance(arr, np.ndarray) and arr.ndim == 2:
        prog[name].write(np.ascontiguousarray(arr).tobytes())
    elif isinstance(arr, np.ndarray):
        prog[name].value = tuple(arr.tolist()) if arr.ndim == 1 else float(arr)
    else:
        prog[name].value = int(value)


def rgba8_texture(ctx, image: np.ndarray, srgb: bool, mipmaps: bool = True, flip: bool = False):
    """An RGBA8 texture from an (h, w, 4) uint8 array (sRGB-decoding when ``srgb``)."""
    img = np.ascontiguousarray(image[::-1] if flip else image)
    h, w = img.shape[:2]
    tex = ctx.texture((w, h), 4, img.tobytes(), internal_format=GL_SRGB8_ALPHA8 if srgb else None)
    if mipmaps:
        build_mipmaps(tex)
    # No anisotropic filtering: on llvmpipe (Mesa 22.3) it made some frames of the object pass take
    # 0.5-130 s instead of 5-8 ms (measured on the demo), and it breaks textureGrad.
    return tex
