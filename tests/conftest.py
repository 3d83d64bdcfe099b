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
# (uwmr.gl.utils.set_uniform); child processes (distributed renders) inherit it.
os.environ.setdefault("UWMR_STRICT_UNIFORMS", "1")


#: Test files that never make a GL context (numpy references, file formats, the schema, the
#: import graph), and files in which only the tests taking the ``ctx`` fixture make one.
NO_GL_FILES = {"test_analysis.py", "test_architecture.py", "test_fog_reference.py", "test_scene.py",
               "test_schema_rules.py", "test_spherical.py", "test_video.py", "test_water_reference.py"}
CTX_ONLY_FILES = {"test_lighting_reference.py"}


#: Tests of ten seconds or more on a loaded 2-core machine (measured, issue 27): marked ``slow``, so
#: that ``make check`` (``-m "not slow and not window and not ray and not xr"``) stays a quick tier.
#: An entry is a test's id up to where it stops (a whole test, or one parameter case of it).
SLOW_TESTS = (
    "test_schema_properties.py::test_every_parameter_at_its_bounds_renders_finite",
    "test_schema_properties.py::test_all_parameters_at_once_at_their_bounds_render_finite",
    "test_schema_properties.py::test_in_range_values_render_finite",
    "test_readme.py::test_still_and_the_readme_set_examples",
    "test_readme.py::test_bench",
    "test_readme.py::test_rigged_model_and_the_animated_example",
    "test_readme.py::test_demo",
    "test_interrupts.py::test_interrupted_export_leaves_the_output_untouched",
    "test_gltf.py::test_gpu_posed_vertices_equal_the_reference_on_generated_files[chain_of_300_joints]",
    "test_viewer.py::test_export_runs_while_the_window_keeps_drawing",
    "test_cli.py::test_bad_input_gets_one_line_and_no_output[render-.mp4]",
    "test_cli.py::test_bad_input_gets_one_line_and_no_output[still-.png]",
    "test_cli.py::test_bench_json_reports_the_table1_rows_per_grid",
    "test_budget.py::test_caustic_map_updates_every_n_frames",
    "test_camera_match_output.py::test_split_render_keeps_the_grain_of_one_process",
    "test_lighting_reference.py::test_detect_sun_json_reports_the_energy_source",
    "test_codecs.py::test_hevc_chunks_join_without_reencoding",
    "test_lighting_real.py::test_shadow_estimate_abstains_on_real_ground",
    "test_camera_match_cli.py::test_camera_on_the_coral_photo_says_which_half_and_why",
    "test_camera_match_estimate.py::test_real_footage_estimates_are_stated",
    # 18 cases of about 8 s: the quick tier keeps one per blur and one of signal-dependent noise.
    *(f"test_camera_match_estimate.py::test_noise_and_blur_within_20_percent[{case}-"
      for case in ("0.5-2.0", "0.5-10.0", "1.0-2.0", "1.0-5.0", "2.0-5.0", "2.0-10.0")),
    "test_camera_match_estimate.py::test_noise_and_blur_within_20_percent[0.5-5.0-signal]",
    "test_camera_match_estimate.py::test_noise_and_blur_within_20_percent[1.0-10.0-signal]",
)


def pytest_addoption(parser):
    parser.addoption("--update-goldens", action="store_true", help="rewrite tests/goldens/*.png")


def pytest_collection_modifyitems(config, items):
    """Mark ``gpu`` every test that makes an OpenGL context (EGL: a GPU or Mesa's llvmpipe), so that
    ``pytest -m "not gpu"`` runs the rest; ``ray``, ``window`` and ``slow`` are marked in the files."""
    for item in items:
        name = item.path.name
        test_id = item.nodeid.split("/")[-1]
        if any(test_id.startswith(slow) for slow in SLOW_TESTS):
            item.add_marker(pytest.mark.slow)
        if name in NO_GL_FILES:
            continue
        if name not in CTX_ONLY_FILES or "ctx" in item.fixturenames:
            item.add_marker(pytest.mark.gpu)


@pytest.fixture(scope="session")
def ctx():
    from uwmr.gl.context import create_context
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
