"""Reading 360° video files and still images as frames addressed by time.

Videos are decoded with PyAV. Still images are one-frame sources: JPEG and 8-bit PNG through Pillow,
16-bit PNG, Radiance ``.hdr`` and OpenEXR ``.exr`` through FFmpeg's own image decoders (imageio has
no float ``.hdr`` reader without the FreeImage plugin; FFmpeg's ``hdr`` and ``exr`` decoders give
exact float32 values).
"""

from __future__ import annotations

import queue
import threading
import warnings
from pathlib import Path

import av
import numpy as np
from PIL import Image, ImageOps

from uwmr.errors import InputError

STILL_EXTENSIONS = {".jpg", ".jpeg", ".png", ".hdr", ".exr"}
VIDEO_EXTENSIONS = {".mp4", ".mov", ".mkv", ".webm", ".m4v", ".avi"}
HDR_EXTENSIONS = {".hdr", ".exr"}
LAYOUTS = ("mono", "top-bottom", "left-right")
EYES = ("left", "right")

# Decoding forward through this many seconds is cheaper than a seek to a keyframe and decoding from there.
_MAX_FORWARD_DECODE_S = 2.0


def _reason(exc: BaseException) -> str:
    """A short, one-line reason from a decoder exception."""
    text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return " ".join(str(text).split())


