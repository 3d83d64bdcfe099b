"""Chunked rendering over Ray: a render split into time chunks, one Ray task each, joined losslessly.

``uwmr render --workers N`` (a local Ray runtime for the render) and ``--cluster ADDRESS`` (an
existing cluster) come here. Every frame is a pure function of the scene and its frame index
(the sun's smoothing is a fixed window, the water slots of ``caustics.update_every`` are fixed;
see :meth:`uwmr.render.pipeline.Renderer.lead_in`), so any split gives the frames of one process.

Modules: :mod:`.split` (the chunk ranges), :mod:`.chunk` (one chunk, no Ray), :mod:`.join` (the
remux, audio and 360° metadata), :mod:`.inputs` (``--ship-inputs``), :mod:`.runtime` (all of Ray).
"""

from __future__ import annotations

import secrets
import shutil
from contextlib import contextmanager
from pathlib import Path

from ..errors import InputError, ParameterError
from ..export import check_output, frame_times, with_resolved_encoding
from ..scene import Scene
from ..video.source import needs_packed_source, open_video
from .split import chunk_ranges

__all__ = ["chunk_ranges", "render_chunked"]


def render_chunked(scene: Scene, out, frames=None, duration=None, progress=None, *, workers=None,
                   cluster=None, chunk_frames=None, ship_inputs=False, gpus_per_worker=0.0,
                   chunk_progress=None, stats=None) -> Path:
    """Render ``scene`` to ``out`` in time chunks over Ray (see :func:`uwmr.api.render_video`).

    Parameters
    ----------
    workers : int, optional
        Start a local Ray runtime with this many workers for the render (stopped afterwards).
        With ``cluster``, the number of workers the default chunking plans for (default: the
        cluster's CPUs).
    cluster : str, optional
        The address of an existing Ray cluster (``ray start --head`` prints it); ``"auto"`` finds
        one on this machine.
    chunk_frames : int, optional
        Frames a chunk (default: ``CHUNKS_PER_WORKER`` chunks a worker, at least
        ``MIN_CHUNK_FRAMES`` frames each).
    ship_inputs : bool
        Carry the video and models to the workers through Ray's object store (no shared storage).
    gpus_per_worker : float
        GPUs Ray reserves for each task; the task renders on the EGL device it was given.
    chunk_progress : callable, optional
        ``chunk_progress(chunk, done, frames)`` as a chunk advances.
    stats : list, optional
        Filled with each chunk's ``{"frames", "startup", "warmup", "render"}`` seconds and the
        driver's ``{"join", "runtime_start"}`` seconds (for ``uwmr bench``).
    """
    import time

    from . import runtime
    from .join import join_chunks

    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise ParameterError(f"--workers {workers!r}: expected a number of workers >= 1")
    if not gpus_per_worker >= 0:
        raise ParameterError(f"--gpus-per-worker {gpus_per_worker!r}: expected a number >= 0")
    ray = runtime.require_ray()
    out = check_output(out, (".mp4",))
    scene = with_resolved_encoding(scene)  # every chunk with the encoder chosen here
    # The driver checks the source (and the frame count) before any worker starts.
    with open_video(scene, packed=needs_packed_source(scene)) as source:
        times = frame_times(scene, source, frames, duration)
        audio = None if source.is_still or not source.has_audio else source.path
    # The footage's orientation, estimated once here for every chunk (each would read the same frames).
    from ..render.orientation import chunk_footage
    footage = chunk_footage(scene, times[-1] if times else None)
    c = scene.camera
    spherical = c.stereo if c.projection == "equirect" else None
    folder = out.resolve().parent / f".{out.name}.{secrets.token_hex(4)}.chunks"
    connect = (runtime.cluster_runtime(cluster) if cluster is not None
               else runtime.local_runtime(workers or 1))
    t_connect = time.perf_counter()
    try:
        with connect as scratch, _disk_errors(out):
            runtime_start = time.perf_counter() - t_connect
            resources = ray.cluster_resources()
            n = workers or max(1, int(resources.get("CPU", 1)))
            if gpus_per_worker and resources.get("GPU", 0) < gpus_per_worker:
                # Ray would queue the tasks for ever, waiting for a GPU that never comes.
                raise ParameterError(f"--gpus-per-worker {gpus_per_worker:g}: the Ray "
                                     f"{'cluster' if cluster else 'runtime'} has "
                                     f"{resources.get('GPU', 0):g} GPUs")
            ranges = chunk_ranges(len(times), n, chunk_frames)
            shipped = None
            if ship_inputs:
                from .inputs import bundle
                shipped = ray.put(bundle(scene))
            folder.mkdir()
            paths, chunk_stats = runtime.run_chunks(scene, times, ranges, folder, progress, chunk_progress,
                                                    gpus_per_worker, shipped, scratch, footage)
        t0 = time.perf_counter()
        with _disk_errors(out):
            join_chunks(paths, out, scene.output.fps, audio_from=audio, audio_start=scene.video.start,
                        spherical=spherical)
        if stats is not None:
            stats.extend(chunk_stats)
            stats.append({"join": time.perf_counter() - t0, "runtime_start": runtime_start})
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    return out


@contextmanager
def _disk_errors(out):
    """The disk filling up (chunk files, the join) as the one line of a one-process render."""
    try:
        yield
    except OSError as exc:
        raise InputError(f"{out}: could not be written ({exc.strerror or exc}); nothing was written") from None
