"""Sound on the shown video's clock (issue 23, uwmr.video.sound): over 60 s of a looping video
with sound (a seek at 20 s), the player's audio position and the shown video time agree within
ITU-R BT.1359's 45 ms at every display frame of a 90 Hz display, re-syncing only at the seek and
the loop; the window plays it on its time, catches a seek and stops it. The clock is injected (a
NullOutput paced by it): the test steps it frame by frame as fast as the sound is decoded, so
60 s of video take well under their 60 s; a real-time soak belongs in benchmarks/."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from uwmr.video.sound import NullOutput, SoundPlayer


class StepClock:
    """The injected clock: seconds the test sets (the display's frames), frozen in between."""

    def __init__(self):
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def outputs(store):
    def make(rate, clock):
        out = NullOutput(rate, clock, buffer=1.0)
        store.append(out)
        return out
    return make


def keep_up(player, made, timeout=2.0):
    """Wait (wall time) until the player's output has sound buffered for the clock's time or it is
    restarting: the test's clock runs as fast as the machine decodes, never faster."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if player._segment[1] is not None and made and made[-1].ahead() > 0.05:
            return
        time.sleep(0.0005)


DURATION = 6.0


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    return tone_clip(tmp_path_factory.mktemp("sound") / "tone.mkv")


def tone_clip(path):
    """6 s of a 64x32 video at 10 fps with a 440 Hz tone as 8 kHz stereo PCM, in Matroska."""
    import av
    rate = 8000
    with av.open(str(path), "w") as c:
        v = c.add_stream("libx264", rate=10, options={"preset": "ultrafast"})
        v.width, v.height, v.pix_fmt = 64, 32, "yuv420p"
        a = c.add_stream("pcm_s16le", rate=rate, layout="stereo")
        for k in range(int(DURATION * 10)):
            img = np.full((32, 64, 3), 4 * k, np.uint8)
            f = av.VideoFrame.from_ndarray(img, format="rgb24")
            f.pts = k
            c.mux(v.encode(f))
            n = rate // 10
            tone = (8000 * np.sin(2 * np.pi * 440 * (k * n + np.arange(n)) / rate)).astype(np.int16)
            af = av.AudioFrame.from_ndarray(np.repeat(tone, 2)[None], format="s16", layout="stereo")
            af.sample_rate, af.pts = rate, k * n
            c.mux(a.encode(af))
        c.mux(v.encode(None))
        c.mux(a.encode(None))
    return path


@pytest.mark.parametrize("which", ["tone", "bled"])
def test_sixty_seconds_a_seek_and_the_loop_within_45_ms(clip, which, request):
    from uwmr.video import VideoSource
    if which == "bled":
        request.getfixturevalue("shared_data")
        from .conftest import SHARED_DATA
        clip = SHARED_DATA / "panoramas" / "bled_lake_360.webm"
    with VideoSource(clip, require_equirect=False) as s:
        duration = float(s.duration)
    assert which == "bled" or duration == pytest.approx(DURATION, abs=0.15)
    clock = StepClock()
    made = []
    player = SoundPlayer(clip, 0.0, True, lambda m: pytest.fail(m), outputs(made), duration, clock)
    base, origin = 0.0, 0.0           # the shown video time = origin + (clock - base), wrapped
    assert player.start()
    worst, seeked = 0.0, False
    try:
        for k in range(60 * 90):          # 60 s of a 90 Hz display
            clock.t = k / 90.0
            if not seeked and clock.t >= 20.0:  # the window's slider: back to 3 s
                base, origin, seeked = clock.t, 3.0, True
                player.sync(origin)
                keep_up(player, made)
                continue
            keep_up(player, made)
            d = player.sync((origin + clock.t - base) % duration)  # before this frame's sync
            worst = max(worst, abs(d))
    finally:
        player.stop()
    assert not player.alive
    played = sum(o.played() for o in made)
    loops = int(60.0 // duration) + 1
    assert worst <= 0.045, worst
    assert 1 <= player.resyncs <= 1 + 2 * loops, player.resyncs   # the seek; at most one a loop's end
    assert played == pytest.approx(60.0, abs=0.5), played    # 60 s of sound played


def test_the_window_plays_sound_on_its_time_and_stops_it(ctx, shared_data):
    from uwmr import api
    from uwmr.viewer.state import ViewerState
    before = set(threading.enumerate())
    made = []
    from .conftest import SHARED_DATA
    bled = SHARED_DATA / "panoramas" / "bled_lake_360.webm"
    scene = api.build_scene(None, bled, [], ["camera_match.mode=off", "caustics.grid=32"], size="96x48")
    state = ViewerState(ctx, scene, sound_output=outputs(made))
    clock = StepClock()
    state.sound_clock = clock
    offsets = []
    try:
        base = 0.0
        for k in range(8):
            clock.t = 0.25 * k
            if k == 4:
                state.seek(4.0)
                base = clock.t - 4.0
            state.t = (clock.t - base) % state.duration
            if state.sound is not None:
                keep_up(state.sound, made)
                offsets.append(state.sound.offset(state.t))
            state.render()
        assert state.sound is not None and made
        assert len(offsets) == 7 and max(abs(np.array(offsets[:3] + offsets[4:]))) <= 0.045, offsets
        assert abs(offsets[3]) > 2.0 and state.sound.resyncs >= 1  # the seek, caught by the next sync
        state.playing = False
        state.render()
        assert state.sound is None  # a pause stops it; playing again restarts it on the time
    finally:
        state.release()
    assert set(threading.enumerate()) <= before


class Recording(NullOutput):
    """A NullOutput that keeps the samples written (interleaved stereo int16)."""

    def __init__(self, rate, clock, buffer=1.0):
        super().__init__(rate, clock, buffer)
        self.pcm = []

    def write(self, pcm) -> None:
        self.pcm.append(np.array(pcm, np.int16))
        super().write(pcm)


def ramp_clip(path, seconds=6.0, rate=8000):
    """A 64x32 video at 10 fps whose sound says its own time: sample n (both channels) is n − 24000,
    so the first sample written tells where the sound began, to the sample."""
    import av
    with av.open(str(path), "w") as c:
        v = c.add_stream("libx264", rate=10, options={"preset": "ultrafast"})
        v.width, v.height, v.pix_fmt = 64, 32, "yuv420p"
        a = c.add_stream("pcm_s16le", rate=rate, layout="stereo")
        n = rate // 10
        for k in range(int(seconds * 10)):
            f = av.VideoFrame.from_ndarray(np.zeros((32, 64, 3), np.uint8), format="rgb24")
            f.pts = k
            c.mux(v.encode(f))
            ramp = (k * n + np.arange(n) - 24000).astype(np.int16)
            af = av.AudioFrame.from_ndarray(np.repeat(ramp, 2)[None], format="s16", layout="stereo")
            af.sample_rate, af.pts = rate, k * n
            c.mux(a.encode(af))
        c.mux(v.encode(None))
        c.mux(a.encode(None))
    return path


def _first_sample(out, timeout=5.0) -> int:
    end = time.monotonic() + timeout
    while not out.pcm and time.monotonic() < end:
        time.sleep(0.001)
    assert out.pcm, "nothing written"
    first = out.pcm[0]
    assert first[0] == first[1]   # left and right of one sample: the stereo pairs kept together
    return int(first[0]) + 24000


def test_the_samples_written_begin_at_the_start_and_at_a_seek_to_the_sample(tmp_path):
    """Not only the player's reported position: the first sample it writes after a start at 2.45 s
    and after a seek to 4.23 s (each between two audio packets) is the one of that time (n = t ·
    rate), within one sample. The clock is frozen, so the time asked for is the time now."""
    clip = ramp_clip(tmp_path / "ramp.mkv")
    clock = StepClock()
    clock.t = 10.0
    made = []

    def make(rate, clk):
        out = Recording(rate, clk)
        made.append(out)
        return out
    player = SoundPlayer(clip, 2.45, False, lambda m: pytest.fail(m), make, 6.0, clock)
    assert player.start()
    try:
        assert abs(_first_sample(made[0]) - 2.45 * 8000) <= 1
        assert player.position() == pytest.approx(2.45, abs=1e-3)
        player.sync(4.23)              # the window's slider: far from the sound, so a restart
        made[0].interrupt()            # its write waits for a clock that does not move
        end = time.monotonic() + 5
        while len(made) < 2 and time.monotonic() < end:
            time.sleep(0.001)
        assert len(made) == 2 and player.resyncs == 1
        assert abs(_first_sample(made[1]) - 4.23 * 8000) <= 1
    finally:
        player.stop()
    assert not player.alive
