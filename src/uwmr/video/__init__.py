"""Video input and output: 360° videos and still images as timed frames, an atomic MP4 writer, and 360° metadata."""

from uwmr.video.file_kinds import STILL_EXTENSIONS, VIDEO_EXTENSIONS
from uwmr.video.prefetch import DecodeAhead, FramePrefetcher
from uwmr.video.reader import VideoSource
from uwmr.video.spherical import STEREO_MODES, inject_spherical, read_spherical
from uwmr.video.writer import VideoWriter

__all__ = [
    "STEREO_MODES",
    "STILL_EXTENSIONS",
    "VIDEO_EXTENSIONS",
    "DecodeAhead",
    "FramePrefetcher",
    "VideoSource",
    "VideoWriter",
    "inject_spherical",
    "read_spherical",
]
