"""The video's sound in the headset and the window, on the shown video's clock (issue 23).

One :class:`SoundPlayer` per session decodes the video's audio on a thread of its own and writes it
to an output: the system's through FFmpeg (ALSA, OSS: what PyAV bundles, on Linux), else PortAudio
through ``sounddevice`` (the optional extra ``uwmr[sound]``: Windows, macOS, where FFmpeg has no
output device), or :class:`NullOutput` (a paced output on an injected clock: the tests, and a run
with no sound card). The loop calls :meth:`SoundPlayer.sync` with the shown video time at every
display frame: when the audio position (what the output has played) is more than
:data:`RESYNC_S` from it (a seek, the loop wrapping the clock, a dropped stretch of audio), the
player restarts there, so picture and sound stay within ITU-R BT.1359's 45 ms. Where there is no
output the caller is told once, in one line, and the session runs silent.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

#: Re-sync the sound when it is this far (s) from the shown video time (BT.1359: 45 ms detectable).
RESYNC_S = 0.030
#: Samples of the first write after a (re)start (at 48 kHz, 10 ms): the segment's clock begins there.
CHUNK = 480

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


class FFmpegOutput:
    """The system's output through an FFmpeg device; it plays in real time from its first sample,
    so what it has played is the wall time since then (``clock``)."""

    def __init__(self, rate: int, clock=time.monotonic):
        self.rate, self.clock = rate, clock
        self._out, self._stream = open_output(rate)
        self._t0 = None

    def write(self, pcm) -> None:
        import av
        if self._t0 is None:
            self._t0 = self.clock()
        frame = av.AudioFrame.from_ndarray(pcm.reshape(1, -1), format="s16", layout="stereo")
        frame.sample_rate = self.rate
        for packet in self._stream.encode(frame):
            self._out.mux(packet)   # the device blocks: real-time pacing

    def played(self) -> float:
        return 0.0 if self._t0 is None else self.clock() - self._t0

    def close(self) -> None:
        try:
            self._out.close()
        except Exception:
            pass


class SoundDeviceOutput:
    """PortAudio through ``sounddevice`` (``pip install 'uwmr[sound]'``) where FFmpeg has no output
    device; what it has played is the stream's own clock."""

    def __init__(self, rate: int, clock=time.monotonic):
        import sounddevice
        self.rate = rate
        self._stream = sounddevice.OutputStream(samplerate=rate, channels=2, dtype="int16")
        self._stream.start()
        self._t0 = self._stream.time
        self._latency = float(self._stream.latency or 0.0)

    def write(self, pcm) -> None:
        self._stream.write(pcm.reshape(-1, 2))

    def played(self) -> float:
        return max(0.0, self._stream.time - self._t0 - self._latency)

    def close(self) -> None:
        try:
            self._stream.stop()
            self._stream.close()
        except Exception:
            pass


class NullOutput:
    """An output that plays nothing at the pace of ``clock`` (seconds; tests inject a faster one),
    buffering up to ``buffer`` seconds ahead: what it has played is the clock's time since it was
    opened, as far as samples were written."""

    def __init__(self, rate: int, clock=time.monotonic, buffer: float = 0.1):
        self.rate, self.clock, self.buffer = rate, clock, buffer
        self._t0 = None
        self.written = 0

    def write(self, pcm) -> None:
        if self._t0 is None:
            self._t0 = self.clock()   # it plays from its first sample, as a device does
        self.written += len(pcm) // 2
        while self.written / self.rate - (self.clock() - self._t0) > self.buffer and not self.interrupted:
            time.sleep(0.001)

    interrupted = False

    def interrupt(self) -> None:
        """Stop waiting in :meth:`write` (the player is stopping; its clock may not move)."""
        self.interrupted = True

    def ahead(self) -> float:
        """Seconds written beyond what it has played (negative: it ran dry)."""
        return self.written / self.rate - (0.0 if self._t0 is None else self.clock() - self._t0)

    def played(self) -> float:
        if self._t0 is None:
            return 0.0
        if self._closed is not None:
            return self._closed
        return min(self.written / self.rate, self.clock() - self._t0)

    _closed = None

    def close(self) -> None:
        self._closed = self.played()   # what it played before it was closed


def open_any_output(rate: int, clock=time.monotonic):  # noqa: D401
    """FFmpeg's device, else sounddevice's; raises ``OSError`` naming why none opened."""
    try:
        return FFmpegOutput(rate, clock)
    except OSError as ffmpeg_error:
        try:
            return SoundDeviceOutput(rate, clock)
        except ImportError:
            raise OSError(f"{ffmpeg_error}; sounddevice: not installed (pip install 'uwmr[sound]')") from None
        except Exception as exc:
            raise OSError(f"{ffmpeg_error}; sounddevice: {str(exc).splitlines()[0][:80]}") from None


