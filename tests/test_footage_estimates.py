"""The water, caustics and god-ray estimates drive the render (issue 31, items 3-5): in
``fog/caustics/godrays.mode = auto`` the estimate of the slot holding t sets the scene a still, an
export and the live playback render that frame with (render/footage.py); generated footage
(tests/water_footage.py, through H.264) and the Bled lake video."""

from __future__ import annotations

import time

import numpy as np
import pytest

from uwmr import api
from uwmr.analysis.color import linear_to_srgb, srgb_to_linear
from uwmr.estimators.scheduler import Estimates, SourceFrames
from uwmr.render.footage import WATER_ESTIMATES, estimators
from uwmr.render.pipeline import make_renderer
from uwmr.scene import ObjectParams, Scene, scene_from_dict

from . import water_footage as wf
from .particle_footage import write_h264
from .test_effects import plane_model

W, H = 160, 90
CAUSTICS = (0.3, 0.5, 1.0)   # contrast, scale (m), frequency (Hz) of the generated caustics


@pytest.fixture(scope="module")
def footage(tmp_path_factory):
    """Generated footage (512 x 256, 15 fps): the default water; the same with caustics; dry air
    (grey light, nothing fades) with a sun; and the models the tests place."""
    root = tmp_path_factory.mktemp("footage_estimates")
    return {"water": write_h264(root / "water.mp4", wf.frames(n=16), fps=wf.FPS),
            "caustics": write_h264(root / "caustics.mp4", wf.frames(n=32, caustics=CAUSTICS), fps=wf.FPS),
            "dry": write_h264(root / "dry.mp4", wf.frames(n=32, beta=(0.0, 0.0, 0.0), veil=(0.08, 0.08, 0.08),
                                                          albedo=(0.3, 0.3, 0.3)), fps=wf.FPS),
            "plane": str(plane_model(root / "plane.glb", size=1.0)), "root": root}


def _scene(video, mode="auto", objects=(), **sets) -> Scene:
    scene = scene_from_dict({"video": {"path": str(video), "loop": False},
                             "output": {"width": W, "height": H, "quality": "full", "fps": 15.0},
                             "lighting": {"ground_height": -wf.HEIGHT}, "camera_match": {"mode": "off"},
                             "particles": {"enabled": False}, "fog": {"mode": mode},
                             "caustics": {"mode": mode}, "godrays": {"mode": mode}})
    scene.objects = list(objects)
    for key, value in sets.items():
        section, name = key.split("__")
        setattr(getattr(scene, section), name, value)
    return scene


def _still(ctx, scene, t=0.5):
    r = make_renderer(ctx, scene, until=t)     # as a still: the orientation estimated up to its frame
    try:
        with api.open_video(scene) as src:
            img = r.render(src.frame_at(t), t)[..., :3]
        return img, r.last_frame
    finally:
        r.release()


def test_each_estimates_frames_follow_its_refresh():
    """fog/caustics/godrays.refresh: the frames of the estimate of the slot holding t start at the
    slot's start, ``video.start + ⌊(t - start) / refresh⌋ · refresh``, each section its own."""
    est = Estimates(estimators())
    scene = Scene()
    for name, section in zip(WATER_ESTIMATES, ("fog", "caustics", "godrays")):
        req = est.estimators[name].frames_needed(scene)
        step = max(req.spacing, 1 / 30)
        for refresh, t, start in ((4.0, 5.0, 4.0), (1.5, 5.0, 4.5), (10.0, 5.0, 0.0)):
            setattr(getattr(scene, section), "refresh", refresh)
            got = est.times_of(name, scene, t, 30.0)
            assert np.allclose(got, start + step * np.arange(req.count)), (name, refresh)
        assert est.estimators[name].active(scene)
        setattr(getattr(scene, section), "mode", "manual")
        assert not est.estimators[name].active(scene)


