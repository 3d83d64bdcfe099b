"""Rendering a scene to an MP4: the one export loop (a renderer over the open source, the frames
prefetched, rendered and encoded on the encoder's thread) that a one-process render
(:func:`uwmr.api.render_video`) and each chunk of a split render
(:func:`uwmr.distributed.chunk.render_chunk`) both run, the encoder's settings, and the checks both
make before any work (the output path, the frame times). The source is opened and its facts
stated by :mod:`uwmr.video.source`; the renderer is made by :func:`uwmr.render.pipeline.make_renderer`.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from .errors import InputError, ParameterError
from .gl.context import gl_errors
from .scene import Scene

DEFAULT_STILL_DURATION = 5.0
#: Refuse to start an output in a folder with less free space than this (a full disk is known
#: before rendering; running out during an export is caught too and leaves no half file).
MIN_FREE_BYTES = 20_000_000


def check_output(path, suffixes) -> Path:
    """Check an output path before any work: known suffix, existing writable folder, not a folder."""
    path = Path(path)
    if path.suffix.lower() not in suffixes:
        raise InputError(f"{path}: output must end in {' or '.join(suffixes)}")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected an output file name")
    folder = path.resolve().parent
    if not folder.is_dir():
        raise InputError(f"{path}: the folder {folder} does not exist")
    if not os.access(folder, os.W_OK):
        raise InputError(f"{path}: the folder {folder} is not writable")
    import shutil
    free = shutil.disk_usage(folder).free
    if free < MIN_FREE_BYTES:
        raise InputError(f"{path}: only {free / 1e6:.1f} MB free in {folder}; at least "
                         f"{MIN_FREE_BYTES / 1e6:.0f} MB are needed to write an output")
    return path


def frame_times(scene: Scene, source, frames=None, duration=None) -> list:
    """Output frame times: ``frames`` or ``duration`` at ``output.fps``, else the video's length."""
    fps = scene.output.fps
    if frames is None:
        if duration is None:
            duration = DEFAULT_STILL_DURATION if source.is_still else source.duration - scene.video.start
        frames = max(1, int(round(duration * fps)))
    if frames < 1:
        raise ParameterError(f"--frames {frames}: expected at least 1")
    return [scene.video.start + i / fps for i in range(frames)]


def encoder_options(scene: Scene) -> dict:
    """The encoder settings of a render (``output.codec``, ``encoder``, ``bit_depth``, ``crf``,
    ``preset``) as VideoWriter options."""
    return encoding_for(scene).writer_options()


def encoding_for(scene: Scene):
    """The :class:`uwmr.video.codecs.Encoding` of a video export of ``scene``: raises the one-line
    ParameterError of a size H.264 players cannot decode, 10-bit H.264 or an unavailable NVENC."""
    from .video.codecs import choose_encoding
    o = scene.output
    return choose_encoding(o.codec, o.encoder, o.width, o.height, o.fps, o.crf, o.preset, o.bit_depth,
                           where=scene.where)


def with_resolved_encoding(scene: Scene) -> Scene:
    """A copy of ``scene`` whose ``output.codec`` and ``output.encoder`` are what ``auto`` chose
    here, so that every chunk of a split render encodes alike (and joins) wherever it runs."""
    import copy
    e = encoding_for(scene)
    out = copy.copy(scene)
    out.output = copy.copy(scene.output)
    out.output.codec, out.output.encoder = e.codec, ("nvenc" if e.hardware else "software")
    return out


def writer_options(spherical, audio, start) -> dict:
    """VideoWriter options for 360° metadata and the source's audio (from the render's start)."""
    opts = {}
    if spherical is not None:
        opts["spherical"] = spherical
    if audio is not None:
        opts["audio_from"] = audio
        if start:
            opts["audio_start"] = start
    return opts


