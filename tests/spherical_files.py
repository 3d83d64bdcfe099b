"""Tiny 360° test files as users bring them: MP4 with Spherical Video V2/V1 boxes (written with the
project's own muxer code, :func:`uwmr.video.spherical.inject_spherical`), MPEG-TS without metadata,
Matroska with a StereoMode; and the panoramas they carry (smooth, so a resampled lookup of them is
within a few levels)."""

from __future__ import annotations

import av
import numpy as np

from uwmr.video.spherical import inject_spherical


def smooth_panorama(w: int, h: int, seed: int = 0) -> np.ndarray:
    """(h, w, 4) uint8: low-frequency colour waves over the sphere (continuous across the seam) with a
    bright horizon band, so up and down, left and right differ everywhere. Made at a quarter of a
    large size and enlarged (bicubic): as smooth, and cheap for 2048-px test files."""
    if w > 512:
        from PIL import Image
        small = smooth_panorama(w // 4, max(h // 4, 2), seed)
        return np.asarray(Image.fromarray(small).resize((w, h), Image.BICUBIC))
    rng = np.random.default_rng(seed)
    v, u = (np.mgrid[0:h, 0:w] + 0.5) / np.array([h, w])[:, None, None]
    lon, lat = 2 * np.pi * (u - 0.5), np.pi * (0.5 - v)
    d = np.stack([np.sin(lon) * np.cos(lat), np.sin(lat), -np.cos(lon) * np.cos(lat)], -1)
    out = np.empty((h, w, 4), np.float64)
    for c in range(3):
        k = rng.normal(size=3) * 1.2
        out[..., c] = 0.5 + 0.25 * np.sin(d @ k + rng.uniform(0, 6)) + 0.2 * d[..., 1] * (c - 1)
    out[..., :3] += 0.15 * np.exp(-(lat / 0.3) ** 2)[..., None]
    out[..., 3] = 1.0
    return np.clip(out * 255 + 0.5, 0, 255).astype(np.uint8)


def write_video(path, frames, fps: int = 10, fmt: str | None = None, metadata: dict | None = None):
    """Encode RGBA/RGB frames (a list of (h, w, >=3) uint8) with H.264 at a near-lossless quality."""
    with av.open(str(path), "w", format=fmt) as out:
        stream = out.add_stream("libx264", rate=fps)
        h, w = frames[0].shape[:2]
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        stream.options = {"crf": "4", "preset": "ultrafast"}
        for k, v in (metadata or {}).items():
            stream.metadata[k] = v
        for f in frames:
            for p in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(f[..., :3]), format="rgb24")):
                out.mux(p)
        for p in stream.encode():
            out.mux(p)
    return path


def spherical_mp4(path, frame, stereo="top-bottom", frames: int = 2, **kwargs):
    """An MP4 of ``frames`` copies of ``frame`` with V1 + V2 boxes saying ``stereo`` (``pose``,
    ``cubemap`` as :func:`inject_spherical`)."""
    write_video(path, [frame] * frames)
    return inject_spherical(path, stereo=stereo, **kwargs)


def decoded_first_frame(path) -> np.ndarray:
    """The file's first frame as FFmpeg decodes it (RGBA uint8): the ground truth the render is
    compared against (H.264's chroma subsampling changes the pixels)."""
    with av.open(str(path)) as c:
        return next(c.decode(video=0)).to_ndarray(format="rgba")
