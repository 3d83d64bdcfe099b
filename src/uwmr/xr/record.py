"""``uwmr xr --record DIR``: what each eye showed, frame by frame.

``frame_00000_left.png`` / ``_right.png``: the swapchain image's half read back before it was
released, top row at the top as the eye sees it; ``frame_00000.json``: ``display_time`` (ns, the
runtime's ``XrTime``), ``video_time`` (s) and per view its ``pose`` {``position`` [x, y, z] m,
``orientation`` [x, y, z, w]} and ``fov`` {``angle_left``, ``angle_right``, ``angle_up``,
``angle_down``} in radians, as OpenXR gives them; ``hands``: each controller's aim ``pose``
(``null`` when untracked), ``trigger`` and ``grip``. Every file is written under a temporary name and
renamed, so none is ever half-written.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..atomic import write_atomically
from ..errors import InputError

EYE_NAMES = ("left", "right")


def check_record_dir(path) -> Path:
    """The recording folder, made when missing (its parent must exist); one line otherwise."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"--record {path}: is a file, expected a folder")
    if not path.exists():
        if not path.resolve().parent.is_dir():
            raise InputError(f"--record {path}: the folder {path.resolve().parent} does not exist")
        path.mkdir()
    if not os.access(path, os.W_OK):
        raise InputError(f"--record {path}: the folder is not writable")
    return path


class Recorder:
    """Writes one recorded frame at a time into ``folder``."""

    def __init__(self, folder):
        self.folder = check_record_dir(folder)
        self.count = 0

    def write(self, images, display_time: int, video_time: float, eyes, hands=()) -> None:
        """``images``: per view an (h, w, 3) uint8 array, top row first; ``eyes``: the
        :class:`~uwmr.xr.views.EyeView` each was drawn with; ``hands``: the controllers
        (:class:`~uwmr.xr.interaction.Hand`, left then right), written as ``hands``."""
        from PIL import Image
        stem = f"frame_{self.count:05d}"
        for name, image in zip(EYE_NAMES, images):
            write_atomically(self.folder / f"{stem}_{name}.png",
                             lambda tmp, image=image: Image.fromarray(image).save(tmp, format="PNG"),
                             keep_suffix=True)
        meta = {"display_time": int(display_time), "video_time": float(video_time),
                "views": [dict(eye=name, **eye.to_dict()) for name, eye in zip(EYE_NAMES, eyes)],
                "hands": [hand.to_dict() for hand in hands]}
        write_atomically(self.folder / f"{stem}.json", lambda tmp: tmp.write_text(json.dumps(meta, indent=1)),
                         keep_suffix=True)
        self.count += 1
