"""Reading 360° video files and still images as frames addressed by time.

Videos are decoded with PyAV. Still images are one-frame sources: JPEG and 8-bit PNG through Pillow,
16-bit PNG, Radiance ``.hdr`` and OpenEXR ``.exr`` through FFmpeg's own image decoders (imageio has
no float ``.hdr`` reader without the FreeImage plugin; FFmpeg's ``hdr`` and ``exr`` decoders give
exact float32 values).

Bad input, and what happens to it (the messages are one line and start with the path):

- missing, a folder, empty, an unknown extension, no video stream, nothing decodable, a truncated
  container without its index: :class:`~uwmr.errors.InputError`.
- a name that lies about the content: the extension says how the pixels are read (sRGB video or
  image, linear HDR), so the first bytes are checked against it and a mismatch is an error that
  names what the content is and the extension to use (a JPEG named ``.mp4``, an MP4 named
  ``.txt``). JPEG and PNG count as one kind (Pillow reads either by its content); so do all video
  containers (FFmpeg probes them). Content that is not recognised goes to the decoder, which says
  why it cannot read it.
- frames smaller than `MIN_WIDTH` x `MIN_HEIGHT`, or not 2:1 within one pixel (`require_equirect`:
  the height within one pixel of half the width, |width - 2 height| <= 2): an error with the size
  and what is expected. An off-by-one width or height (3841x1920, 3840x1921, as some stitchers and
  crops produce) is accepted as it is and mapped over the whole sphere (a distortion under 0.1°).
- a video that ends before the length its index states (an MP4 written with its index first and
  cut off): handled, its last frame holds; `VideoSource.truncated_at` and an :class:`InputWarning`.
- corrupt frames in a video (a packet the decoder rejects, a frame it flags as corrupt): handled,
  the previous good frame stays on screen; they are counted in `VideoSource.replaced_frames` and
  reported by one :class:`InputWarning` when the source is closed.
- NaN and Inf in an HDR still: handled, NaN and -Inf become 0, +Inf the largest finite value (at
  most `HDR_MAX`); counted in `VideoSource.non_finite_values` and reported by one
  :class:`InputWarning`. Then every value is clamped to [0, `HDR_MAX`] (1e9: the GPU's linear textures are 32-bit
  floats, which hold a real sun, e.g. quarry_01_1k.hdr's 86528, beyond a half float's 65504; the
  clamp keeps RGBE's 1e38 from overflowing the analysis; negative light is 0), counted in
  `VideoSource.clamped_values` without a warning.
"""

from __future__ import annotations

import queue
import threading
import warnings
from pathlib import Path

import av
import numpy as np
from PIL import Image, ImageOps

from uwmr.errors import InputError, InputWarning
from uwmr.video.spherical import STEREO_MODES

STILL_EXTENSIONS = {".jpg", ".jpeg", ".png", ".hdr", ".exr"}
VIDEO_EXTENSIONS = {".mp4", ".mov", ".mkv", ".webm", ".m4v", ".avi"}
HDR_EXTENSIONS = {".hdr", ".exr"}
LAYOUTS = STEREO_MODES  # the stereo packings a source can have (the st3d box's modes)
EYES = ("left", "right")

#: The smallest frame (one eye, pixels) that is rendered; below it a source is refused.
MIN_WIDTH, MIN_HEIGHT = 16, 8
#: The largest value of a linear HDR still: the largest finite half float (the GPU texture format).
HDR_MAX = 1.0e9  # far above any sun in file units; its squares stay finite in float32 sums

# What the first bytes say a file is, and the extensions for each kind.
_KIND_NAMES = {"image": "a JPEG or PNG image", "hdr": "a Radiance HDR image", "exr": "an OpenEXR image",
               "video": "a video"}
_KIND_SUFFIX = {"image": ".jpg or .png", "hdr": ".hdr", "exr": ".exr", "video": ".mp4 (or .mov/.mkv/.webm)"}
_SUFFIX_KIND = {".jpg": "image", ".jpeg": "image", ".png": "image", ".hdr": "hdr", ".exr": "exr",
                **{s: "video" for s in VIDEO_EXTENSIONS}}
_QUICKTIME_ATOMS = (b"ftyp", b"moov", b"mdat", b"wide", b"free", b"skip", b"pnot")


def sniff(head: bytes):
    """The kind of file its first bytes show: "image" (JPEG, PNG), "hdr", "exr", "video" or None."""
    if head.startswith(b"\xff\xd8\xff") or head.startswith(b"\x89PNG\r\n\x1a\n"):
        return "image"
    if head.startswith((b"#?RADIANCE", b"#?RGBE")):
        return "hdr"
    if head.startswith(b"\x76\x2f\x31\x01"):
        return "exr"
    if head[4:8] in _QUICKTIME_ATOMS or head.startswith(b"\x1a\x45\xdf\xa3") or \
            (head.startswith(b"RIFF") and head[8:12] == b"AVI "):
        return "video"
    return None


