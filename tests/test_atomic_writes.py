"""Writes that fail part-way leave nothing behind (issue 27): a still, a recorded headset frame and
the whole-or-nothing writer itself, failing after some bytes are on disk (an encoder or disk error,
Ctrl-C): no hidden ``.NAME.part`` file stays, and a file already at the final path is untouched."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.atomic import write_atomically

FAILURES = [OSError(28, "No space left on device"), KeyboardInterrupt()]
IDS = ["disk-full", "ctrl-c"]


def _failing_save(exc):
    """An ``Image.save`` that writes half a file, then raises ``exc``."""
    def save(self, fp, format=None, **params):
        with open(fp, "wb") as f:
            f.write(b"\x89PNG\r\n\x1a\n" + b"\0" * 1000)
        raise exc
    return save


def _leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if ".part" in p.name)


@pytest.mark.parametrize("exc", FAILURES, ids=IDS)
def test_writer_failing_part_way_leaves_no_part_file_and_the_old_file(tmp_path, exc):
    target = tmp_path / "scene.toml"
    target.write_text("old\n")

    def write(tmp):
        tmp.write_text("half a ")
        raise exc

    with pytest.raises(type(exc)):
        write_atomically(target, write)
    assert _leftovers(tmp_path) == [] and target.read_text() == "old\n"


@pytest.mark.parametrize("exc", FAILURES, ids=IDS)
def test_still_failing_part_way_leaves_no_part_file(ctx, tmp_path, monkeypatch, exc):
    grey = tmp_path / "grey.png"
    Image.fromarray(np.full((64, 128, 3), 110, np.uint8)).save(grey)
    scene = api.build_scene(video=str(grey), size="64x36", overrides=["camera_match.mode=off"])
    out = tmp_path / "still.png"
    monkeypatch.setattr(Image.Image, "save", _failing_save(exc))
    with pytest.raises(type(exc)):
        api.render_still(scene, out, ctx=ctx)
    assert not out.exists() and _leftovers(tmp_path) == []


@pytest.mark.parametrize("exc", FAILURES, ids=IDS)
def test_recorded_headset_frame_failing_part_way_leaves_no_part_file(tmp_path, monkeypatch, exc):
    from uwmr.xr.record import Recorder
    rec = Recorder(tmp_path / "rec")
    eye = np.zeros((8, 8, 3), np.uint8)
    monkeypatch.setattr(Image.Image, "save", _failing_save(exc))
    with pytest.raises(type(exc)):
        rec.write([eye, eye], 1, 0.0, [])
    assert _leftovers(tmp_path / "rec") == [] and not any((tmp_path / "rec").iterdir())
