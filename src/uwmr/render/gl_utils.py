"""Small helpers for uniforms and textures shared by the passes."""

from __future__ import annotations

import os
import re

import numpy as np

GL_SRGB8_ALPHA8 = 0x8C43
LINEAR_MIPMAP_LINEAR, LINEAR, NEAREST = 0x2703, 0x2601, 0x2600


def build_mipmaps(tex) -> None:
    """Rebuild ``tex``'s mip chain and sample it trilinearly."""
    tex.build_mipmaps()
    tex.filter = (LINEAR_MIPMAP_LINEAR, LINEAR)


#: Per program (its GL name), the uniforms its composed shader sources declare (see
#: :func:`declare_uniforms`): a name the linker dropped as unused is in it, a misspelt one is not.
_DECLARED: dict = {}
_UNIFORM = re.compile(r"^\s*uniform\s+\w+\s+([^;]+);", re.M)


def declare_uniforms(prog, sources) -> None:
    """Record the uniforms declared in ``sources`` (the composed GLSL of ``prog``'s stages)."""
    names = set()
    for src in sources:
        for decl in _UNIFORM.findall(src):
            names.update(n.split("[")[0].strip() for n in decl.split(","))
    _DECLARED[prog.glo] = frozenset(names)


def declares(prog, name: str) -> bool:
    """Whether ``prog``'s shaders declare uniform ``name`` (used or not); True when unknown."""
    declared = _DECLARED.get(prog.glo)
    return declared is None or name in declared


def strict_uniforms() -> bool:
    """Whether :func:`set_uniform` raises on a name the program's shaders do not declare
    (``UWMR_STRICT_UNIFORMS=1``; the test suite sets it)."""
    return os.environ.get("UWMR_STRICT_UNIFORMS") == "1"


def set_uniform(prog, name: str, value) -> None:
    """Set a uniform if the program uses it (drivers drop unused ones), matrices column-major.

    A name that the program's shaders do not declare at all is a typo: with
    :func:`strict_uniforms` it raises ``KeyError`` (a uniform that is declared but compiled out,
    e.g. inside a switched-off ``#if``, is skipped silently)."""
    if name not in prog:
        declared = _DECLARED.get(prog.glo)
        if declared is not None and name not in declared and strict_uniforms():
            raise KeyError(f"uniform {name!r} is not declared in the shaders of this program "
                           f"(declared: {', '.join(sorted(declared))})")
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
