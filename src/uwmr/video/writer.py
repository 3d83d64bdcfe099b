"""Writing H.264 or HEVC MP4 files atomically, encoding on a background thread, with optional source audio."""

from __future__ import annotations

import math
import numbers
import os
import queue
import secrets
import threading
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
from av.video.reformatter import VideoReformatter

from uwmr.errors import InputError, ParameterError
from uwmr.video.file_kinds import decoder_reason
from uwmr.video.spherical import STEREO_MODES, inject_spherical

# Audio codecs that MP4 players play, copied as they are. Anything else is transcoded to AAC: MP4
# can also hold Opus, FLAC, ALAC and AC-3, but many players and headset video apps play only AAC
# (or MP3) there, and Vorbis or PCM it cannot hold at all.
_MP4_AUDIO_CODECS = {"aac", "mp3"}
# AVCOL_PRI_BT709, AVCOL_TRC_BT709 and AVCOL_SPC_BT709 are all 1; AVCOL_RANGE_MPEG (limited) is 1.
_BT709 = 1
_RANGE_MPEG = 1


class AudioTrack:
    """The audio of a source file from `start` seconds on, copied (or transcoded to AAC) into an output
    container up to a time; the output audio starts at 0 with the video."""

    def __init__(self, source: av.container.InputContainer, container: av.container.OutputContainer,
                 start: float = 0.0):
        self._input = source
        self._source = source.streams.audio[0]
        self._container = container
        self._offset = start  # seconds into the source audio where the output audio begins
        self._copy = self._source.codec_context.name in _MP4_AUDIO_CODECS
        if self._copy:
            self._output = container.add_stream_from_template(self._source)
        else:
            self._rate = self._source.codec_context.sample_rate
            self._output = container.add_stream("aac", rate=self._rate)
            self._output.layout = self._source.codec_context.layout
            self._samples = 0
        self._start = self._source.start_time or 0
        # Timestamps in the stream's time base: the source's first pts plus the offset, the point
        # that becomes time 0 of the output.
        self._shift = self._start + round(start / self._source.time_base) if start else self._start
        if start:
            try:
                # Seek (to the packet at or before the offset) rather than demux a long prefix.
                source.seek(self._shift, stream=self._source, backward=True)
            except av.FFmpegError:
                pass  # unseekable: demux from the beginning and skip
        self._packets = self._timed_packets()
        self._pending = None

    @classmethod
    def open(cls, path, container, start: float = 0.0) -> AudioTrack | None:
        """An audio track for the first audio stream of `path` from `start` seconds, or None if it has none."""
        try:
            source = av.open(str(path))
        except (av.FFmpegError, OSError, ValueError) as exc:
            raise InputError(f"{path}: cannot be read for its audio: {decoder_reason(exc)}") from None
        if not source.streams.audio:
            source.close()
            return None
        return cls(source, container, start)

    def _timed_packets(self):
        """Yield (output time in seconds, packet), skipping packets that end before the offset; a
        damaged tail ends the audio."""
        packets = self._input.demux(self._source)
        while True:
            try:
                packet = next(packets)
            except (StopIteration, av.FFmpegError):
                return
            if packet.pts is None:  # the flush packets at the end carry no data
                continue
            # A packet that straddles the offset is kept: in copy mode it gets a negative pts,
            # which the MP4 muxer turns into an edit list that skips its head, so the audio stays in
            # sync to the sample; the transcoder trims it (see _trim).
            if self._offset and (packet.pts + (packet.duration or 0)) <= self._shift:
                continue
            yield float((packet.pts - self._shift) * packet.time_base), packet

    def _trim(self, frame: av.AudioFrame) -> av.AudioFrame | None:
        """The part of a decoded frame at or after the offset (None if it ends before it)."""
        if not self._offset or frame.pts is None:
            return frame
        skip = round((frame.pts - self._shift) * frame.time_base * -self._rate) if frame.time_base else 0
        if skip <= 0:
            return frame
        if skip >= frame.samples:
            return None
        samples = frame.to_ndarray()
        # Planar formats hold (channels, samples); packed ones (1, samples * channels).
        cut = skip if frame.format.is_planar else skip * len(frame.layout.channels)
        trimmed = av.AudioFrame.from_ndarray(np.ascontiguousarray(samples[:, cut:]), format=frame.format.name,
                                             layout=frame.layout.name)
        trimmed.sample_rate = frame.sample_rate
        return trimmed

    def write_until(self, t_end: float) -> None:
        """Mux the source audio that starts before `t_end` seconds."""
        while True:
            if self._pending is None:
                self._pending = next(self._packets, None)
                if self._pending is None:
                    return
            t, packet = self._pending
            if t >= t_end:
                return
            self._pending = None
            if self._copy:
                packet.pts -= self._shift
                if packet.dts is not None:
                    packet.dts -= self._shift
                packet.stream = self._output
                self._container.mux(packet)
            else:
                try:
                    frames = packet.decode()
                except av.FFmpegError:  # drop a damaged packet rather than fail the export
                    continue
                for frame in frames:
                    frame = self._trim(frame)
                    if frame is None:
                        continue
                    # Number the samples from 0 so the audio starts with the video.
                    frame.pts, frame.time_base = self._samples, Fraction(1, self._rate)
                    self._samples += frame.samples
                    self._container.mux(self._output.encode(frame))

    def finish(self, t_end: float) -> None:
        """Mux the audio up to `t_end`, flush a transcoder, close the source."""
        self.write_until(t_end)
        if not self._copy:
            self._container.mux(self._output.encode(None))
        self.close()

    def close(self) -> None:
        self._input.close()