def test_auto_fog_fades_a_grey_surface_as_the_footage_floor(ctx, footage):
    """A virtual matte grey surface at 2, 5 and 10 m, fogged in fog.mode = auto, is within 8 levels
    of what the footage's water makes of a floor of the same radiance at that range,
    ``J e^(-β r) + B (1 - e^(-β r))`` with the footage's true β and ``B`` its water's colour in the
    surface's direction (11.25° up: a fog texel's centre, where only water is seen; the image-based
    fog's colour is the video's there); the manual fog (linear, 2-12 m) misses by more."""
    from uwmr.analysis.equirect import downsample_area
    e = np.radians(11.25)
    first = srgb_to_linear(wf.frames(n=1)[0])
    B = downsample_area(first, 16, 8)[3, 8]          # the texel straight ahead, 0-22.5° up
    out = {}
    for r in (2.0, 5.0, 10.0):
        wall = ObjectParams(model=footage["plane"], position=[0.0, r * np.sin(e), -r * np.cos(e)],
                            rotation=[90.0 + 11.25, 0.0, 0.0], scale=0.5 * r)
        kw = dict(objects=[wall], caustics__enabled=False, godrays__enabled=False, lighting__shadows=False)
        imgs = {}
        for mode, fog in (("auto", True), ("manual", True), ("auto", False)):
            img, frame = _still(ctx, _scene(footage["water"], mode, fog__enabled=fog, camera__pitch=11.25, **kw))
            imgs[(mode, fog)] = img[H // 2 - 4:H // 2 + 4, W // 2 - 4:W // 2 + 4].reshape(-1, 3).mean(0)
            if mode == "auto" and fog:
                assert frame.estimates["water"].found and frame.scene.fog.law == "exponential"
        J = srgb_to_linear(imgs[("auto", False)] / 255.0)     # the surface's own light, no fog
        t = np.exp(-r * np.asarray(wf.BETA))
        want = 255.0 * linear_to_srgb((J * t + B * (1 - t)).astype(np.float32))
        out[r] = (imgs[("auto", True)], imgs[("manual", True)], want)
    auto_err = max(np.abs(a - w).max() for a, _, w in out.values())
    manual_err = max(np.abs(m - w).max() for _, m, w in out.values())
    assert auto_err <= 8.0, {r: (a.round(1), w.round(1)) for r, (a, _, w) in out.items()}
    assert manual_err > 8.0 + auto_err


def test_auto_caustics_on_a_matte_floor_have_the_footage_contrast(ctx, footage):
    """caustics.mode = auto: a virtual matte plane at the floor, seen from above over 2 s, shows a
    light field (its light with caustics over its light without, per pixel and frame) whose
    std/mean is within 35 % of the footage floor's (0.3); caustics found, calibrated on the map."""
    floor = ObjectParams(model=footage["plane"], position=[0.0, -wf.HEIGHT, 0.0], scale=3.0)
    kw = dict(objects=[floor], camera__pitch=-90.0, fog__enabled=False, godrays__enabled=False,
              lighting__shadows=False)
    times = np.arange(0.0, 2.0, 0.25)
    lit = {}
    for on in (True, False):
        scene = _scene(footage["caustics"], "auto", caustics__enabled=on, **kw)
        r = make_renderer(ctx, scene)
        try:
            with api.open_video(scene) as src:
                lit[on] = np.stack([srgb_to_linear(r.render(src.frame_at(t), t)[..., :3]) for t in times])
            if on:
                est = r.last_frame.estimates["caustics"]
                assert est.found, est.reason
        finally:
            r.release()
    q = lit[True].mean(-1) / np.maximum(lit[False].mean(-1), 1e-6)
    q = q[:, 10:-10, 20:-20]                       # the plane fills the view's middle
    contrast = float(q.std() / q.mean())
    assert abs(contrast / CAUSTICS[0] - 1) < 0.35, contrast


def test_auto_still_equals_the_frame_of_an_export_that_starts_earlier(ctx, footage):
    """The water, caustics and god-ray estimates of a still at t are those of an export's frame at
    t (in order from frame 0, as an export renders): equal pixels, and not the manual render."""
    plane = ObjectParams(model=footage["plane"], position=[0.0, -wf.HEIGHT, -2.0], scale=2.0)
    # The sun given (the footage's): a detected sun is smoothed over the frames before (a split
    # render's warm-up), which is not what this test is about.
    lon, lat = np.radians(wf.SUN)
    sun = dict(lighting__detect_sun=False, lighting__sun_direction=[float(np.sin(lon) * np.cos(lat)),
                                                                     float(np.sin(lat)), float(-np.cos(lon) * np.cos(lat))])
    sun.update(caustics__resolution=128, caustics__grid=64, water__resolution=64)   # small maps: fast
    scene = _scene(footage["caustics"], objects=[plane], **sun)
    t = 5 / 15.0
    still, frame = _still(ctx, scene, t)
    assert set(frame.estimates) == set(WATER_ESTIMATES)
    r = make_renderer(ctx, scene)
    try:
        with api.open_video(scene) as src:
            frames = [r.render(src.frame_at(k / 15.0), k / 15.0, k)[..., :3] for k in range(6)]
    finally:
        r.release()
    np.testing.assert_array_equal(frames[5], still)
    manual, _ = _still(ctx, _scene(footage["caustics"], "manual", objects=[plane], **sun), t)
    assert np.abs(manual.astype(int) - still).max() > 10


def test_dry_footage_is_not_whited_out_and_its_god_rays_are_off(ctx, footage):
    """Air in underwater mode, every mode auto: no water, caustics or god rays found, the effects
    off (the still equals one with them switched off), the view's mean within 10 levels of the
    naive mode's; the manual effects do draw over it."""
    sets = dict(camera__pitch=30.0, camera__yaw=30.0)
    auto, frame = _still(ctx, _scene(footage["dry"], **sets))
    assert {k: e.found for k, e in frame.estimates.items()} == dict.fromkeys(WATER_ESTIMATES, False)
    off, _ = _still(ctx, _scene(footage["dry"], "manual", fog__enabled=False, caustics__enabled=False,
                                godrays__enabled=False, **sets))
    np.testing.assert_array_equal(auto, off)
    naive, _ = _still(ctx, _scene(footage["dry"], lighting__mode="naive", **sets))
    manual, _ = _still(ctx, _scene(footage["dry"], "manual", **sets))
    assert abs(auto.mean() - naive.mean()) <= 10.0
    assert np.abs(manual.astype(int) - auto).max() > 0


def test_bled_lake_every_mode_auto_finds_no_caustics_or_god_rays(ctx, shared_data):
    """The Bled lake video (filmed above water) in underwater mode with every mode auto: caustics
    and god rays not found (off), the view's mean within 10 levels of the naive mode's."""
    path = shared_data / "panoramas" / "bled_lake_360.webm"
    if not path.is_file():
        pytest.skip(f"{path} not found")

    def scene(mode):
        return scene_from_dict({"video": {"path": str(path)}, "lighting": {"mode": mode},
                                "output": {"width": W, "height": H, "quality": "full"}})
    auto, frame = _still(ctx, scene("underwater"), 1.0)
    assert frame.estimates["caustics"].found is False and frame.estimates["godrays"].found is False
    assert not frame.scene.caustics.enabled and not frame.scene.godrays.enabled
    naive, _ = _still(ctx, scene("naive"), 1.0)
    assert abs(auto.mean() - naive.mean()) <= 10.0, (auto.mean(), naive.mean())


def test_live_estimates_are_made_ahead_on_one_worker_and_are_the_exports(ctx, footage, monkeypatch):
    """Live: one worker makes every active estimate of the shown slot (never the render thread)
    and hands them to the frame (frame.estimates): those a still at that time uses."""
    import threading

    from uwmr.estimators.scheduler import Estimates as Scheduler
    from uwmr.render.playback import Playback
    threads = set()
    get = Scheduler.get
    monkeypatch.setattr(Scheduler, "get", lambda self, *a: (threads.add(threading.get_ident()), get(self, *a))[1])
    scene = _scene(footage["caustics"])
    sync = Estimates(estimators(), SourceFrames(scene))
    renderer = make_renderer(ctx, scene)
    source = api.open_video(scene)
    playback = Playback(renderer, source)
    try:
        playback.frame(0.0, 0)
        playback.estimates_worker.wait()
        for _ in range(2000):
            prepared = playback.frame(0.0, 0)
            if set(prepared.frame.estimates) == set(WATER_ESTIMATES):
                break
            time.sleep(0.005)
        got = prepared.frame.estimates
        assert threads and threading.get_ident() not in threads    # the worker's, never the render thread's
        for name in WATER_ESTIMATES:
            want = sync.get(name, scene, 0.0)
            assert (got[name].found, got[name].values) == (want.found, want.values), name
        assert prepared.frame.scene.fog.law == "exponential" and prepared.frame.scene.caustics.intensity != 1.0
    finally:
        playback.close()
        renderer.release()
        source.close()
        sync.close()


def test_the_calibration_solves_the_matte_floor_contrast_at_every_share():
    """matched_intensity (the frames sorted once, no median per step) gives the intensity whose
    matte-floor light has the footage's contrast by np.median's field_contrast (within 1e-5), at
    shares where the clamp at 0 acts and where it does not; CausticCalibration.intensity is that
    value on the share grid and within 2 % of it between (interpolating share · intensity)."""
    from uwmr.render.footage import SHARE_STEP, CausticCalibration, field_contrast, matched_intensity, sorted_frames
    rng = np.random.default_rng(3)
    maps = rng.gamma(2.0, 0.5, (8, 48, 48)).astype(np.float32)        # mean 1, dark and bright texels
    frames = sorted_frames(maps)

    def floor(i, share):
        return field_contrast((1.0 - share) + share * np.maximum(1.0 + i * (maps - 1.0), 0.0))
    for share, contrast in ((0.9, 0.3), (0.5, 0.3), (0.2, 0.3), (0.3, 0.6)):
        i = matched_intensity(frames, share, contrast)
        assert 0 < i < 10 and abs(floor(i, share) - contrast) < 1e-5, (share, i)
    cal = CausticCalibration(None, {}, 0.3, frames).solve_all()
    assert len(cal.solved) == round(1 / SHARE_STEP) + 1
    for share in (0.2, 0.5, 0.9):
        assert cal.intensity(share) == cal.solved[round(share / SHARE_STEP)]
    for share in (0.13, 0.37, 0.71, 0.99):
        direct = matched_intensity(frames, share, 0.3)
        assert abs(cal.intensity(share) / direct - 1) < 0.02, (share, cal.intensity(share), direct)
    assert cal.intensity(0.0) == 0.0


def _gl_calls(monkeypatch):
    """Wrap the water and caustic passes' draw and read: (thread name, the pass's context) of each call."""
    import threading

    from uwmr.water.caustics import CausticPass
    from uwmr.water.surface import WaterPass
    calls = []
    for cls in (CausticPass, WaterPass):
        for name in ("draw", "read"):
            def wrapped(self, *a, _f=getattr(cls, name), _n=f"{cls.__name__}.{name}", **k):
                calls.append((threading.current_thread().name, self.ctx, _n))
                return _f(self, *a, **k)
            monkeypatch.setattr(cls, name, wrapped)
    return calls


def _play_until(playback, t, want, tries=3000):
    """Display frames at video time ``t`` until ``want(prepared)``: (Prepared, the FrameLight it was
    prepared with) of every frame."""
    seen = []
    for _ in range(tries):
        seen.append((playback.frame(t, 0), playback._combined[-1]))
        if want(seen[-1][0]):
            return seen
        time.sleep(0.005)
    raise AssertionError("the live frame never got what it waited for")


def test_live_caustics_calibration_runs_on_the_worker_and_equals_the_exports(ctx, footage, monkeypatch):
    """Live, the caustic calibration's maps are drawn on the estimates worker in a GL context of its
    own (no calibration draw or read on the render thread, whose context stays current), and the
    frame's caustics.intensity equals exactly what a still's renderer (in order, its own context)
    solves for the same estimate and the same light; not the estimator's uncalibrated intensity."""
    import threading

    from uwmr.render.playback import Playback
    calls = _gl_calls(monkeypatch)
    scene = _scene(footage["caustics"])
    renderer = make_renderer(ctx, scene)
    source = api.open_video(scene)
    playback = Playback(renderer, source)
    try:
        prepared, given = _play_until(playback, 0.0, lambda p: "caustics" in p.frame.estimates)[-1]
        live = prepared.frame
    finally:
        playback.close()
        source.close()
    me = threading.current_thread().name
    calib = {(th, n) for th, c, n in calls if c is not renderer.ctx}       # the calibration's passes
    assert calib == {("uwmr-estimates", n) for n in ("WaterPass.draw", "CausticPass.draw", "CausticPass.read")}
    assert {c for th, c, _ in calls if th == me} <= {renderer.ctx}              # only the frame's own here
    assert not [n for th, _, n in calls if th == me and n.endswith(".read")]   # no read-back here
    assert len(playback.calibration_s) >= 1
    est = live.estimates["caustics"]
    assert est.found and given.estimates.calibrations["caustics"].estimate is est
    # A still's renderer: the same estimate (the scheduler's, in order), the same light.
    still = make_renderer(ctx, scene)
    try:
        ests = still.frame_estimates(0.0)
        assert ests["caustics"].values == est.values
        want = still.estimated_scene(still.effective_scene(), ests, given.lighting).caustics.intensity
    finally:
        still.release()
        renderer.release()
    assert live.scene.caustics.intensity == want
    assert abs(want - est.values["intensity"]) > 1e-3


def test_live_keeps_the_previous_caustics_until_the_new_calibration_arrives(ctx, footage, monkeypatch):
    """A new caustics estimate (caustics.refresh = 0.1 s: the slot at 2/15 s starts at 0.1 s) whose
    calibration is still being made on the worker: the frames keep the previous estimate and its
    calibrated intensity (no pop to the uncalibrated one), then get the new estimate calibrated."""
    import threading

    from uwmr.render import footage as fp
    from uwmr.render.playback import Playback
    gate, entered, block = threading.Event(), threading.Event(), []
    make = fp.caustic_map_stats

    def gated(ctx_):
        stats = make(ctx_)

        def wrapped(overrides, scene):
            if block:
                entered.set()
                gate.wait(60)
            return stats(overrides, scene)
        wrapped.release = stats.release
        return wrapped
    monkeypatch.setattr(fp, "caustic_map_stats", gated)
    scene = _scene(footage["caustics"])
    renderer = make_renderer(ctx, scene)
    source = api.open_video(scene)
    playback = Playback(renderer, source)

    def solved(p, light):   # the intensity the frame's calibration gives for its light
        cal = light.estimates.calibrations["caustics"]
        assert cal.estimate is p.frame.estimates["caustics"]
        return cal.intensity(round(fp.sun_share(p.frame.scene, light.lighting), 3))
    try:
        first = _play_until(playback, 0.0, lambda p: "caustics" in p.frame.estimates)
        e1 = first[-1][0].frame.estimates["caustics"]
        block.append(True)
        renderer.scene.caustics.refresh = 0.1
        during = _play_until(playback, 2 / 15.0, lambda p: entered.is_set())
        during += [(playback.frame(2 / 15.0, 0), playback._combined[-1]) for _ in range(20)]
        gate.set()
        after = _play_until(playback, 2 / 15.0, lambda p: p.frame.estimates["caustics"] is not e1)[-1]
    finally:
        gate.set()
        playback.close()
        renderer.release()
        source.close()
    assert all(p.frame.estimates["caustics"] is e1 for p, _ in during)
    for p, light in during + [after]:
        assert p.frame.scene.caustics.intensity == solved(p, light)
    got = [p.frame.scene.caustics.intensity for p, _ in during]
    assert min(abs(i - e1.values["intensity"]) for i in got) > 1e-3      # calibrated, not the estimator's own
    e2 = after[0].frame.estimates["caustics"]
    assert e2.found and abs(after[0].frame.scene.caustics.intensity - e2.values["intensity"]) > 1e-3


def test_auto_god_rays_over_footage_with_shafts_are_differential(ctx, footage):
    """godrays.mode = auto over footage with its own shafts: found, so composite = auto is
    differential and, with no object in view, the view is the footage's own pixels (within a
    level of the god rays off), where the paper's additive layer brightens it."""
    from uwmr.render.godrays import composite_of
    clip = footage.get("shafts")
    if clip is None:
        clip = footage["shafts"] = write_h264(footage["root"] / "shafts.mp4",
                                              wf.frames(n=24, shafts=1.0, seed=3), fps=wf.FPS)
    kw = dict(fog__enabled=False, caustics__enabled=False, camera__pitch=20.0)
    auto, frame = _still(ctx, _scene(clip, **kw), t=0.5)
    assert frame.estimates["godrays"].found is True, frame.estimates["godrays"].reason
    assert composite_of(frame.scene, frame.estimates["godrays"]) == "differential"
    off, _ = _still(ctx, _scene(clip, **kw, godrays__enabled=False), t=0.5)
    added, _ = _still(ctx, _scene(clip, **kw, godrays__composite="additive"), t=0.5)
    assert np.abs(auto.astype(int) - off).max() <= 1
    d_auto, d_add = np.abs(auto.astype(int) - off), np.abs(added.astype(int) - off)
    assert d_add.max() > 1 and d_add.mean() > 3.0 * d_auto.mean()   # additive brightens the view


def test_the_window_shows_the_footages_estimates(ctx, footage):
    """The toolkit window's renderer reads the estimates' frames from its video as every command's
    does: the frame it shows carries the water estimate (found), which sets its fog."""
    from uwmr.viewer.state import ViewerState
    state = ViewerState(ctx, _scene(footage["water"]))
    try:
        state.playing = False
        for _ in range(400):
            state.render()
            frame = state.renderer.last_frame
            if frame is not None and "water" in (frame.estimates or {}):
                break
            time.sleep(0.02)
        assert frame.estimates["water"].found is True, frame.estimates
        assert frame.scene.fog.law == "exponential"
    finally:
        state.release()
