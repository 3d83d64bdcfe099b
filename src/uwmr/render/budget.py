"""The software-renderer budget (issue 5): on a CPU renderer the costly passes are scaled down so an
export keeps pace with decoding and encoding, while the look stays the same.

``output.quality = "auto"`` applies :data:`SOFTWARE_BUDGET` on llvmpipe/softpipe and nothing on a
GPU; ``"fast"`` applies it everywhere; ``"full"`` never. Each entry caps a parameter (the scene's
value is kept when it is already cheaper), so a user's lower setting is never raised.

Why these caps (``uwmr bench`` on 2-core llvmpipe, docs/PERFORMANCE.md): the caustic map is bound
by its triangle count (grid 256: 131k triangles, 45-60 ms; grid 128: 15-25 ms) and the water texture
by sin/cos per texel (256²: 15-24 ms; 128²: 4-6 ms), and rendering both every second frame halves
them again while the pattern still moves at 15 Hz; the shadow map is 2048² (6 ms) where 1024²
shows the same soft shadow at this view size; god rays at 0.2 scale with 20 steps cost a third of
0.25 with 32, and they are smooth light shafts that the upsampling blurs anyway; see also
:data:`SOFTWARE_OFF`.
"""

from __future__ import annotations

from ..scene import Scene

#: (section, key, cap): the parameter is min(scene value, cap).
SOFTWARE_BUDGET = (
    ("water", "resolution", 128),
    ("caustics", "grid", 128),
    ("lighting", "shadow_map_size", 1024),
    ("godrays", "scale", 0.2),
    ("godrays", "steps", 20),
)
#: Raised to at least this (the update interval of the water and caustics).
SOFTWARE_UPDATE_EVERY = 2
#: Switched off under the budget: (section, key). A 4-tap shadow filter doubled the ground-shadow
#: cost of the 720p composite (12 -> 32 ms with shadows); depth-aware god-ray upsampling cost 18 ms
#: of a 26 ms output pass on llvmpipe, which runs its bilateral path for every pixel.
SOFTWARE_OFF = (("lighting", "soft_shadows"), ("godrays", "bilateral"))


def is_software(renderer_name: str) -> bool:
    name = renderer_name.lower()
    return "llvmpipe" in name or "softpipe" in name or "swrast" in name


def capped(scene: Scene, software: bool) -> list[str]:
    """The given parameters (:attr:`Scene.given`) that the budget changes, as ``"key: V -> C"``."""
    budget = budgeted(scene, software)
    keys = [(s, k) for s, k, _ in SOFTWARE_BUDGET] + [("caustics", "update_every")] + list(SOFTWARE_OFF)
    out = []
    for section, key in keys:
        old, new = getattr(getattr(scene, section), key), getattr(getattr(budget, section), key)
        if f"{section}.{key}" in scene.given and old != new:
            show = (lambda v: str(v).lower()) if isinstance(old, bool) else (lambda v: f"{v:g}")
            out.append(f"{section}.{key} {show(old)} -> {show(new)}")
    return out


def budgeted(scene: Scene, software: bool) -> Scene:
    """The scene to render: ``scene`` itself, or a copy within the budget."""
    q = scene.output.quality
    if q == "full" or (q == "auto" and not software):
        return scene
    out = scene.copy()
    for section, key, cap in SOFTWARE_BUDGET:
        sec = getattr(out, section)
        setattr(sec, key, min(getattr(sec, key), cap))
    out.caustics.update_every = max(out.caustics.update_every, SOFTWARE_UPDATE_EVERY)
    for section, key in SOFTWARE_OFF:
        setattr(getattr(out, section), key, False)
    return out