class VideoWriter:
    """H.264 or HEVC MP4 writer that writes to a temporary file beside the output and renames it into place on success.

    Frames are converted to BT.709 limited-range yuv420p (``bit_depth = 10``: yuv420p10le) and
    encoded on a background thread, so encoding overlaps rendering. Nothing appears at `path` until
    `close` succeeds. HEVC streams are tagged ``hvc1`` (Apple's players ignore ``hev1``).

    Parameters
    ----------
    path : str or pathlib.Path
        The output file; its folder must exist and be writable.
    width, height : int
        Frame size in pixels; both even (yuv420p subsamples chroma by 2).
    fps : float or fractions.Fraction
        Frame rate; a float is turned into the nearest fraction with denominator <= 1001, so 29.97
        and 30000/1001 both stay exact.
    codec : str
        FFmpeg encoder name (libx264, libx265, h264_nvenc, hevc_nvenc, ...).
    crf : int
        Constant rate factor in x264's terms (lower is better quality; 0 lossless), mapped to the
        encoder's own (:func:`uwmr.video.codecs.encoder_options`); ignored when `options` is given.
    preset : str
        x264 speed preset, mapped likewise.
    options : dict, optional
        The encoder's private options as they are (instead of `crf` and `preset`).
    bit_depth : {8, 10}
        Bits per sample of the encoded video: 10 writes yuv420p10le (HEVC Main 10). 8-bit frames
        are widened; 16-bit frames (``write`` of uint16) keep their precision down to 10 bits.
    audio_from : str or pathlib.Path, optional
        A file whose first audio stream is added, cut at the video's duration: packets are copied
        when MP4 accepts the codec, else the audio is transcoded to AAC.
    audio_start : float
        Seconds into the `audio_from` audio where the output audio begins (at time 0 of the
        video), so that a render of a source from ``video.start = s`` keeps its sound in sync.
        Copied packets are shifted (the one that straddles `audio_start` is trimmed by an MP4 edit
        list); transcoded audio is cut to the sample.
    spherical : {None, "mono", "top-bottom", "left-right"}
        When set, the file is marked as equirectangular 360° video with Google's Spherical Video V1
        and V2 metadata (see `uwmr.video.spherical.inject_spherical`) before it is moved into place.

    Raises
    ------
    uwmr.errors.InputError
        For a missing or read-only output folder, a bad size or frame rate, an unknown codec, a
        size or setting the encoder refuses or an unreadable `audio_from` file; raised before any
        file is created.
    uwmr.errors.ParameterError
        For a `spherical` or `audio_start` value out of range; raised before any file is created.

    Examples
    --------
    >>> with VideoWriter("out.mp4", 1280, 720, 30) as writer:  # doctest: +SKIP
    ...     for frame in frames:
    ...         writer.write(frame)
    """

    def __init__(self, path, width, height, fps, codec="libx264", crf=18, preset="veryfast", audio_from=None,
                 audio_start=0.0, spherical=None, options=None, bit_depth=8):
        self.path = Path(path)
        self.width, self.height = width, height
        if spherical is not None and spherical not in STEREO_MODES:
            raise ParameterError(f"{self.path}: spherical {spherical!r} must be None or one of "
                                 f"{', '.join(map(repr, STEREO_MODES))}")
        if not (isinstance(audio_start, numbers.Real) and math.isfinite(audio_start) and audio_start >= 0):
            raise ParameterError(f"{self.path}: audio_start {audio_start!r} must be a number of seconds >= 0")
        self.spherical = spherical
        folder = self.path.parent
        if not folder.is_dir():
            raise InputError(f"{self.path}: output folder {folder} does not exist")
        if not os.access(folder, os.W_OK | os.X_OK):
            raise InputError(f"{self.path}: output folder {folder} is not writable")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder, expected an output file name")
        for name, size in (("width", width), ("height", height)):
            if not isinstance(size, (int, np.integer)) or size <= 0 or size % 2:
                raise InputError(f"{self.path}: {name} {size} must be a positive even number of pixels "
                                 "(yuv420p halves the chroma)")
        if bit_depth not in (8, 10):
            raise ParameterError(f"{self.path}: bit_depth {bit_depth!r} must be 8 or 10")
        self.pix_fmt = "yuv420p" if bit_depth == 8 else "yuv420p10le"
        if isinstance(fps, Fraction):
            self.rate = fps
        elif isinstance(fps, numbers.Real) and math.isfinite(fps) and fps > 0:
            self.rate = Fraction(fps).limit_denominator(1001)
        else:
            self.rate = Fraction(0)
        if self.rate <= 0:
            raise InputError(f"{self.path}: frame rate {fps} must be a positive number")
        try:
            av.codec.Codec(codec, "w")
        except (av.FFmpegError, ValueError):
            raise InputError(f"{self.path}: video encoder {codec!r} is not available in this FFmpeg build") from None

        self._tmp = folder / f".{self.path.name}.{secrets.token_hex(4)}.part.mp4"
        self._container = av.open(str(self._tmp), "w", format="mp4", options={"movflags": "+faststart"})
        try:
            if options is None:
                options = encoder_options(codec, crf, preset)
            self._stream = self._container.add_stream(codec, rate=self.rate, options=options)
            ctx = self._stream.codec_context
            ctx.width, ctx.height, ctx.pix_fmt = width, height, self.pix_fmt
            ctx.color_primaries = ctx.color_trc = ctx.colorspace = _BT709
            ctx.color_range = _RANGE_MPEG
            if ctx.codec.name in ("hevc", "libx265", "hevc_nvenc") or "265" in codec or "hevc" in codec:
                ctx.codec_tag = "hvc1"  # not hev1: Apple's players (and some headsets') need hvc1
            try:
                # Opened now, not at the first frame, so a size or setting the encoder refuses is
                # one line before anything is rendered.
                ctx.open()
            except (av.FFmpegError, ValueError) as exc:
                raise InputError(f"{self.path}: the {codec} encoder refuses {width}x{height} "
                                 f"{self.pix_fmt} with {options or 'its defaults'} ({decoder_reason(exc)})") from None
            self._audio = (AudioTrack.open(audio_from, self._container, float(audio_start))
                           if audio_from is not None else None)
        except BaseException:
            self._container.close()
            self._tmp.unlink(missing_ok=True)
            raise

        self.frames_written = 0
        self._last_dts = None
        self._reformatter = VideoReformatter()
        self._error: BaseException | None = None
        self._state = "open"  # -> "closed" or "aborted"
        self._queue: queue.Queue = queue.Queue(maxsize=4)
        self._thread = threading.Thread(target=self._run, name="uwmr-video-encode", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------------- thread
    def _run(self) -> None:
        while (frame := self._queue.get()) is not None:
            # After an error or abort keep taking frames, so that write() never blocks on a full queue.
            if self._error is not None or self._state == "aborted":
                continue
            try:
                self._encode(frame)
            except BaseException as exc:  # re-raised in the caller by write() or close()
                self._error = exc

    def _encode(self, frame: av.VideoFrame) -> None:
        yuv = self._reformatter.reformat(frame, format=self.pix_fmt, dst_colorspace="ITU709", dst_color_range="MPEG")
        yuv.pts = self.frames_written
        self._mux_video(self._stream.encode(yuv))
        self.frames_written += 1
        if self._audio is not None:
            self._audio.write_until(self.frames_written / self.rate)

    def _mux_video(self, packets) -> None:
        """Mux encoded packets, mending a garbage decode timestamp: FFmpeg's libx265 wrapper
        sometimes leaves the dts of a stream of one or two frames (no reordering) uninitialised
        (0x7F7F7F7F7F7F7F7F, -8589934593), which the MP4 muxer refuses ("not yet implemented").
        A real dts is at most the reorder delay (x265: <= 16 frames) before its pts, never after."""
        for packet in packets:
            if packet.pts is not None and packet.time_base:
                slack = round(64 / self.rate / packet.time_base)
                if packet.dts is None or packet.dts > packet.pts or packet.dts < packet.pts - slack:
                    packet.dts = packet.pts if self._last_dts is None else max(self._last_dts + 1, packet.pts)
            self._last_dts = packet.dts
            self._container.mux(packet)

    def _raise_if_failed(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            self.abort()
            raise error

    # ----------------------------------------------------------------------------------- public
    def write(self, rgba: np.ndarray) -> None:
        """Queue one frame for encoding.

        Parameters
        ----------
        rgba : numpy.ndarray
            A (height, width, 4) RGBA or (height, width, 3) RGB sRGB frame, uint8 or uint16 (0..65535,
            for a 10-bit output); it is copied, so the caller may reuse the buffer at once.

        Raises
        ------
        ValueError
            If the frame's shape or dtype is wrong.
        Exception
            Any error the encoding thread hit since the last call (the writer is then aborted).
        """
        if self._state != "open":
            raise RuntimeError(f"{self.path}: write() after the VideoWriter was {self._state}")
        self._raise_if_failed()
        rgba = np.asarray(rgba)
        if rgba.dtype not in (np.uint8, np.uint16) or rgba.shape not in ((self.height, self.width, 4),
                                                                          (self.height, self.width, 3)):
            raise ValueError(
                f"{self.path}: frame must be ({self.height}, {self.width}, 4) uint8, got {rgba.shape} {rgba.dtype}"
            )
        if rgba.dtype == np.uint8:
            fmt = "rgba" if rgba.shape[2] == 4 else "rgb24"
        else:
            fmt = "rgba64le" if rgba.shape[2] == 4 else "rgb48le"
            rgba = rgba.astype("<u2", copy=False)
        # from_ndarray copies the pixels, so the queue never holds the caller's buffer.
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgba), format=fmt)
        self._queue.put(frame)

    def close(self) -> Path:
        """Finish encoding, add the audio and any 360° metadata, and move the file into place.

        Returns
        -------
        pathlib.Path
            The output path.
        """
        if self._state == "closed":
            return self.path
        if self._state == "aborted":
            raise RuntimeError(f"{self.path}: close() on an aborted VideoWriter")
        self._queue.put(None)
        self._thread.join()
        self._raise_if_failed()
        try:
            self._mux_video(self._stream.encode(None))
            if self._audio is not None:
                self._audio.finish(self.frames_written / self.rate)
            self._container.close()
            if self.spherical is not None:
                # On the closed temporary file, so a failure leaves nothing at the output path.
                inject_spherical(self._tmp, self.spherical)
            os.replace(self._tmp, self.path)
        except BaseException:
            self.abort()
            raise
        self._state = "closed"
        return self.path

    def abort(self) -> None:
        """Stop encoding and delete the temporary file; the output path is left untouched."""
        if self._state != "open":
            return
        self._state = "aborted"
        self._queue.put(None)
        self._thread.join()
        try:
            if self._audio is not None:
                self._audio.close()
            self._container.close()
        except av.FFmpegError:
            pass  # the file is being thrown away; a half-written trailer does not matter
        finally:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def encoder_options(encoder: str, crf: int, preset: str) -> dict:
    """The private options of FFmpeg encoder ``encoder`` for a CRF and preset in x264's terms."""
    from uwmr.video.codecs import encoder_options as options_for
    kind = "hevc" if ("265" in encoder or "hevc" in encoder) else "h264"
    return options_for(kind, encoder, crf, preset)
