"""A headset session from the window: ``uwmr xr`` in a child process, so the window keeps its
preview, with every parameter the panel changes streamed to it (``key=value`` lines on its stdin,
``--param-stream``), so that parameters stay live in both.

The child gets the current scene as a temporary TOML file (as an export does), reports
``applied FRAME KEY=VALUE`` on stdout for each change it took, and is stopped with SIGINT (the
session ends cleanly, STOPPING -> IDLE -> EXITING).
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading

from ..scene import Scene, save_scene


def toml_value(value) -> str:
    """``value`` as the TOML text ``--set`` reads."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else "nan"
    if isinstance(value, int):
        return str(value)
    return json.dumps(str(value))  # a TOML basic string


class HeadsetJob:
    """One running headset session. Poll :attr:`focused`, :attr:`finished`, :attr:`error`,
    :attr:`applied` (the changes the session took, as ``(frame, "key=value")``)."""

    def __init__(self, scene: Scene, runtime: str = "system", extra_args=()):
        self.focused = False
        self.finished = False
        self.error = None
        self.returncode = None
        self.applied: list = []
        self.summary = ""
        fd, self._scene_file = tempfile.mkstemp(prefix="uwmr-xr-", suffix=".toml")
        os.close(fd)
        save_scene(scene, self._scene_file)
        cmd = [sys.executable, "-m", "uwmr", "xr", self._scene_file, "--runtime", runtime,
               "--param-stream", *map(str, extra_args)]
        self.proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.PIPE, text=True, bufsize=1)
        self._lock = threading.Lock()
        self._err = []
        self._threads = [threading.Thread(target=self._watch_out, daemon=True),
                         threading.Thread(target=self._watch_err, daemon=True)]
        for t in self._threads:
            t.start()

    def _watch_out(self) -> None:
        for line in self.proc.stdout:
            parts = line.rstrip("\n").split(" ", 2)
            if len(parts) == 3 and parts[0] == "applied":
                with self._lock:
                    self.applied.append((int(parts[1]), parts[2]))
            elif "frames at" in line:
                self.summary = line.strip()

    def _watch_err(self) -> None:
        for line in self.proc.stderr:
            if "the session is focused" in line:
                self.focused = True
            if line.startswith("uwmr: "):
                self._err.append(line.strip())
        self.returncode = self.proc.wait()
        if self.returncode not in (0, 130):
            errors = [e for e in self._err if e.startswith("uwmr: error:")]
            self.error = (errors[-1] if errors else f"the headset session failed (exit code "
                          f"{self.returncode})").removeprefix("uwmr: error: ")
        try:
            os.unlink(self._scene_file)
        except OSError:
            pass
        self.finished = True

    def send(self, key: str, value) -> None:
        """Stream one parameter change to the session."""
        if self.finished or self.proc.stdin is None:
            return
        try:
            self.proc.stdin.write(f"{key}={toml_value(value)}\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, ValueError, OSError):
            pass

    def stop(self) -> None:
        """End the session cleanly (SIGINT, as Ctrl-C)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)

    def wait(self, timeout: float | None = None) -> bool:
        for t in self._threads:
            t.join(timeout)
        return self.finished
