"""Parameter changes streamed into a running session (``uwmr xr --param-stream``): one
``key=value`` line on stdin each (the window's panel sends them, :mod:`uwmr.viewer.headset`),
applied between frames as ``--set`` would apply them; ``applied FRAME key=value`` on stdout."""

from __future__ import annotations

import queue
import sys
import threading

#: Keys the session cannot take live: the video is opened once.
NOT_LIVE = ("video.path", "video.layout", "video.eye")


class ParamStream:
    """Reads ``stream`` (stdin) in a thread; :meth:`apply` is the session's ``on_frame``."""

    def __init__(self, stream=None, out=None, warn=None):
        self._lines = queue.Queue()
        self.out = out or sys.stdout
        self.warn = warn or (lambda m: None)
        self.frame = 0
        stream = stream or sys.stdin
        threading.Thread(target=self._read, args=(stream,), name="uwmr-params", daemon=True).start()

    def _read(self, stream) -> None:
        for line in stream:
            if line.strip():
                self._lines.put(line.strip())

    def apply(self, scene, t: float) -> None:
        from ..errors import UwmrError
        from ..scene import apply_override
        while True:
            try:
                line = self._lines.get_nowait()
            except queue.Empty:
                break
            key = line.split("=", 1)[0].strip()
            if key in NOT_LIVE:
                self.warn(f"{key}: not changed in a running headset session (start a new one)")
                continue
            try:
                apply_override(scene, line)
            except UwmrError as exc:
                self.warn(str(exc))
                continue
            print(f"applied {self.frame} {line}", file=self.out, flush=True)
        self.frame += 1
