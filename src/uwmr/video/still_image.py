"""Reading a still image as one frame: JPEG and 8-bit PNG as sRGB, 16-bit PNG rounded to 8 bits,
Radiance ``.hdr`` and OpenEXR ``.exr`` as linear float HDR.

JPEG and 8-bit PNG go through Pillow; 16-bit PNG, ``.hdr`` and ``.exr`` through FFmpeg's own image
decoders (imageio has no float ``.hdr`` reader without the FreeImage plugin; FFmpeg's ``hdr`` and
``exr`` decoders give exact float32 values), and an RGBE file FFmpeg refuses through
:func:`uwmr.video.rgbe.read_rgbe`. NaN and -Inf in an HDR image become 0, +Inf the largest finite
value (at most `HDR_MAX`), reported by one :class:`~uwmr.errors.InputWarning`; then every value is
clamped to [0, `HDR_MAX`] without a warning.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import av
import numpy as np
from PIL import Image, ImageOps

from uwmr.errors import InputError, InputWarning
from uwmr.video.file_kinds import HDR_EXTENSIONS, decoder_reason

__all__ = ["HDR_MAX", "StillImage", "read_still"]

#: The largest value of a linear HDR still: the largest finite half float (the GPU texture format).
HDR_MAX = 1.0e9  # far above any sun in file units; its squares stay finite in float32 sums


@dataclass
class StillImage:
    """A decoded still and what was repaired in it.

    Attributes
    ----------
    rgba : numpy.ndarray
        ``(H, W, 4)``: ``uint8`` sRGB with alpha 255, or for a linear HDR image ``float32`` with
        alpha 1 (the whole image; a stereo layout's eye is not selected yet).
    non_finite_values : int
        HDR only: NaN/Inf channel values replaced.
    clamped_values : int
        HDR only: channel values outside [0, `HDR_MAX`] clamped.
    warning : uwmr.errors.InputWarning or None
        The warning about the replaced values, for the caller to issue once the frame has passed
        its checks.
    """

    rgba: np.ndarray
    non_finite_values: int = 0
    clamped_values: int = 0
    warning: InputWarning | None = None


def read_still(path: Path, suffix: str, png: bool) -> StillImage:
    """Decode the still image at ``path``.

    Parameters
    ----------
    path : pathlib.Path
        The image (already checked by :func:`uwmr.video.file_kinds.check_file`).
    suffix : str
        Its lower-case extension: ``.hdr`` and ``.exr`` are read as linear HDR.
    png : bool
        Whether the content is a PNG (its first bytes), to read a 16-bit one with FFmpeg.

    Returns
    -------
    StillImage

    Raises
    ------
    uwmr.errors.InputError
        When the file cannot be decoded as the image its name says.
    """
    if suffix in HDR_EXTENSIONS or (png and _png_bit_depth(path) == 16):
        return _read_still_ffmpeg(path, linear=suffix in HDR_EXTENSIONS)
    try:
        # A 16K panorama is a photo, not a decompression bomb: no warning below Pillow's limit.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(path) as image:
                frame = np.array(ImageOps.exif_transpose(image).convert("RGBA"))
    except (OSError, ValueError, SyntaxError, Image.DecompressionBombError) as exc:
        raise InputError(f"{path}: cannot be read as an image: {decoder_reason(exc)}") from None
    frame[..., 3] = 255
    return StillImage(frame)


def _png_bit_depth(path: Path) -> int:
    # The IHDR chunk always comes first: 8-byte signature, length, type, width, height, bit depth.
    try:
        with open(path, "rb") as f:
            header = f.read(25)
    except OSError:
        return 8  # Pillow then reports why the file cannot be read
    return header[24] if len(header) == 25 and header[12:16] == b"IHDR" else 8


def _read_still_ffmpeg(path: Path, linear: bool) -> StillImage:
    """Decode a float HDR image or a 16-bit PNG with FFmpeg's image decoders."""
    what = "an HDR image" if linear else "a 16-bit PNG"
    try:
        with av.open(str(path)) as container:
            frame = next(container.decode(video=0), None)
            if frame is None:
                raise InputError(f"{path}: cannot be read as {what}: it holds no image")
            if not linear:
                rgba16 = frame.to_ndarray(format="rgba64le").astype(np.uint32)
                # Round to the nearest 8-bit value (x * 255 / 65535) rather than dropping the low byte.
                rgba = ((rgba16 * 255 + 32767) // 65535).astype(np.uint8)
                rgba[..., 3] = 255
                return StillImage(rgba)
            # The native float layout: swscale clamps float grey to [0, 1] when converting.
            pixels = frame.to_ndarray()
    except (av.FFmpegError, OSError, ValueError, IndexError) as exc:
        if path.suffix.lower() != ".hdr":
            raise InputError(f"{path}: cannot be read as {what}: {decoder_reason(exc)}") from None
        from .rgbe import read_rgbe  # FFmpeg refuses some valid RGBE files (Poly Haven's)

        try:
            pixels = read_rgbe(path)
        except InputError:  # not RGBE either: FFmpeg's reason, as before
            raise InputError(f"{path}: cannot be read as {what}: {decoder_reason(exc)}") from None
    if pixels.dtype.kind != "f":
        raise InputError(f"{path}: expected float pixels in an HDR image, got {frame.format.name}")
    if pixels.ndim == 2:
        pixels = pixels[..., None]  # grey: broadcast to R, G and B below
    rgba = np.ones((*pixels.shape[:2], 4), np.float32)
    rgba[..., :3] = pixels[..., :3]
    return _replace_non_finite(path, rgba)


def _replace_non_finite(path: Path, rgba: np.ndarray) -> StillImage:
    """Replace NaN and -Inf by 0 and +Inf by the largest finite value (with a warning for the
    caller), then clamp to [0, `HDR_MAX`] (silently)."""
    rgb = rgba[..., :3]
    bad = ~np.isfinite(rgb)
    non_finite = int(np.count_nonzero(bad))
    warning = None
    if non_finite:
        finite = rgb[~bad]
        peak = min(float(finite.max()), HDR_MAX) if finite.size else 0.0
        np.nan_to_num(rgb, copy=False, nan=0.0, posinf=peak, neginf=0.0)
        warning = InputWarning(
            f"{path}: {non_finite} NaN/Inf values replaced (NaN and -Inf by 0, +Inf by {peak:g})",
            path, non_finite, "non_finite")
    del bad
    clamped = int(np.count_nonzero((rgb < 0.0) | (rgb > HDR_MAX)))
    if clamped:
        np.clip(rgb, 0.0, HDR_MAX, out=rgb)
    return StillImage(rgba, non_finite, clamped, warning)