def export_frames(scene: Scene, source, ctx, times: list, out, first: int = 0, last: int | None = None,
                  progress=None, **options) -> dict:
    """Render output frames ``first .. last - 1`` of a render with frame times ``times`` over the
    open ``source`` on ``ctx``, and encode them to ``out`` (written atomically by
    :class:`uwmr.video.VideoWriter` with ``options``).

    A chunk that starts after frame 0 first warms the renderer up over the frames before ``first``
    that its first frames depend on (:meth:`uwmr.render.pipeline.Renderer.lead_in`), so its frames
    equal those of one process. ``progress(done)`` is called after each encoded frame.

    Returns
    -------
    dict
        Seconds spent: ``startup`` (the renderer: models, programs), ``warmup`` (the frames before
        ``first``) and ``render`` (rendering and encoding the frames).

    Raises
    ------
    InputError
        When the output cannot be written (the disk filled up, the folder went away): nothing is
        left at ``out``.
    """
    from .render.pipeline import make_renderer
    from .video import FramePrefetcher, VideoWriter

    last = len(times) if last is None else last
    t0 = time.perf_counter()
    with gl_errors():   # the orientation up to the render's last frame (every chunk's the same)
        renderer = make_renderer(ctx, scene, until=times[-1] if times else None)
    try:
        if not source.is_still and renderer.options.packed_source is None:
            source.decode_width = renderer.needed_source_width(source.width)
        t1 = time.perf_counter()
        uploaded = _lead_in(renderer, source, times, first) if first else False
        t2 = time.perf_counter()
        prefetch = FramePrefetcher(source, times[first:last])
        o = scene.output
        try:
            with VideoWriter(Path(out), o.width, o.height, o.fps, **options) as writer:
                # Decode (the prefetch thread), render (here) and encode (its own thread) overlap.
                with Encoder(writer, progress) as encoder:
                    for k, (t, image) in enumerate(prefetch):
                        # A still is uploaded once; the renderer keeps its texture.
                        still = source.is_still and (uploaded or k > 0)
                        with gl_errors():
                            frame = renderer.render(None if still else image, t, first + k)
                        encoder.put(frame)
        except OSError as exc:  # the disk filled up, the folder went away: the temp file is gone
            raise InputError(f"{out}: could not be written ({exc.strerror or exc}); nothing was written") from None
        finally:
            prefetch.close()
    finally:
        renderer.release()
    return {"startup": t1 - t0, "warmup": t2 - t1, "render": time.perf_counter() - t2}


class Encoder:
    """Encodes frames on a thread of its own, in order, so that encoding overlaps rendering.

    ``put(frame)`` queues an (h, w, 4) array (at most ``depth`` wait); the writer's error (a full
    disk) is raised in the caller at the next ``put`` or at the end; ``progress(done)`` is called
    from the encoding thread after each frame."""

    def __init__(self, writer, progress=None, depth: int = 3):
        import queue
        import threading
        self.writer, self.progress = writer, progress
        self.queue = queue.Queue(maxsize=max(1, depth))
        self.error = None
        self.done = 0
        self.thread = threading.Thread(target=self._run, name="uwmr-encode", daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while True:
            frame = self.queue.get()
            if frame is None:
                return
            if self.error is not None:
                continue  # drain: the caller raises it
            try:
                self.writer.write(frame)
                self.done += 1
                if self.progress is not None:
                    self.progress(self.done)
            except BaseException as exc:  # re-raised in the caller
                self.error = exc

    def _raise(self) -> None:
        if self.error is not None:
            exc, self.error = self.error, None
            raise exc

    def put(self, frame) -> None:
        self._raise()
        self.queue.put(frame)

    def __enter__(self) -> Encoder:
        return self

    def __exit__(self, kind, exc, tb) -> None:
        self.queue.put(None)
        self.thread.join()
        if kind is None:
            self._raise()


def _lead_in(renderer, source, times: list, first: int) -> bool:
    """Feed the renderer the frames before ``first`` that frame ``first`` depends on; True when a
    frame was uploaded (a still is then not uploaded again)."""
    warm, draw = renderer.lead_in(first)
    for i in renderer.particle_lead_in(first, times):  # the particle estimates' frames (issue 26)
        renderer.prime_particles(source.frame_at(times[i]), times[i])
    uploaded = False
    with gl_errors():
        for i in range(warm, first):
            image = None if source.is_still and uploaded else source.frame_at(times[i])
            uploaded = True
            if i < draw:
                renderer.warm_up(image, times[i])
            else:
                renderer.render(image, times[i], i, readback=False)
    return uploaded
