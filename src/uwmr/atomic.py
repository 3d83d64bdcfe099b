"""Files written whole or not at all: under a hidden temporary name beside the target, renamed into
place when complete, so an error or Ctrl-C never leaves a half file at the final path."""

from __future__ import annotations

import os
from pathlib import Path


def write_atomically(path, write, keep_suffix: bool = False) -> Path:
    """Call ``write(tmp)`` for a temporary ``.NAME.part`` beside ``path``, then rename it to ``path``.

    ``keep_suffix`` keeps the extension at the end (``.NAME.part.png``) for writers that pick the
    format from it. The temporary file is removed when ``write`` raises."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.part{path.suffix if keep_suffix else ''}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
