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

from ..scene import Scene


def render_chunk(scene: Scene, times: list, first: int, last: int, out, report=None,
                 device_index: int | None = None, footage=None) -> dict:
    """Render output frames ``first .. last - 1`` of a render with frame times ``times`` to ``out``.

    Parameters
    ----------
    scene : Scene
        The checked scene of the whole render.
    times : list of float
        Every frame time of the whole render (:func:`uwmr.export.frame_times`); the chunk reads the ones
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
    footage : tuple, optional
        ``(track, span)``: the footage's orientation estimate the driver made for every chunk
        (:func:`uwmr.render.orientation.chunk_footage`), kept instead of estimated again.

    Returns
    -------
    dict
        Seconds spent: ``startup`` (GL context, models, opening the source), ``warmup`` (the seek
        and the frames before ``first``), ``render`` (rendering and encoding the chunk's frames),
        and ``frames``.
    """
    from ..export import encoder_options, export_frames
    from ..gl.context import create_context
    from ..video.source import needs_packed_source, open_video

    t0 = time.perf_counter()
    if footage is not None:   # the driver's estimate of the orientation: not made again here
        from ..estimators.motion import keep_footage
        keep_footage(scene, *footage)
    with open_video(scene, packed=needs_packed_source(scene)) as source:
        ctx = create_context(device_index=device_index)
        try:
            opened = time.perf_counter() - t0
            spent = export_frames(scene, source, ctx, times, out, first, last, progress=report,
                                  **encoder_options(scene))
        finally:
            ctx.release()
    return {"startup": opened + spent["startup"], "warmup": spent["warmup"], "render": spent["render"],
            "frames": last - first}
