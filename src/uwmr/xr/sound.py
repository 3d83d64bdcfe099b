"""The video's sound during a headset session, through the system's output (ALSA, by the FFmpeg
that PyAV bundles: no other audio library).

It starts at the video time of the first frame shown and then runs on the wall clock, which is
the clock the runtime's display times follow, so picture and sound stay together; a dropped
display frame skips the picture, never the sound. Where there is no output (no sound card, another
platform) the caller is told once, in one line, and the session runs silent.
"""

from __future__ import annotations

import contextlib
import os
import threading

#: FFmpeg's output devices, tried in order (Linux).
OUTPUTS = (("alsa", "default"), ("oss", "/dev/dsp"))


def has_audio(path) -> bool:
    """Whether the file at ``path`` has an audio stream (a still image has none)."""
    import av
    try:
        with av.open(str(path)) as c:
            return bool(c.streams.audio)
    except (av.FFmpegError, OSError, ValueError):
        return False


@contextlib.contextmanager
def _quiet_stderr():
    """alsa-lib prints its own errors on file descriptor 2; the caller says it in one line."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def open_output(rate: int, layout: str = "stereo"):
    """An FFmpeg audio output device with one PCM stream; ``(container, stream)``, or raises
    ``OSError`` naming why none opened."""
    import av
    reasons = []
    for fmt, device in OUTPUTS:
        if fmt not in av.formats_available:
            reasons.append(f"{fmt}: not in this FFmpeg")
            continue
        try:
            with _quiet_stderr():
                return _open_device(av, fmt, device, rate, layout)
        except (av.FFmpegError, OSError, ValueError) as exc:
            reasons.append(f"{fmt} {device}: {str(exc).splitlines()[0][:80]}")
    raise OSError("; ".join(reasons) or "no audio output device in this FFmpeg")


def _open_device(av, fmt, device, rate, layout):
    """The device with one PCM stream, its header written; ``(container, stream)``."""
    import numpy as np
    out = av.open(device, "w", format=fmt)
    try:
        stream = out.add_stream("pcm_s16le", rate=rate, layout=layout)
        # The device opens when the first packet is written: 10 ms of silence, so that a missing
        # one fails here rather than in the player's thread.
        silence = av.AudioFrame.from_ndarray(np.zeros((1, 2 * (rate // 100)), np.int16),
                                             format="s16", layout=layout)
        silence.sample_rate = rate
        for packet in stream.encode(silence):
            out.mux(packet)
        return out, stream
    except BaseException:
        try:
            out.close()
        except Exception:
            pass
        raise


class SoundPlayer:
    """Plays ``path``'s audio from ``start`` s in a thread; :meth:`stop` ends it.

    ``warn(message)`` is called once when the video has sound but no output can play it."""

    def __init__(self, path, start: float, loop: bool, warn):
        self.path, self.start_time, self.loop, self.warn = str(path), float(start), loop, warn
        self._stop = threading.Event()
        self._thread = None

    def start(self) -> bool:
        """Open the output and start playing; False (after the warning) when there is none."""
        import av
        with av.open(self.path) as c:
            rate = c.streams.audio[0].codec_context.sample_rate or 48000
        try:
            self._out, self._stream = open_output(rate)
        except OSError as exc:
            self.warn(f"no sound output ({exc}); the video's sound is not played")
            return False
        self._rate = rate
        self._thread = threading.Thread(target=self._run, name="uwmr-sound", daemon=True)
        self._thread.start()
        return True

    def _run(self) -> None:
        import av
        resampler = av.AudioResampler(format="s16", layout="stereo", rate=self._rate)
        start = self.start_time
        try:
            while not self._stop.is_set():
                with av.open(self.path) as c:
                    a = c.streams.audio[0]
                    if start > 0:
                        c.seek(int(start / a.time_base), stream=a)
                    for frame in c.decode(a):
                        if self._stop.is_set():
                            return
                        if frame.time is not None and frame.time < start:
                            continue
                        for out in resampler.resample(frame):
                            for packet in self._stream.encode(out):
                                self._out.mux(packet)   # the device blocks: real-time pacing
                if not self.loop:
                    return
                start = 0.0
        except (av.FFmpegError, OSError):
            return  # the device went away: the session goes on silent
        finally:
            try:
                self._out.close()
            except Exception:
                pass

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
