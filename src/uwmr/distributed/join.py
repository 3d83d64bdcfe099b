"""Joining the chunks of a split render into one MP4 without re-encoding.

Each chunk is an H.264 or HEVC stream that starts with an IDR frame, encoded with the same
settings (so the same SPS/PPS or hvcC): its packets are copied into one output stream, their
timestamps shifted by the frames before the chunk. x265's reorder delay depends on a stream's
length (a two-frame chunk has none, a longer one starts its dts two frames early), so a chunk's
first decode timestamps may fall at or before the previous chunk's last: they are moved up by a
tick each, which keeps the decode order and every presentation time (the MP4 time base has 512+
ticks a frame). The source's audio is added once (from
``video.start``, as a one-process render does), the 360° metadata is written once, and the file
is renamed into place only when complete.
"""

from __future__ import annotations

import os
import secrets
from fractions import Fraction
from pathlib import Path

import av

from ..errors import InputError
from ..video.spherical import inject_spherical
from ..video.writer import AudioTrack


def join_chunks(chunks, out, fps, audio_from=None, audio_start: float = 0.0, spherical=None) -> Path:
    """Remux chunk files (in order) into ``out``; nothing appears at ``out`` unless all went well.

    Parameters
    ----------
    chunks : sequence of path
        The chunk MP4s, in frame order.
    out : path
        The output; written as a hidden temporary file beside it, then renamed.
    fps : float or fractions.Fraction
        The render's frame rate (the chunk streams' own).
    audio_from, audio_start
        The source whose first audio stream is added from ``audio_start`` seconds, as
        :class:`uwmr.video.VideoWriter` does.
    spherical : {None, "mono", "top-bottom", "left-right"}
        The 360° metadata to write.

    Returns
    -------
    pathlib.Path
        ``out``.
    """
    out = Path(out)
    rate = fps if isinstance(fps, Fraction) else Fraction(fps).limit_denominator(1001)
    tmp = out.parent / f".{out.name}.{secrets.token_hex(4)}.part.mp4"
    inputs = [av.open(str(c)) for c in chunks]
    try:
        extradata = {bytes(i.streams.video[0].codec_context.extradata or b"") for i in inputs}
        if len(extradata) != 1:  # different SPS/PPS: the chunks were not encoded alike
            raise InputError(f"{out}: the chunks were encoded with different settings and cannot be "
                             "joined without re-encoding")
        container = av.open(str(tmp), "w", format="mp4", options={"movflags": "+faststart"})
        try:
            stream = container.add_stream_from_template(inputs[0].streams.video[0])
            stream.time_base = inputs[0].streams.video[0].time_base
            tag = inputs[0].streams.video[0].codec_context.codec_tag
            if tag == "hvc1":  # the template drops it, and the muxer would write hev1
                stream.codec_context.codec_tag = tag
            audio = AudioTrack.open(audio_from, container, float(audio_start)) if audio_from else None
            frames = 0
            last_dts = None
            for chunk in inputs:
                src = chunk.streams.video[0]
                # The chunk's frame k is the output's frame (frames + k): shift by whole frames.
                shift = round(frames / rate / src.time_base)
                count = 0
                for packet in chunk.demux(src):
                    if packet.dts is None and packet.pts is None:
                        continue  # the demuxer's flush packet
                    if count == 0 and not packet.is_keyframe:  # only an IDR start joins cleanly
                        raise InputError(f"{out}: chunk {chunk.name} does not start with a key frame")
                    packet.pts = None if packet.pts is None else packet.pts + shift
                    packet.dts = None if packet.dts is None else packet.dts + shift
                    if packet.dts is not None:
                        if last_dts is not None and packet.dts <= last_dts:
                            packet.dts = last_dts + 1
                            if packet.pts is not None and packet.dts > packet.pts:
                                raise InputError(f"{out}: chunk {chunk.name} reorders frames across its "
                                                 "start and cannot be joined without re-encoding")
                        last_dts = packet.dts
                    packet.stream = stream
                    container.mux(packet)
                    count += 1
                    if audio is not None:
                        audio.write_until((frames + count) / rate)
                frames += count
            if audio is not None:
                audio.finish(frames / rate)
        finally:
            container.close()
        if spherical is not None:
            inject_spherical(tmp, spherical)
        os.replace(tmp, out)
    finally:
        for i in inputs:
            i.close()
        tmp.unlink(missing_ok=True)
    return out
