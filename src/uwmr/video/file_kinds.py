"""What kind of media file a path is, by its name and its first bytes, checked before decoding.

A still's extension says how its pixels are read (sRGB image, linear HDR), so the first bytes are
checked against it and a mismatch is an :class:`~uwmr.errors.InputError` that names what the
content is and the extension to use. JPEG and PNG count as one kind (Pillow reads either by its
content). Videos are taken by their content: any other name (``.ts``, ``.m2ts``, a camera's own
``.insv``/``.lrv`` MP4, no suffix at all) goes to FFmpeg, which probes the container; a file it
cannot open is one line (:func:`unsupported`). Content that is not recognised goes to the decoder,
which says why it cannot read it.
"""

from __future__ import annotations

from pathlib import Path

from uwmr.errors import InputError

__all__ = ["HDR_EXTENSIONS", "STILL_EXTENSIONS", "VIDEO_EXTENSIONS", "check_file", "decoder_reason", "sniff",
           "unsupported"]

STILL_EXTENSIONS = {".jpg", ".jpeg", ".png", ".hdr", ".exr"}
#: Video names we know; any other name is probed by FFmpeg too (containers by content).
VIDEO_EXTENSIONS = {".mp4", ".mov", ".mkv", ".webm", ".m4v", ".avi", ".ts", ".m2ts", ".mts", ".mpg", ".mpeg"}
HDR_EXTENSIONS = {".hdr", ".exr"}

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
            (head.startswith(b"RIFF") and head[8:12] == b"AVI ") or head.startswith(b"\x00\x00\x01\xba") or \
            (len(head) > 188 and head[0] == 0x47 and head[188] == 0x47):  # MPEG-PS, MPEG-TS packets
        return "video"
    return None


def unsupported(path: Path, reason: str) -> InputError:
    """The one line for a file with a name we do not know whose content FFmpeg cannot open either."""
    supported = " ".join(sorted(STILL_EXTENSIONS | VIDEO_EXTENSIONS))
    return InputError(f"{path}: unsupported file type {path.suffix.lower() or '(none)'!r}, expected one of "
                      f"{supported} or another container FFmpeg opens (FFmpeg: {reason})")


def decoder_reason(exc: BaseException) -> str:
    """A short, one-line reason from a decoder exception."""
    text = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
    return " ".join(str(text).split())


def check_file(path: Path) -> tuple[str, bytes]:
    """Check that ``path`` is a non-empty file of a known type, named for its content.

    Returns
    -------
    suffix : str
        The lower-case extension.
    head : bytes
        The file's first 512 bytes.

    Raises
    ------
    uwmr.errors.InputError
        One line starting with the path: missing, a folder, unreadable, of an unsupported type,
        empty, or content of another kind than its name says.
    """
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a video file or still image")
    suffix = path.suffix.lower()
    try:
        with open(path, "rb") as f:
            head = f.read(512)
    except OSError as exc:
        raise InputError(f"{path}: cannot be opened: {decoder_reason(exc)}") from None
    kind = sniff(head)
    if suffix not in STILL_EXTENSIONS | VIDEO_EXTENSIONS and kind not in (None, "video"):
        # A still under another name: its extension says how its pixels are read, so it is renamed.
        supported = " ".join(sorted(STILL_EXTENSIONS | VIDEO_EXTENSIONS))
        raise InputError(f"{path}: unsupported file type {suffix or '(none)'!r}, expected one of "
                         f"{supported}; the content looks like {_KIND_NAMES[kind]}: rename it to "
                         f"{_KIND_SUFFIX[kind]}")
    if not head:
        raise InputError(f"{path}: file is empty (0 bytes)")
    expected = _SUFFIX_KIND.get(suffix, "video")  # any other name: a video if FFmpeg opens it
    if kind is not None and kind != expected:
        raise InputError(f"{path}: the content is {_KIND_NAMES[kind]}, but the name ends in {suffix}, "
                         f"which is for {_KIND_NAMES[expected].split(' ', 1)[1]}s; "
                         f"rename it to {_KIND_SUFFIX[kind]}")
    return suffix, head

