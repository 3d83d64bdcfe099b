"""Export from the window: ``uwmr render`` in a child process, so the window keeps drawing.

The child gets the current scene as a temporary TOML file (the same file ``uwmr render`` reads)
and reports progress as ``progress DONE TOTAL`` lines on stdout (``--progress-lines``).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
from pathlib import Path

from ..scene import Scene, save_scene


class ExportJob:
    """One running export. Poll :attr:`done`, :attr:`total`, :attr:`finished`, :attr:`error`."""

    def __init__(self, scene: Scene, output, duration: float | None = None):
        self.output = Path(output)
        self.done, self.total = 0, 0
        self.finished = False
        self.error = None
        fd, self._scene_file = tempfile.mkstemp(prefix="uwmr-export-", suffix=".toml")
        os.close(fd)
        save_scene(scene, self._scene_file)
        cmd = [sys.executable, "-m", "uwmr", "render", self._scene_file, "-o", str(self.output),
               "--progress-lines"]
        if duration is not None:
            cmd += ["--duration", repr(float(duration))]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        self._thread = threading.Thread(target=self._watch, name="uwmr-export", daemon=True)
        self._thread.start()

    def _watch(self) -> None:
        for line in self.proc.stdout:
            parts = line.split()
            if len(parts) == 3 and parts[0] == "progress":
                self.done, self.total = int(parts[1]), int(parts[2])
        err = self.proc.stderr.read()
        code = self.proc.wait()
        if code != 0:
            lines = [ln for ln in err.strip().splitlines() if ln.strip()]
            self.error = lines[-1] if lines else f"export failed (exit code {code})"
        try:
            os.unlink(self._scene_file)
        except OSError:
            pass
        self.finished = True

    @property
    def fraction(self) -> float:
        return self.done / self.total if self.total else 0.0

    def cancel(self) -> None:
        """Stop the export; the child removes its partial file (SIGINT, as Ctrl-C)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def wait(self, timeout: float | None = None) -> bool:
        self._thread.join(timeout)
        return self.finished
