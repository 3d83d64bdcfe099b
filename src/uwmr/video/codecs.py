"""Which encoder writes a render and which decoder reads the source: H.264 or HEVC, software or
the GPU (NVENC, CUDA), and the limits of what players decode.

Why HEVC: a 360° film for a headset is 5.7K-8K wide, and H.264 stops at level 5.2 in the players
that decode it (ITU-T H.264 Table A-1: at most 36 864 macroblocks of 16x16 a frame, e.g.
4096x2304, and 2 073 600 a second). Quest-class headsets and phones play larger files only as HEVC,
tagged ``hvc1`` in the MP4 (Apple's players ignore ``hev1``). HEVC level 6.2 (ITU-T H.265 Table
A.8) allows 35 651 584 luma samples a frame (8192x4320) and 4 278 190 080 a second.

``output.codec = auto`` (the default) writes H.264 while the frame fits level 5.2 and is at most
4096 px wide, HEVC above; ``h264`` beyond the level is refused with one line naming the limit and
``--set output.codec=hevc``. ``output.encoder = auto`` uses NVENC when FFmpeg can open it (a
working NVIDIA device and driver), else the software encoder (libx264 / libx265); ``nvenc`` where
it cannot be opened is one line. ``video.decode`` does the same for decoding (CUDA hwaccel).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from fractions import Fraction

import av

from ..errors import ParameterError

CODECS = ("auto", "h264", "hevc")
ENCODERS = ("auto", "software", "nvenc")
DECODERS = ("auto", "software", "cuda")
BIT_DEPTHS = (8, 10)
#: H.264 level 5.2 (ITU-T H.264 Table A-1): macroblocks a frame and a second.
H264_MAX_FS, H264_MAX_MBPS = 36864, 2073600
#: HEVC level 6.2 (ITU-T H.265 Table A.8): luma samples a frame and a second; a side is at most
#: sqrt(8 x MaxLumaPs).
HEVC_MAX_PS, HEVC_MAX_SPS = 35651584, 4278190080
#: The widest frame ``auto`` still writes as H.264 (headset players' H.264 decoders stop there).
AUTO_H264_MAX_WIDTH = 4096
_SOFTWARE = {"h264": "libx264", "hevc": "libx265"}
_NVENC = {"h264": "h264_nvenc", "hevc": "hevc_nvenc"}
# x264 presets to NVENC's p1 (fastest) .. p7 (best).
_NVENC_PRESETS = {"ultrafast": "p1", "superfast": "p1", "veryfast": "p2", "faster": "p3", "fast": "p4",
                  "medium": "p5", "slow": "p6", "slower": "p7", "veryslow": "p7", "placebo": "p7"}
#: x265's CRF for the same look as x264's is about 5 higher (x265's default 28 ~ x264's 23, as
#: FFmpeg's H.265 guide says).
X265_CRF_OFFSET = 5


def h264_limit(width: int, height: int, fps: float) -> str | None:
    """Why an H.264 stream of this size and rate exceeds level 5.2, or None if it fits."""
    mbs = math.ceil(width / 16) * math.ceil(height / 16)
    if mbs > H264_MAX_FS:
        return (f"{width}x{height} is {mbs} macroblocks a frame, over H.264 level 5.2's {H264_MAX_FS} "
                "(e.g. 4096x2304) that players decode")
    if mbs * fps > H264_MAX_MBPS:
        return (f"{width}x{height} at {fps:g} fps is {mbs * fps:.0f} macroblocks a second, over H.264 "
                f"level 5.2's {H264_MAX_MBPS} that players decode")
    return None


def hevc_limit(width: int, height: int, fps: float) -> str | None:
    """Why an HEVC stream of this size and rate exceeds level 6.2, or None if it fits."""
    side = int(math.sqrt(8 * HEVC_MAX_PS))
    if width * height > HEVC_MAX_PS or max(width, height) > side:
        return (f"{width}x{height} is over HEVC level 6.2's {HEVC_MAX_PS} samples a frame (at most "
                f"{side} px a side, e.g. 8192x4320)")
    if width * height * fps > HEVC_MAX_SPS:
        return f"{width}x{height} at {fps:g} fps is over HEVC level 6.2's {HEVC_MAX_SPS} samples a second"
    return None


def pick_codec(codec: str, width: int, height: int, fps: float, bit_depth: int = 8) -> str:
    """``h264`` or ``hevc`` for ``output.codec`` (``auto``: H.264 while it is at most 4096 px wide,
    fits level 5.2 and is 8-bit, else HEVC)."""
    if codec != "auto":
        return codec
    if width > AUTO_H264_MAX_WIDTH or h264_limit(width, height, fps) or bit_depth != 8:
        return "hevc"
    return "h264"


@functools.lru_cache(maxsize=None)
def nvenc_unavailable(name: str) -> str | None:
    """Why FFmpeg cannot open encoder ``name`` (e.g. ``hevc_nvenc``) here, or None when it can: a
    256x256 context is opened, which needs a working device and driver (cached per process)."""
    try:
        av.codec.Codec(name, "w")
    except (av.FFmpegError, ValueError):
        return f"{name} is not in this FFmpeg build"
    try:
        ctx = av.codec.CodecContext.create(name, "w")
        ctx.width, ctx.height, ctx.pix_fmt = 256, 256, "yuv420p"
        ctx.time_base = Fraction(1, 30)
        ctx.open()
    except (av.FFmpegError, OSError, ValueError) as exc:
        return f"{name} cannot be opened ({getattr(exc, 'strerror', None) or exc})"
    return None


@functools.lru_cache(maxsize=None)
def cuda_decode_unavailable() -> str | None:
    """Why FFmpeg cannot create a CUDA device for decoding here, or None when it can (cached)."""
    from av.codec.hwaccel import HWAccel, hwdevices_available
    if "cuda" not in hwdevices_available():
        return "this FFmpeg build has no CUDA hwaccel"
    try:
        HWAccel(device_type="cuda", allow_software_fallback=False).create(av.codec.Codec("h264", "r"))
    except (av.FFmpegError, OSError, ValueError) as exc:
        return f"no CUDA device could be opened ({getattr(exc, 'strerror', None) or exc})"
    return None


@dataclass
class Encoding:
    """The encoder a render uses, as :class:`uwmr.video.VideoWriter` arguments.

    ``codec``: ``h264`` or ``hevc``; ``encoder``: the FFmpeg encoder; ``options``: its private
    options; ``bit_depth``: 8 (yuv420p) or 10 (yuv420p10le); ``note``: why it was chosen (the
    fallback from a GPU, for the progress output).
    """

    codec: str
    encoder: str
    options: dict = field(default_factory=dict)
    bit_depth: int = 8
    note: str = ""

    @property
    def hardware(self) -> bool:
        return self.encoder.endswith("_nvenc")

    def describe(self) -> str:
        """One line for the progress output, e.g. ``HEVC 10-bit, libx265 (software)``."""
        kind = "GPU" if self.hardware else "software"
        text = f"{'H.264' if self.codec == 'h264' else 'HEVC'} {self.bit_depth}-bit, {self.encoder} ({kind})"
        return f"{text}: {self.note}" if self.note else text

    def writer_options(self) -> dict:
        return {"codec": self.encoder, "options": dict(self.options), "bit_depth": self.bit_depth}


def encoder_options(codec: str, encoder: str, crf: int, preset: str) -> dict:
    """Private options of FFmpeg encoder ``encoder`` for ``output.crf`` and ``output.preset`` (given
    in x264's terms; ``crf = 0`` is lossless for every encoder)."""
    if encoder == "libx264":
        return {"crf": str(crf), "preset": preset}
    if encoder == "libx265":
        # x265 writes its banner on stderr unless told not to; crf 0 is not lossless in x265.
        params = "log-level=error:lossless=1" if crf == 0 else "log-level=error"
        opts = {"preset": preset, "x265-params": params}
        if crf:
            opts["crf"] = str(min(51, crf + X265_CRF_OFFSET))
        return opts
    if encoder.endswith("_nvenc"):
        # Constant quality (VBR with a cq target) is NVENC's counterpart of a CRF.
        if crf == 0:
            return {"preset": "p7", "tune": "lossless"}
        return {"preset": _NVENC_PRESETS.get(preset, "p4"), "rc": "vbr", "cq": str(crf), "b": "0"}
    return {}


def choose_encoding(codec: str = "auto", encoder: str = "auto", width: int = 1280, height: int = 720,
                    fps: float = 30.0, crf: int = 18, preset: str = "veryfast", bit_depth: int = 8,
                    where=lambda key: key) -> Encoding:
    """The encoding of a render of ``width`` x ``height`` at ``fps`` (parameters ``output.*``).

    Raises
    ------
    uwmr.errors.ParameterError
        H.264 beyond level 5.2, HEVC beyond 6.2, 10-bit H.264, or ``encoder = nvenc`` where NVENC
        cannot be opened: one line naming the parameter and what to set instead.
    """
    if codec not in CODECS:
        raise ParameterError(f"{where('output.codec')}: {codec!r} is not one of {', '.join(CODECS)}")
    if encoder not in ENCODERS:
        raise ParameterError(f"{where('output.encoder')}: {encoder!r} is not one of {', '.join(ENCODERS)}")
    if bit_depth not in BIT_DEPTHS:
        raise ParameterError(f"{where('output.bit_depth')}: {bit_depth!r} must be 8 or 10")
    chosen = pick_codec(codec, width, height, fps, bit_depth)
    if chosen == "h264":
        limit = h264_limit(width, height, fps)
        if limit:
            raise ParameterError(f"{where('output.codec')}: {limit}; use --set output.codec=hevc")
        if bit_depth == 10:
            raise ParameterError(f"{where('output.bit_depth')}: 10-bit is written as HEVC only (players "
                                 "decode 8-bit H.264); use --set output.codec=hevc")
    else:
        limit = hevc_limit(width, height, fps)
        if limit:
            raise ParameterError(f"{where('output.width/height')}: {limit}; choose a smaller output size")
    note = ""
    name = _SOFTWARE[chosen]
    if encoder != "software":
        why = nvenc_unavailable(_NVENC[chosen])
        if why is None:
            name = _NVENC[chosen]
        elif encoder == "nvenc":
            raise ParameterError(f"{where('output.encoder')}: nvenc is not available: {why}; use "
                                 "--set output.encoder=software (or auto)")
        else:
            note = f"no working NVENC ({why})"
    return Encoding(chosen, name, encoder_options(chosen, name, crf, preset), bit_depth, note)


def choose_decoder(decode: str = "auto", where=lambda key: key) -> tuple[str, str]:
    """(``software`` or ``cuda``, why) for ``video.decode``.

    Raises
    ------
    uwmr.errors.ParameterError
        ``cuda`` where no CUDA device can be opened.
    """
    if decode not in DECODERS:
        raise ParameterError(f"{where('video.decode')}: {decode!r} is not one of {', '.join(DECODERS)}")
    if decode == "software":
        return "software", ""
    why = cuda_decode_unavailable()
    if why is None:
        return "cuda", ""
    if decode == "cuda":
        raise ParameterError(f"{where('video.decode')}: cuda is not available: {why}; use "
                             "--set video.decode=software (or auto)")
    return "software", f"no CUDA decoding ({why})"
