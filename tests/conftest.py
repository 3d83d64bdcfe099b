"""Shared fixtures: one headless GL context, the shared test data, reference-image comparison."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / "shared" / "data"
GOLDENS = Path(__file__).with_name("goldens")
FAILURES = Path(__file__).with_name("_failures")

# A uniform name that no shader of its program declares (a typo) fails the test that sets it
# (uwmr.render.gl_utils.set_uniform); child processes (distributed renders) inherit it.
os.environ.setdefault("UWMR_STRICT_UNIFORMS", "1")


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", help="rewrite tests/goldens/*.png")


@pytest.fixture(scope="session")
def ctx():
    from uwmr.render.context import create_context
    return create_context()


@pytest.fixture
def shared_data():
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared test data not found at {SHARED_DATA} (only in the project's workspace)")
    return SHARED_DATA


@pytest.fixture
def golden(request):
    """``golden(name, image)`` compares an RGB(A) uint8 image with tests/goldens/NAME.png.

    Tolerance: a pixel differs when a channel is off by more than ``atol`` (3 levels); at most
    ``max_share`` of the pixels may differ. On failure the diff image is written to tests/_failures.
    """
    from PIL import Image

    def check(name: str, image: np.ndarray, atol: int = 3, max_share: float = 0.005):
        path = GOLDENS / f"{name}.png"
        rgb = np.ascontiguousarray(image[..., :3])
        if request.config.getoption("--update-goldens") or not path.exists():
            GOLDENS.mkdir(exist_ok=True)
            Image.fromarray(rgb).save(path)
            if not request.config.getoption("--update-goldens"):
                pytest.fail(f"golden {path.name} did not exist; written now, check it and rerun")
            return
        ref = np.asarray(Image.open(path).convert("RGB"))
        assert ref.shape == rgb.shape, f"{name}: size {rgb.shape} != golden {ref.shape}"
        diff = np.abs(ref.astype(int) - rgb.astype(int)).max(axis=2)
        share = float((diff > atol).mean())
        if share > max_share:
            FAILURES.mkdir(exist_ok=True)
            Image.fromarray(rgb).save(FAILURES / f"{name}.actual.png")
            Image.fromarray(np.clip(diff * 8, 0, 255).astype(np.uint8)).save(FAILURES / f"{name}.diff.png")
            pytest.fail(f"{name}: {share:.2%} of pixels differ by more than {atol} levels "
                        f"(allowed {max_share:.2%}); see {FAILURES}")
    return check
