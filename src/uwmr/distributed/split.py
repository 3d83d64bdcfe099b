"""How a render is cut into time chunks: frames [a, b) of the output, one Ray task each."""

from __future__ import annotations

from ..errors import ParameterError

#: The default chunk is at least this long: each chunk pays a start-up (a process's GL context,
#: models, the seek, the sun's warm-up) that a short one would not earn back.
MIN_CHUNK_FRAMES = 30
#: Chunks per worker by default: a worker that finishes early takes another, and a lost worker
#: costs the render only a part of its share.
CHUNKS_PER_WORKER = 2


def chunk_ranges(total: int, workers: int, chunk_frames: int | None = None) -> list:
    """Frame ranges ``[(a, b), ...]`` covering ``0 .. total`` in order.

    Parameters
    ----------
    total : int
        Frames in the render.
    workers : int
        Workers that render them (sets the default number of chunks).
    chunk_frames : int, optional
        Frames in each chunk (the last may be shorter). By default the render is cut into
        ``CHUNKS_PER_WORKER`` chunks per worker of equal length (within one frame), fewer where
        a chunk would have under ``MIN_CHUNK_FRAMES`` frames, and at least one.
    """
    if chunk_frames is not None:
        if chunk_frames < 1:
            raise ParameterError(f"--chunk-frames {chunk_frames}: expected at least 1")
        return [(a, min(a + chunk_frames, total)) for a in range(0, total, chunk_frames)]
    n = max(1, min(CHUNKS_PER_WORKER * workers, total // MIN_CHUNK_FRAMES))
    bounds = [round(k * total / n) for k in range(n + 1)]
    return [(a, b) for a, b in zip(bounds, bounds[1:]) if b > a]
