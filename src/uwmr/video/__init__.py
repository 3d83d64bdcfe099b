"""Video input and output: 360° videos and still images as timed frames, and an atomic MP4 writer."""

from uwmr.video.reader import STILL_EXTENSIONS, VIDEO_EXTENSIONS, FramePrefetcher, VideoSource
from uwmr.video.writer import VideoWriter

__all__ = ["STILL_EXTENSIONS", "VIDEO_EXTENSIONS", "FramePrefetcher", "VideoSource", "VideoWriter"]