class VideoSource:
    """A 360° video file or still image as a sequence of frames addressed by time t (seconds).

    The file is opened and its first frame decoded in the constructor, so a bad file fails here,
    before any output is created.

    Parameters
    ----------
    path : str or pathlib.Path
        A video (one of `VIDEO_EXTENSIONS`) or a still image (one of `STILL_EXTENSIONS`).
    layout : {"mono", "top-bottom", "left-right"}
        How the eyes of a stereo video are packed into a frame.
    eye : {"left", "right"}
        Which eye to use for a stereo layout: the top or left half is the left eye.
    loop : bool
        If True, times wrap around at `duration`; if False they clamp to the first and last frame.
    require_equirect : bool
        If True, reject frames that are not 2:1 (after eye selection) instead of stretching them.

    Attributes
    ----------
    path : pathlib.Path
    width, height : int
        Size of one eye's frame in pixels.
    fps : float
        Frame rate; a still reports 30.0.
    duration : float
        Length in seconds; 0.0 for a still.
    frame_count : int
        Number of frames (from the container, so an estimate for some formats); 1 for a still.
    is_still : bool
    is_linear : bool
        True for linear float HDR stills (.hdr, .exr), False for sRGB 8-bit frames.
    has_audio : bool
    seek_count : int
        How many times the demuxer was repositioned; sequential reading does not seek.

    Raises
    ------
    uwmr.errors.InputError
        For a bad layout or eye, or a file that is missing, empty, of an unknown type, unreadable,
        without a decodable video frame, or not 2:1 equirectangular.

    Notes
    -----
    `frame_at` and `close` are not thread-safe; a `FramePrefetcher` owns the source while it runs.
    """

    def __init__(self, path, layout="mono", eye="left", loop=True, require_equirect=True):
        self.path = Path(path)
        if layout not in LAYOUTS:
            raise InputError(f"video.layout is {layout!r}, expected one of {', '.join(LAYOUTS)}")
        if eye not in EYES:
            raise InputError(f"video.eye is {eye!r}, expected one of {', '.join(EYES)}")
        self.layout, self.eye, self.loop = layout, eye, loop
        self.seek_count = 0
        self.has_audio = False
        self._container = None
        self._corrupt_frames = 0

        suffix = self._check_file()
        self.is_still = suffix in STILL_EXTENSIONS
        self.is_linear = suffix in HDR_EXTENSIONS
        if self.is_still:
            frame = self._read_still(suffix)
            self.fps, self.duration, self.frame_count = 30.0, 0.0, 1
        else:
            frame = self._open_video()
        self.height, self.width = frame.shape[:2]
        if require_equirect and self.width != 2 * self.height:
            self.close()
            raise InputError(
                f"{self.path}: frame is {self.width}x{self.height} after layout {layout!r}, "
                "expected a 2:1 equirectangular frame (width = 2 x height); "
                "set video.layout if it is a stereo video"
            )

    # ----------------------------------------------------------------------------------- opening
    def _check_file(self) -> str:
        """Check that the path is a non-empty file of a known type; return its lower-case suffix."""
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder, expected a video file or still image")
        suffix = self.path.suffix.lower()
        if suffix not in STILL_EXTENSIONS | VIDEO_EXTENSIONS:
            supported = " ".join(sorted(STILL_EXTENSIONS | VIDEO_EXTENSIONS))
            raise InputError(f"{self.path}: unsupported file type {suffix or '(none)'!r}, expected one of {supported}")
        if self.path.stat().st_size == 0:
            raise InputError(f"{self.path}: file is empty (0 bytes)")
        return suffix

    def _read_still(self, suffix: str) -> np.ndarray:
        if suffix in HDR_EXTENSIONS or (suffix == ".png" and self._png_bit_depth() == 16):
            frame = self._read_still_ffmpeg()
        else:
            try:
                with Image.open(self.path) as image:
                    frame = np.array(ImageOps.exif_transpose(image).convert("RGBA"))
            except (OSError, ValueError, Image.DecompressionBombError) as exc:
                raise InputError(f"{self.path}: cannot be read as an image: {_reason(exc)}") from None
            frame[..., 3] = 255
        self._still = self._select_eye(frame)
        self._still.flags.writeable = False
        return self._still

    def _png_bit_depth(self) -> int:
        # The IHDR chunk always comes first: 8-byte signature, length, type, width, height, bit depth.
        try:
            with open(self.path, "rb") as f:
                header = f.read(25)
        except OSError:
            return 8  # Pillow then reports why the file cannot be read
        return header[24] if len(header) == 25 and header[12:16] == b"IHDR" else 8

    def _read_still_ffmpeg(self) -> np.ndarray:
        """Decode a float HDR image or a 16-bit PNG with FFmpeg's image decoders."""
        what = "an HDR image" if self.is_linear else "a 16-bit PNG"
        try:
            with av.open(str(self.path)) as container:
                frame = next(container.decode(video=0), None)
                if frame is None:
                    raise InputError(f"{self.path}: cannot be read as {what}: it holds no image")
                if not self.is_linear:
                    rgba16 = frame.to_ndarray(format="rgba64le").astype(np.uint32)
                    # Round to the nearest 8-bit value (x * 255 / 65535) rather than dropping the low byte.
                    rgba = ((rgba16 * 255 + 32767) // 65535).astype(np.uint8)
                    rgba[..., 3] = 255
                    return rgba
                # The native float layout: swscale clamps float grey to [0, 1] when converting.
                pixels = frame.to_ndarray()
        except (av.FFmpegError, OSError, ValueError, IndexError) as exc:
            raise InputError(f"{self.path}: cannot be read as {what}: {_reason(exc)}") from None
        if pixels.dtype.kind != "f":
            raise InputError(f"{self.path}: expected float pixels in an HDR image, got {frame.format.name}")
        if pixels.ndim == 2:
            pixels = pixels[..., None]  # grey: broadcast to R, G and B below
        rgba = np.ones((*pixels.shape[:2], 4), np.float32)
        rgba[..., :3] = pixels[..., :3]
        return self._replace_non_finite(rgba)

    def _replace_non_finite(self, rgba: np.ndarray) -> np.ndarray:
        """Replace NaN by 0 and ±Inf by the largest finite value / 0, warning once."""
        bad = ~np.isfinite(rgba)
        if bad.any():
            finite = rgba[~bad]
            peak = float(finite.max()) if finite.size else 0.0
            np.nan_to_num(rgba, copy=False, nan=0.0, posinf=peak, neginf=0.0)
            warnings.warn(
                f"{self.path}: {int(bad.sum())} NaN/Inf values replaced (NaN and -Inf by 0, +Inf by {peak:g})",
                stacklevel=5,
            )
        return rgba

    def _open_video(self) -> np.ndarray:
        try:
            self._container = av.open(str(self.path))
        except (av.FFmpegError, OSError, ValueError) as exc:
            raise InputError(f"{self.path}: cannot be read as a video: {_reason(exc)}") from None
        container = self._container
        if not container.streams.video:
            self.close()
            raise InputError(f"{self.path}: has no video stream")
        self.has_audio = bool(container.streams.audio)
        self._stream = stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        self._time_base = stream.time_base
        rate = stream.average_rate or stream.guessed_rate
        self.fps = float(rate) if rate else 30.0
        if stream.duration:
            self.duration = float(stream.duration * stream.time_base)
        elif container.duration:
            self.duration = container.duration / av.time_base
        else:
            self.duration = (stream.frames or 1) / self.fps
        self.frame_count = stream.frames or max(1, round(self.duration * self.fps))

        # The first frame's pts is t = 0; later frames are timed relative to it.
        self._origin = None
        self._restart_decoding()
        self._cur = self._peek()
        if self._cur is None:
            self.close()
            raise InputError(f"{self.path}: no video frame could be decoded (truncated or corrupt file?)")
        self._next = None
        self._cur_array = None
        return self._current_array()

    # ----------------------------------------------------------------------------------- decoding
    def _restart_decoding(self) -> None:
        self._frames = self._decode()
        self._next = None
        self._eof = False

    def _decode(self):
        """Yield (time in seconds, av.VideoFrame), counting and skipping packets that fail to decode."""
        packets = self._container.demux(self._stream)
        last_time = None
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                return
            except av.FFmpegError:  # an unreadable rest of the file ends the video
                self._corrupt_frames += 1
                return
            try:
                frames = packet.decode()
            except av.FFmpegError:  # the previous frame stays current over the gap
                self._corrupt_frames += 1
                continue
            for frame in frames:
                if frame.pts is None:
                    time = 0.0 if last_time is None else last_time + 1.0 / self.fps
                else:
                    if self._origin is None:
                        self._origin = frame.pts
                    time = float((frame.pts - self._origin) * self._time_base)
                last_time = time
                yield time, frame

    def _peek(self):
        """The next decoded (time, frame) without consuming it, or None at the end of the video."""
        if self._next is None and not self._eof:
            self._next = next(self._frames, None)
            self._eof = self._next is None
        return self._next

    def _seek(self, t: float) -> None:
        self.seek_count += 1
        eps = 1e-6 / self.fps
        origin = self._origin or 0
        first = None
        # Seek to the keyframe before t; if the index put us after t, start again from the beginning.
        for offset in (origin + int(t / self._time_base), origin):
            try:
                self._container.seek(offset, stream=self._stream, backward=True)
            except av.FFmpegError:
                continue
            self._restart_decoding()
            first = self._peek()
            if first is not None and first[0] <= t + eps:
                break
        if first is None:
            raise InputError(f"{self.path}: no frame could be decoded after seeking to {t:.3f} s")
        self._cur, self._next, self._cur_array = first, None, None

    def _current_array(self) -> np.ndarray:
        if self._cur_array is None:
            frame = self._cur[1]
            kwargs = {}
            if self.decode_width and self.decode_width < self.width:
                # Decode straight to the size the view needs (swscale's area filter): for a 4K
                # source shown at 720p this is 2.6x cheaper than full size and the GPU gets a
                # texture it does not have to minify.
                s = self.decode_width / self.width
                kwargs = dict(width=max(2, int(round(frame.width * s / 2)) * 2),
                              height=max(2, int(round(frame.height * s / 2)) * 2), interpolation="AREA")
            self._cur_array = self._select_eye(frame.to_ndarray(format="rgba", **kwargs))
            self._cur_array.flags.writeable = False
        return self._cur_array

    @property
    def decode_width(self):
        """Deliver video frames scaled to this eye width (px, 2:1 kept); ``None``: the native size.
        Stills are not scaled."""
        return getattr(self, "_decode_width", None)

    @decode_width.setter
    def decode_width(self, width):
        if width != self.decode_width:
            self._decode_width = width
            self._cur_array = None

    def _select_eye(self, frame: np.ndarray) -> np.ndarray:
        h, w = frame.shape[:2]
        second = self.eye == "right"
        if self.layout == "top-bottom":
            frame = frame[h // 2 :2 * (h // 2)] if second else frame[: h // 2]
        elif self.layout == "left-right":
            frame = frame[:, w // 2 :2 * (w // 2)] if second else frame[:, : w // 2]
        return np.ascontiguousarray(frame)

    # ----------------------------------------------------------------------------------- public
    def frame_at(self, t: float) -> np.ndarray:
        """The frame shown at time t.

        Parameters
        ----------
        t : float
            Time in seconds; wrapped modulo `duration` when `loop` is True, clamped to the first and
            last frame otherwise.

        Returns
        -------
        numpy.ndarray
            A read-only (height, width, 4) array: uint8 sRGB RGBA with alpha 255, or for a linear HDR
            still float32 RGBA with alpha 1. It is the frame with the last timestamp <= t.

        Notes
        -----
        Increasing t by about a frame decodes forward without seeking; the demuxer seeks only when t
        goes backwards or jumps more than 2 s ahead.
        """
        if self.is_still:
            return self._still
        if self._container is None:
            raise RuntimeError(f"{self.path}: frame_at() on a closed VideoSource")
        if self.loop and self.duration > 0:
            t = t % self.duration
        t = max(float(t), 0.0)
        eps = 1e-6 / self.fps  # so t = k / fps in floating point selects frame k, not k - 1
        cur_time = self._cur[0]
        if t < cur_time - eps or (t > cur_time + _MAX_FORWARD_DECODE_S and not self._eof):
            self._seek(t)
        # Beyond the last frame (loop=False, or a duration longer than the frames) the last one holds.
        while (nxt := self._peek()) is not None and nxt[0] <= t + eps:
            self._cur, self._next, self._cur_array = nxt, None, None
        return self._current_array()

    def close(self) -> None:
        """Close the file; warn once if corrupt frames were replaced by the previous frame."""
        if self._container is not None:
            self._container.close()
            self._container = None
            self._frames = None
            if self._corrupt_frames:
                warnings.warn(
                    f"{self.path}: {self._corrupt_frames} corrupt frames replaced by the previous frame",
                    stacklevel=2,
                )

    def __enter__(self) -> VideoSource:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def __repr__(self) -> str:
        kind = "still" if self.is_still else f"{self.fps:.3f} fps, {self.duration:.3f} s"
        return f"VideoSource({str(self.path)!r}, {self.width}x{self.height}, {kind}, layout={self.layout!r})"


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
