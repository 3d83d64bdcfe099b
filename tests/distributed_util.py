"""Helpers of the chunked-render tests: a small 360° video with a moving sun and sound, frame
comparison, and the processes of uwmr's local Ray runtimes."""

from __future__ import annotations

import os

import numpy as np


def sun_video(path, w=192, h=96, frames=16, fps=10, audio=True, sound="tone"):
    """A 2:1 equirect H.264 video: blue water, a bright sun that moves along the top half (so the
    smoothed sun of a frame depends on the frames before it), and a 440 Hz tone (``sound="chirp"``:
    a sweep from 200 Hz up by 1 kHz a second, so every stretch of the audio differs from the
    others)."""
    import av
    ys, xs = np.mgrid[0:h, 0:w]
    with av.open(str(path), "w") as c:
        v = c.add_stream("libx264", rate=fps, options={"crf": "12"})
        v.width, v.height, v.pix_fmt = w, h, "yuv420p"
        a = None
        if audio:
            a = c.add_stream("aac", rate=48000)
            a.layout = "mono"
        for i in range(frames):
            img = np.zeros((h, w, 3), np.float32)
            img[...] = (20, 70, 110)
            img[: h // 2] += np.linspace(60, 0, h // 2)[:, None, None]
            cx, cy = w * (0.3 + 0.4 * i / frames), h * (0.18 + 0.1 * np.sin(i / 3.0))
            img[(xs - cx) ** 2 + (ys - cy) ** 2 < (h / 14) ** 2] = 255
            frame = av.VideoFrame.from_ndarray(np.clip(img, 0, 255).astype(np.uint8), format="rgb24")
            for pkt in v.encode(frame):
                c.mux(pkt)
        if a is not None:
            n = int(frames / fps * 48000)
            t = np.arange(n) / 48000
            phase = 440 * t if sound == "tone" else 200 * t + 500 * t * t
            tone = (0.2 * np.sin(2 * np.pi * phase)).astype(np.float32)
            for k in range(0, n, 1024):
                af = av.AudioFrame.from_ndarray(tone[None, k:k + 1024], format="flt", layout="mono")
                af.sample_rate = 48000
                af.pts = k
                for pkt in a.encode(af):
                    c.mux(pkt)
        for s in (v, a):
            if s is not None:
                for pkt in s.encode():
                    c.mux(pkt)
    return path


def decoded(path) -> list:
    """Every video frame of an MP4 as an (h, w, 3) int array."""
    import av
    with av.open(str(path)) as c:
        return [f.to_ndarray(format="rgb24").astype(np.int16) for f in c.decode(video=0)]


def max_difference(a, b) -> int:
    """Largest difference of two videos' frames; the counts must match."""
    fa, fb = decoded(a), decoded(b)
    assert len(fa) == len(fb), f"{a}: {len(fa)} frames, {b}: {len(fb)}"
    return max(int(np.abs(x - y).max()) for x, y in zip(fa, fb))


def frame_times(path) -> list:
    """The presentation time (s) of every decoded video frame, and the stream's start time (s)."""
    import av
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        times = [float(f.pts * f.time_base) for f in c.decode(video=0)]
        return times, float((s.start_time or 0) * s.time_base)


def audio_samples(path) -> np.ndarray:
    """The decoded audio of an MP4's first audio stream as one float array (channels, samples)."""
    import av
    with av.open(str(path)) as c:
        return np.concatenate([f.to_ndarray() for f in c.decode(audio=0)], axis=1)


def audio_seconds(path):
    import av
    with av.open(str(path)) as c:
        if not c.streams.audio:
            return None
        return sum(f.samples for f in c.decode(audio=0)) / c.streams.audio[0].rate


def runtime_processes(mark: str | None = None) -> list:
    """Pids of processes started by a uwmr local Ray runtime (``UWMR_RAY_RUNTIME`` in their
    environment; ``mark``: that runtime only)."""
    from uwmr.distributed.runtime import RUNTIME_MARK
    key = f"{RUNTIME_MARK}=".encode()
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            with open(f"/proc/{pid}/environ", "rb") as f:
                env = f.read().split(b"\0")
        except OSError:
            continue
        for item in env:
            if item.startswith(key) and (mark is None or item == key + mark.encode()):
                found.append(int(pid))
    return found
