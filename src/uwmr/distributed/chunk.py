"""One chunk of a split render: frames [first, last) rendered and encoded as a closed-GOP H.264 MP4.

This runs inside a Ray worker (or any process); it imports no Ray. It opens the source at the
chunk's first frame, warms the renderer up over the frames before it that the chunk's first frames
depend on (:meth:`uwmr.render.pipeline.Renderer.lead_in`: the sun's smoothing window, the water of
a ``caustics.update_every`` slot) and encodes with the settings of a one-process render
(``output.crf``, ``output.preset``). x264 starts every encode with an IDR frame and closes its
GOPs, so the chunks join without re-encoding (:mod:`uwmr.distributed.join`).
"""

from __future__ import annotations

import time
from pathlib import Path

from ..scene import Scene


def render_chunk(scene: Scene, times: list, first: int, last: int, out, report=None,
                 device_index: int | None = None) -> dict:
    """Render output frames ``first .. last - 1`` of a render with frame times ``times`` to ``out``.

    Parameters
    ----------
    scene : Scene
        The checked scene of the whole render.
    times : list of float
        Every frame time of the whole render (``uwmr.api.frame_times``); the chunk reads the ones
        before ``first`` that it warms up over.
    first, last : int
        The chunk's frames, ``[first, last)``.
    out : str or pathlib.Path
        The chunk's MP4 (written atomically by :class:`uwmr.video.VideoWriter`; no audio, no 360°
        metadata: the join adds those once).
    report : callable, optional
        ``report(done)`` after each frame of the chunk.
    device_index : int, optional
        The EGL device to render on (a GPU Ray assigned); default: EGL's default device.

    Returns
    -------
    dict
        Seconds spent: ``startup`` (GL context, models, opening the source), ``warmup`` (the seek
        and the frames before ``first``), ``render`` (rendering and encoding the chunk's frames),
        and ``frames``.
    """
    from .. import api
    from ..video import FramePrefetcher, VideoWriter

    t0 = time.perf_counter()
    with api.open_video(scene, packed=api.needs_packed_source(scene)) as source:
        ctx = _context(device_index)
        with api._gl_errors():
            renderer = api.make_renderer(ctx, scene)
        try:
            if not source.is_still and renderer.options.packed_source is None:
                source.decode_width = renderer.needed_source_width(source.width)
            t1 = time.perf_counter()
            warm, draw = renderer.lead_in(first)
            uploaded = False
            with api._gl_errors():
                for i in range(warm, first):
                    # A still is uploaded once; the renderer keeps its texture.
                    image = None if source.is_still and uploaded else source.frame_at(times[i])
                    uploaded = True
                    if i < draw:
                        renderer.warm_up(image, times[i])
                    else:
                        renderer.render(image, times[i], i, readback=False)
            t2 = time.perf_counter()
            prefetch = FramePrefetcher(source, times[first:last])
            o = scene.output
            try:
                with VideoWriter(Path(out), o.width, o.height, o.fps, **api.encoder_options(scene)) as writer:
                    for k, (t, image) in enumerate(prefetch):
                        with api._gl_errors():
                            still = source.is_still and (uploaded or k > 0)
                            frame = renderer.render(None if still else image, t, first + k)
                        writer.write(frame)
                        if report is not None:
                            report(k + 1)
            finally:
                prefetch.close()
        finally:
            renderer.release()
            ctx.release()
    t3 = time.perf_counter()
    return {"startup": t1 - t0, "warmup": t2 - t1, "render": t3 - t2, "frames": last - first}


def _context(device_index):
    """A headless context, on EGL device ``device_index`` when one was assigned."""
    from ..render.context import create_context
    if device_index is None:
        return create_context()
    import moderngl

    from ..errors import GLUnavailableError
    from ..render.context import REQUIRED_GL, _reason
    try:
        return moderngl.create_standalone_context(backend="egl", require=REQUIRED_GL,
                                                  device_index=int(device_index))
    except Exception as exc:  # moderngl/glcontext raise bare Exceptions for a missing device
        raise GLUnavailableError(f"no OpenGL context on EGL device {device_index} "
                                 f"({_reason(exc)})") from None
