"""Helpers of the headset tests: the simulated runtime (skipped with the reason when it is not
built) and ``uwmr xr`` in a subprocess."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def simulated_manifest() -> Path:
    pytest.importorskip("xr", reason="pyopenxr is not installed (pip install 'uwmr[xr]')")
    from uwmr.errors import UwmrError
    from uwmr.xr.runtime import simulated_manifest as manifest
    try:
        return manifest()
    except UwmrError as exc:
        pytest.skip(f"the simulated OpenXR runtime is not built: {exc}")


def api_layer_dir() -> Path:
    """pyopenxr's bundled Khronos layers for this machine."""
    import platform

    import xr
    arch = {"x86_64": "linux_x86_64", "aarch64": "linux_aarch64"}.get(platform.machine(), "linux")
    return Path(xr.__file__).parent / "api_layer" / arch


def xr_env(dump=None, **extra) -> dict:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"), **extra)
    env.pop("DISPLAY", None)
    if dump is not None:  # the Khronos api_dump layer records every call the runtime sees
        env.update(XR_API_LAYER_PATH=str(api_layer_dir()), XR_ENABLE_API_LAYERS="XR_APILAYER_LUNARG_api_dump",
                   XR_API_DUMP_EXPORT_TYPE="text", XR_API_DUMP_FILE_NAME=str(dump))
    return env


def run_xr(args, env=None, timeout=300, prefix=()) -> subprocess.CompletedProcess:
    return subprocess.run([*prefix, sys.executable, "-m", "uwmr", "xr", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=env or xr_env())


def ended_frames(dump: Path) -> list:
    """Per xrEndFrame in an api_dump text file: (layerCount, viewCount of layer 0 or None)."""
    frames, current = [], None
    for line in dump.read_text(errors="replace").splitlines():
        if line.startswith("XrResult xrEndFrame"):
            current = [None, None]
            frames.append(current)
        elif current is not None and "frameEndInfo->layerCount" in line:
            current[0] = int(line.rsplit("=", 1)[1], 0)
        elif current is not None and "frameEndInfo->layers[0]->viewCount" in line:
            current[1] = int(line.rsplit("=", 1)[1], 0)
        elif line.startswith("XrResult ") and not line.startswith("XrResult xrEndFrame"):
            current = None
    return [tuple(f) for f in frames]


def stereo_panorama(path, width=512) -> np.ndarray:
    """A top-bottom stereo equirect (left eye on top) with smooth, clearly different eyes."""
    from PIL import Image
    h = width // 2
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(h) + 0.5) / h
    lon, lat = np.meshgrid(2 * np.pi * (u - 0.5), np.pi * (0.5 - v))
    left = np.stack([0.5 + 0.35 * np.sin(lon), 0.45 + 0.3 * np.sin(lat * 2), 0.5 + 0.3 * np.cos(lon * 2)], -1)
    right = np.stack([0.5 - 0.3 * np.cos(lon * 2), 0.5 + 0.35 * np.cos(lon), 0.45 - 0.3 * np.sin(lat * 2)], -1)
    image = np.round(np.concatenate([left, right], 0) * 255).astype(np.uint8)
    Image.fromarray(image).save(path)
    return image


def equirect_lookup(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Bilinear lookup of an (h, w, 3) equirect image in world directions (ARCHITECTURE's mapping):
    longitude wraps, latitude clamps."""
    h, w = image.shape[:2]
    lon = np.arctan2(dirs[..., 0], -dirs[..., 2])
    lat = np.arcsin(np.clip(dirs[..., 1], -1, 1))
    x = (lon / (2 * np.pi) + 0.5) * w - 0.5
    y = np.clip((0.5 - lat / np.pi) * h - 0.5, 0, h - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    y1 = np.minimum(y0 + 1, h - 1)
    img = image.astype(float)
    a, b = img[y0, x0 % w], img[y0, (x0 + 1) % w]
    c, d = img[y1, x0 % w], img[y1, (x0 + 1) % w]
    return (a * (1 - fx) + b * fx) * (1 - fy) + (c * (1 - fx) + d * fx) * fy
