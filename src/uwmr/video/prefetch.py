"""Decoding a source's frames on a background thread, so that decoding overlaps rendering."""

from __future__ import annotations

import queue
import threading
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from uwmr.video.reader import VideoSource

__all__ = ["FramePrefetcher"]

class _Failure:
    """An exception raised on the prefetch thread, carried to the consumer."""

    def __init__(self, exc: BaseException):
        self.exc = exc


_DONE = object()


class FramePrefetcher:
    """Decodes frames for a known list of times on a background thread so decoding overlaps rendering.

    Parameters
    ----------
    source : VideoSource
        The source to read; do not call its `frame_at` from elsewhere while the prefetcher runs.
    times : sequence of float
        The times to decode, in the order they will be consumed.
    depth : int
        How many decoded frames may wait in the queue.

    Examples
    --------
    >>> with FramePrefetcher(source, [i / 30 for i in range(300)]) as frames:  # doctest: +SKIP
    ...     for t, frame in frames:
    ...         render(t, frame)
    """

    def __init__(self, source: VideoSource, times, depth: int = 4):
        self._source = source
        self._queue: queue.Queue = queue.Queue(maxsize=max(1, depth))
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(list(times),), name="uwmr-frame-prefetch", daemon=True
        )
        self._thread.start()

    def _run(self, times) -> None:
        try:
            for t in times:
                if not self._put((t, self._source.frame_at(t))):
                    return
            self._put(_DONE)
        except BaseException as exc:  # re-raised in the consumer
            self._put(_Failure(exc))

    def _put(self, item) -> bool:
        """Queue an item, giving up when the prefetcher is closed; return whether it was queued."""
        while not self._stop.is_set():
            try:
                self._queue.put(item, timeout=0.05)
                return True
            except queue.Full:
                pass
        return False

    def __iter__(self):
        """Yield (t, frame) in the order of `times`; re-raise any error the thread hit."""
        try:
            while not self._stop.is_set():
                item = self._queue.get()
                if item is _DONE:
                    return
                if isinstance(item, _Failure):
                    raise item.exc
                yield item
        finally:
            self.close()

    def close(self) -> None:
        """Stop the thread and wait for it; safe to call at any time and more than once."""
        self._stop.set()
        self._thread.join()

    def __enter__(self) -> FramePrefetcher:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()