# Decoding forward through this many seconds is cheaper than a seek to a keyframe and decoding from there.
_MAX_FORWARD_DECODE_S = 2.0


def decoder_reason(exc: BaseException) -> str:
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
        If True, reject frames that are not 2:1 within one pixel (after eye selection: the height
        within one pixel of half the width) instead of stretching them. Frames smaller than
        `MIN_WIDTH` x `MIN_HEIGHT` are always rejected.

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
    truncated_at : float or None
        The time of the last frame when the video ended well before the length its index states
        (a cut-off MP4 with its index at the front); the last frame holds for the rest. Reported by
        an :class:`InputWarning` at `close`.
    replaced_frames : int
        How many video frames could not be decoded (or were flagged corrupt by the decoder) and were
        replaced by the previous good frame, so far; each frame is counted once, also when a seek
        decodes it again. Reported by an :class:`InputWarning` at `close`.
    non_finite_values : int
        For an HDR still: how many NaN/Inf channel values were replaced (reported by an
        :class:`InputWarning` when the file is opened).
    clamped_values : int
        For an HDR still: how many channel values outside [0, `HDR_MAX`] were clamped (no warning).

    Raises
    ------
    uwmr.errors.InputError
        For a bad layout or eye, or a file that is missing, empty, of an unknown type, named for
        another kind of content, unreadable, without a decodable video frame, too small, or not 2:1
        equirectangular.

    Notes
    -----
    `frame_at` and `close` are not thread-safe; a `FramePrefetcher` owns the source while it runs.
    """

    def __init__(self, path, layout="mono", eye="left", loop=True, require_equirect=True, decode="software"):
        self.path = Path(path)
        if layout not in LAYOUTS:
            raise InputError(f"video.layout is {layout!r}, expected one of {', '.join(LAYOUTS)}")
        if eye not in EYES:
            raise InputError(f"video.eye is {eye!r}, expected one of {', '.join(EYES)}")
        self.layout, self.eye, self.loop = layout, eye, loop
        self.decode = decode  # "software" or "cuda" (uwmr.video.codecs.choose_decoder)
        self.seek_count = 0
        self.has_audio = False
        self._container = None
        self._corrupt = set()   # ids (pts or packet position) of frames replaced by the previous one
        self._warned = False
        self._shown = None      # the last frame converted to RGBA, shown again when one fails to convert
        self.non_finite_values = self.clamped_values = 0
        self.truncated_at = None
        self._pending = None    # a warning about the still, issued when it has passed the checks

        suffix = self._check_file()
        self.is_still = suffix in STILL_EXTENSIONS
        self.is_linear = suffix in HDR_EXTENSIONS
        if self.is_still:
            frame = self._read_still(suffix)
            self.fps, self.duration, self.frame_count = 30.0, 0.0, 1
        else:
            frame = self._open_video()
        self.height, self.width = frame.shape[:2]
        if self.width < MIN_WIDTH or self.height < MIN_HEIGHT:
            self._refuse()
            raise InputError(
                f"{self.path}: frame is {self.width}x{self.height} after layout {layout!r}, too small: "
                f"expected at least {MIN_WIDTH}x{MIN_HEIGHT} pixels (a 2:1 equirectangular frame)"
            )
        if require_equirect and abs(self.width - 2 * self.height) > 2:  # height within 1 px of width/2
            self._refuse()
            raise InputError(
                f"{self.path}: frame is {self.width}x{self.height} after layout {layout!r}, "
                "expected a 2:1 equirectangular frame (width = 2 x height); "
                "set video.layout (--set video.layout=top-bottom or left-right) if it is a stereo video"
            )
        if self._pending is not None:
            warnings.warn(self._pending, stacklevel=2)

    # ----------------------------------------------------------------------------------- opening
    def _check_file(self) -> str:
        """Check that the path is a non-empty file of a known type; return its lower-case suffix."""
        if not self.path.exists():
            raise InputError(f"{self.path}: no such file")
        if self.path.is_dir():
            raise InputError(f"{self.path}: is a folder, expected a video file or still image")
        suffix = self.path.suffix.lower()
        try:
            with open(self.path, "rb") as f:
                head = f.read(16)
        except OSError as exc:
            raise InputError(f"{self.path}: cannot be opened: {decoder_reason(exc)}") from None
        kind = sniff(head)
        if suffix not in STILL_EXTENSIONS | VIDEO_EXTENSIONS:
            supported = " ".join(sorted(STILL_EXTENSIONS | VIDEO_EXTENSIONS))
            hint = f"; the content looks like {_KIND_NAMES[kind]}: rename it to {_KIND_SUFFIX[kind]}" if kind else ""
            raise InputError(f"{self.path}: unsupported file type {suffix or '(none)'!r}, expected one of "
                             f"{supported}{hint}")
        if not head:
            raise InputError(f"{self.path}: file is empty (0 bytes)")
        expected = _SUFFIX_KIND[suffix]
        if kind is not None and kind != expected:
            raise InputError(f"{self.path}: the content is {_KIND_NAMES[kind]}, but the name ends in {suffix}, "
                             f"which is for {_KIND_NAMES[expected].split(' ', 1)[1]}s; "
                             f"rename it to {_KIND_SUFFIX[kind]}")
        self._png = head.startswith(b"\x89PNG")
        return suffix

    def _read_still(self, suffix: str) -> np.ndarray:
        if suffix in HDR_EXTENSIONS or (self._png and self._png_bit_depth() == 16):
            frame = self._read_still_ffmpeg()
        else:
            try:
                # A 16K panorama is a photo, not a decompression bomb: no warning below Pillow's limit.
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", Image.DecompressionBombWarning)
                    with Image.open(self.path) as image:
                        frame = np.array(ImageOps.exif_transpose(image).convert("RGBA"))
            except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
                raise InputError(f"{self.path}: cannot be read as an image: {decoder_reason(exc)}") from None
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
            if self.path.suffix.lower() != ".hdr":
                raise InputError(f"{self.path}: cannot be read as {what}: {decoder_reason(exc)}") from None
            from .rgbe import read_rgbe  # FFmpeg refuses some valid RGBE files (Poly Haven's)

            try:
                pixels = read_rgbe(self.path)
            except InputError:  # not RGBE either: FFmpeg's reason, as before
                raise InputError(f"{self.path}: cannot be read as {what}: {decoder_reason(exc)}") from None
        if pixels.dtype.kind != "f":
            raise InputError(f"{self.path}: expected float pixels in an HDR image, got {frame.format.name}")
        if pixels.ndim == 2:
            pixels = pixels[..., None]  # grey: broadcast to R, G and B below
        rgba = np.ones((*pixels.shape[:2], 4), np.float32)
        rgba[..., :3] = pixels[..., :3]
        return self._replace_non_finite(rgba)

    def _replace_non_finite(self, rgba: np.ndarray) -> np.ndarray:
        """Replace NaN and -Inf by 0 and +Inf by the largest finite value (warning once), then clamp
        to [0, `HDR_MAX`] (silently)."""
        rgb = rgba[..., :3]
        bad = ~np.isfinite(rgb)
        self.non_finite_values = int(np.count_nonzero(bad))
        if self.non_finite_values:
            finite = rgb[~bad]
            peak = min(float(finite.max()), HDR_MAX) if finite.size else 0.0
            np.nan_to_num(rgb, copy=False, nan=0.0, posinf=peak, neginf=0.0)
            self._pending = InputWarning(  # issued once the frame has passed the checks
                f"{self.path}: {self.non_finite_values} NaN/Inf values replaced (NaN and -Inf by 0, +Inf by {peak:g})",
                self.path, self.non_finite_values, "non_finite")
        del bad
        self.clamped_values = int(np.count_nonzero((rgb < 0.0) | (rgb > HDR_MAX)))
        if self.clamped_values:
            np.clip(rgb, 0.0, HDR_MAX, out=rgb)
        return rgba

    def _hwaccel(self):
        """PyAV's CUDA hwaccel for ``decode = "cuda"`` (frames come back in system memory), else None."""
        if self.decode != "cuda":
            return None
        from av.codec.hwaccel import HWAccel
        return HWAccel(device_type="cuda", allow_software_fallback=False)

    def _open_video(self) -> np.ndarray:
        try:
            self._container = av.open(str(self.path), hwaccel=self._hwaccel())
        except (av.FFmpegError, OSError, ValueError) as exc:
            raise InputError(f"{self.path}: cannot be read as a video: {decoder_reason(exc)}") from None
        container = self._container
        if not container.streams.video:
            self._refuse()
            raise InputError(f"{self.path}: has no video stream")
        self.has_audio = bool(container.streams.audio)
        self._stream = stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        self._time_base = stream.time_base
        rate = stream.average_rate or stream.guessed_rate
        self.fps = float(rate) if rate else 30.0
        # The length the stream's index states (exact in MP4/MOV), to notice a cut-off file.
        self._stated_duration = float(stream.duration * stream.time_base) if stream.duration else None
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
            self._refuse()
            raise InputError(f"{self.path}: no video frame could be decoded (truncated or corrupt file?)")
        self._next = None
        self._cur_array = self._shown = None
        self._frame_size = (self._cur[1].width, self._cur[1].height)
        return self._current_array()

    # ----------------------------------------------------------------------------------- decoding
    def _restart_decoding(self) -> None:
        self._frames = self._decode()
        self._next = None
        self._eof = False

    def _decode(self):
        """Yield (time in seconds, av.VideoFrame) of the good frames: packets that fail to decode and
        frames the decoder flags as corrupt are counted and skipped, so the previous frame stays."""
        packets = self._container.demux(self._stream)
        last_time = None
        while True:
            try:
                packet = next(packets)
            except StopIteration:
                self._check_end(last_time)
                return
            except (av.FFmpegError, OSError):  # an unreadable rest of the file ends the video
                self._corrupt.add(("end of file",))
                self._check_end(last_time)
                return
            try:
                frames = packet.decode()
            except (av.FFmpegError, OSError):  # the previous frame stays current over the gap
                self._corrupt.add(self._frame_id(packet.pts, packet.pos))
                continue
            for frame in frames:
                if frame.is_corrupt:
                    self._corrupt.add(self._frame_id(frame.pts, None))
                    continue
                if frame.pts is None:
                    time = 0.0 if last_time is None else last_time + 1.0 / self.fps
                else:
                    if self._origin is None:
                        self._origin = frame.pts
                    time = float((frame.pts - self._origin) * self._time_base)
                last_time = time
                yield time, frame

    def _check_end(self, last_time) -> None:
        """Note a video that ends well before the length its index states (a cut-off file)."""
        stated = self._stated_duration
        if last_time is not None and stated and last_time < stated - 2.5 / self.fps:
            self.truncated_at = max(self.truncated_at or 0.0, last_time)

    def _frame_id(self, pts, pos):
        """What identifies a corrupt frame, so a seek that decodes it again does not count it twice."""
        if pts is not None:
            return pts
        return ("pos", pos) if pos is not None and pos >= 0 else ("unknown", len(self._corrupt))

    @property
    def replaced_frames(self) -> int:
        """Video frames replaced by the previous good frame so far (see the class docstring)."""
        return len(self._corrupt)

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
            fw, fh = self._frame_size
            kwargs = {}
            if self.decode_width and self.decode_width < self.width:
                # Decode straight to the size the view needs (swscale's area filter): for a 4K
                # source shown at 720p this is 2.6x cheaper than full size and the GPU gets a
                # texture it does not have to minify.
                s = self.decode_width / self.width
                kwargs = dict(width=max(2, int(round(fw * s / 2)) * 2),
                              height=max(2, int(round(fh * s / 2)) * 2), interpolation="AREA")
            elif (frame.width, frame.height) != (fw, fh):
                kwargs = dict(width=fw, height=fh)  # a size change mid-stream keeps the first size
            try:
                array = frame.to_ndarray(format="rgba", **kwargs)
            except (av.FFmpegError, OSError, ValueError) as exc:
                if self._shown is None:
                    raise InputError(f"{self.path}: the frame at {self._cur[0]:.3f} s cannot be converted "
                                     f"to RGBA: {decoder_reason(exc)}") from None
                self._corrupt.add(self._frame_id(frame.pts, None))
                self._cur_array = self._shown
                return self._cur_array
            self._cur_array = self._select_eye(array)
            self._cur_array.flags.writeable = False
            self._shown = self._cur_array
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

    def _refuse(self) -> None:
        """Close a source that is being refused with an error: that one line says it all, so the
        problems worked around while opening it are not reported too."""
        self._warned = True
        self.close()

    def close(self) -> None:
        """Close the file; warn once (an :class:`InputWarning`) if corrupt frames were replaced."""
        if self._container is not None:
            self._container.close()
            self._container = None
            self._frames = None
            if self._warned:
                return
            self._warned = True
            if self.replaced_frames:
                warnings.warn(
                    InputWarning(f"{self.path}: {self.replaced_frames} corrupt frames replaced by the previous frame",
                                 self.path, self.replaced_frames, "corrupt_frames"),
                    stacklevel=2,
                )
            if self.truncated_at is not None:
                warnings.warn(
                    InputWarning(f"{self.path}: the video ends at {self.truncated_at:.2f} s, before the "
                                 f"{self._stated_duration:.2f} s its index states (a cut-off file?); its last "
                                 "frame is shown for the rest", self.path, 1, "truncated"),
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