class SoundPlayer:
    """Plays ``path``'s audio from video time ``start`` on a thread, kept on the shown video time
    by :meth:`sync`; :meth:`stop` ends it.

    ``warn(message)`` is called once when the video has sound but no output can play it.
    ``output(rate, clock)`` makes the output (default :func:`open_any_output`); ``duration``: the
    video's length (a looping video's time wraps there); ``clock``: seconds (tests run it fast)."""

    def __init__(self, path, start: float, loop: bool, warn, output=None, duration: float = 0.0,
                 clock=time.monotonic):
        self.path, self.start_time, self.loop, self.warn = str(path), float(start), loop, warn
        self.duration, self.clock = float(duration), clock
        self.make_output = output or open_any_output
        self.resyncs = 0
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread = None
        # (video time at the output's start, the output or None while restarting, clock then)
        self._segment = (self.start_time, None, clock())

    def start(self) -> bool:
        """Open the output and start playing; False (after the warning) when there is none. The
        start time is the video time now, at this call."""
        import av
        called = self.clock()
        with av.open(self.path) as c:
            rate = c.streams.audio[0].codec_context.sample_rate or 48000
        self._rate = rate
        try:
            out = self.make_output(rate, self.clock)
        except OSError as exc:
            self.warn(f"no sound output ({exc}); the video's sound is not played")
            return False
        # The position runs on from the start time until the output's first sample (then its own).
        self._segment = (self.start_time, None, called)
        self._first = out
        self._thread = threading.Thread(target=self._run, name="uwmr-sound", daemon=True)
        self._thread.start()
        return True

    # -- the clock ---------------------------------------------------------------------------
    def _wrap(self, t: float) -> float:
        if self.loop and self.duration > 0:
            return t % self.duration
        return t

    def position(self) -> float:
        """The video time of the sound the output plays now (while restarting, the time asked for
        running on)."""
        with self._lock:
            start, out, since = self._segment
        return self._wrap(start + (out.played() if out is not None else self.clock() - since))

    def offset(self, t: float) -> float:
        """The sound's position minus the shown video time ``t`` (s; across a loop, the short way)."""
        d = self.position() - t
        if self.loop and self.duration > 0:
            d = (d + self.duration / 2) % self.duration - self.duration / 2
        return d

    def sync(self, t: float) -> float:
        """Called each display frame with the shown video time ``t``: restarts the sound at ``t``
        when it is more than :data:`RESYNC_S` away (a seek, the loop); returns the offset (s)."""
        if self._thread is None:
            return 0.0
        d = self.offset(t)
        if abs(d) > RESYNC_S:
            with self._lock:
                self._segment = (float(t), None, self.clock())
            self.resyncs += 1
        return d

    # -- the thread --------------------------------------------------------------------------
    def _now(self) -> float:
        """The video time now while restarting (the time sync asked for, running on)."""
        with self._lock:
            t, _, since = self._segment
        return self._wrap(t + self.clock() - since)

    def _run(self) -> None:
        import av
        import numpy as np
        start = self.start_time
        out, fresh = self._first, True   # fresh: not written to yet (the segment begins at its first sample)
        try:
            while not self._stop.is_set():
                restarted = False
                resampler = av.AudioResampler(format="s16", layout="stereo", rate=self._rate)
                with av.open(self.path) as c:
                    a = c.streams.audio[0]
                    if start > 0:
                        c.seek(int(start / a.time_base), stream=a)
                    skip = start
                    for frame in c.decode(a):
                        if self._stop.is_set():
                            return
                        if not fresh and self._segment[1] is None:   # sync asked for a restart
                            restarted = True
                            break
                        if frame.time is not None and frame.time + frame.samples / frame.sample_rate <= \
                                max(skip, self._now() if fresh else skip):
                            continue
                        for o in resampler.resample(frame):
                            pcm = o.to_ndarray().reshape(-1)
                            if fresh:  # begin where the video is now, to the sample
                                if out is None:
                                    out = self.make_output(self._rate, self.clock)
                                skip = max(skip, self._now())
                            if frame.time is not None and frame.time < skip:  # cut to the start
                                drop = int(round((skip - frame.time) * self._rate)) * 2
                                pcm = pcm[min(drop, len(pcm)):]
                            if not len(pcm):
                                continue
                            if fresh:
                                with self._lock:
                                    self._segment = (max(skip, frame.time or 0.0), out, self.clock())
                                    out.write(np.ascontiguousarray(pcm[:2 * CHUNK]))
                                fresh, pcm = False, pcm[2 * CHUNK:]
                            out.write(np.ascontiguousarray(pcm))
                        if not fresh:
                            skip = -1.0
                if restarted:
                    out.close()
                    out, fresh = None, True
                    start = self._now()
                    continue
                if not self.loop:
                    return
                start = 0.0  # the output's clock runs on: its position wraps at the duration
        except (av.FFmpegError, OSError):
            return  # the device went away: the session goes on silent
        finally:
            if out is not None:
                try:
                    out.close()
                except Exception:
                    pass

    def stop(self) -> None:
        self._stop.set()
        for out in (self._segment[1], getattr(self, "_first", None)):
            if hasattr(out, "interrupt"):
                out.interrupt()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    @property
    def alive(self) -> bool:
        return self._thread is not None and self._thread.is_alive()
