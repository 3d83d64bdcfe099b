"""360° output: equirect stills keep the source's pixels, stereo eyes differ only by the objects'
disparity, side-by-side and top-bottom perspective stereo, and exports with 360° metadata and the source's audio."""

import numpy as np
import pytest
from PIL import Image

from uwmr import api
from uwmr.analysis.equirect import direction_to_uv, equirect_directions
from uwmr.scene import ObjectParams, apply_override, scene_from_dict

from .test_render import sphere_model

W, H = 512, 256


def env(path, w=W, h=H):
    """A smooth, colourful equirect (every direction a different colour, no over-exposure)."""
    d = equirect_directions(w, h)
    rgb = np.stack([120 + 90 * d[..., 0], 120 + 90 * d[..., 1], 120 + 70 * np.sin(3 * d[..., 2])], -1)
    Image.fromarray(rgb.astype(np.uint8)).save(path)
    return path


def direction(az, el):
    a, e = np.radians(az), np.radians(el)
    return np.array([np.sin(a) * np.cos(e), np.sin(e), -np.cos(a) * np.cos(e)])


def scene_with(tmp_path, objects, size, **camera):
    scene = scene_from_dict({"video": {"path": str(env(tmp_path / "env.png"))},
                             "lighting": {"mode": "mr360", "shadows": False, "itm": False},
                             "output": {"width": size[0], "height": size[1]},
                             "camera": {"projection": "equirect", **camera}}, base_dir=tmp_path)
    scene.objects = objects
    return scene


def balls(tmp_path, placements, radius=0.25):
    model = str(sphere_model(tmp_path / "ball.glb", radius=radius, color=(250, 250, 250, 255)))
    return [ObjectParams(model=model, position=(direction(az, el) * dist).tolist())
            for az, el, dist in placements]


def angular_mask(w, h, placements, radius, slack_deg=3.0):
    """Equirect pixels within the angular radius of any ball (plus slack)."""
    d = equirect_directions(w, h)
    mask = np.zeros((h, w), bool)
    for az, el, dist in placements:
        ang = np.degrees(np.arcsin(min(1.0, radius / dist))) + slack_deg
        mask |= np.degrees(np.arccos(np.clip(d @ direction(az, el), -1, 1))) < ang
    return mask


PLACES = [(60.0, 0.0, 2.0), (180.0, -10.0, 2.5), (-30.0, 65.0, 2.0)]  # right, behind (the seam), up


def test_equirect_still_keeps_the_source_pixels_and_places_the_objects(ctx, tmp_path):
    scene = scene_with(tmp_path, balls(tmp_path, PLACES), (W, H))
    img = api.render_still(scene, tmp_path / "eq.png", ctx=ctx)[..., :3].astype(int)
    src = np.asarray(Image.open(tmp_path / "env.png").convert("RGB")).astype(int)
    near = angular_mask(W, H, PLACES, 0.25)
    assert np.abs(img - src)[~near].max() <= 2
    # Each ball is drawn in its own direction: the pixel there is the lit ball, not the water.
    for az, el, dist in PLACES:
        u, v = direction_to_uv(direction(az, el))
        x, y = int(u * W) % W, int(v * H)
        assert np.abs(img[y, x] - src[y, x]).max() > 20, (az, el)
    assert (np.abs(img - src).max(-1) > 20)[near].mean() > 0.3


def test_equirect_needs_a_2_to_1_frame(tmp_path):
    from uwmr.errors import ParameterError
    scene = scene_with(tmp_path, [], (W, H))
    with pytest.raises(ParameterError, match="2:1"):
        apply_override(scene, "output.height=200")
    scene = api.build_scene(overrides=["camera.projection=equirect"])
    assert (scene.output.width, scene.output.height) == (2048, 1024)  # the demo source's size
    scene = api.build_scene(overrides=["camera.projection=equirect", "camera.stereo=top-bottom"])
    assert (scene.output.width, scene.output.height) == (2048, 2048)


def eye_disparity(left, right, mask):
    """Horizontal shift (px) of the object between the eyes: centroid of the pixels that differ
    from the background, per eye."""
    def centroid(img):
        ys, xs = np.nonzero(mask & (img > 20))
        return xs.mean()
    return centroid(left) - centroid(right)


def test_stereo_eyes_differ_only_at_objects_by_a_disparity_that_shrinks_with_distance(ctx, tmp_path):
    places = [(-40.0, 0.0, 1.2), (40.0, 0.0, 5.0)]
    scene = scene_with(tmp_path, balls(tmp_path, places, radius=0.2), (W, W), stereo="top-bottom")
    img = api.render_still(scene, tmp_path / "tb.png", ctx=ctx)[..., :3].astype(int)
    top, bottom = img[: W // 2], img[W // 2:]  # left eye on top
    src = np.asarray(Image.open(tmp_path / "env.png").convert("RGB")).astype(int)
    near = angular_mask(W, W // 2, places, 0.2, slack_deg=6.0)
    assert np.abs(top - bottom)[~near].max() <= 2
    assert np.abs(top - src)[~near].max() <= 2
    dl, dr = (np.abs(e - src).max(-1) for e in (top, bottom))
    masks = [angular_mask(W, W // 2, [p], 0.2, slack_deg=6.0) for p in places]
    close, far = (eye_disparity(dl, dr, m) for m in masks)
    # The left eye sees a near object further right: positive disparity, larger when nearer.
    assert close > far > 0
    assert close > 3


def test_stereo_source_gives_each_eye_its_own_half(ctx, tmp_path):
    packed = np.zeros((256, 256, 3), np.uint8)
    packed[:128] = (200, 60, 60)   # left eye (top): red
    packed[128:] = (60, 60, 200)   # right eye (bottom): blue
    Image.fromarray(packed).save(tmp_path / "tb_source.png")
    scene = scene_from_dict({"video": {"path": "tb_source.png", "layout": "top-bottom"},
                             "lighting": {"mode": "mr360", "itm": False},
                             "output": {"width": 256, "height": 256},
                             "camera": {"projection": "equirect", "stereo": "top-bottom"}}, base_dir=tmp_path)
    img = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
    assert np.abs(img[:128] - (200, 60, 60)).max() <= 2
    assert np.abs(img[128:] - (60, 60, 200)).max() <= 2


def test_side_by_side_perspective_stereo(ctx, tmp_path):
    model = str(sphere_model(tmp_path / "ball.glb", radius=0.2, color=(250, 250, 250, 255)))
    scene = scene_from_dict({"video": {"path": str(env(tmp_path / "env.png"))},
                             "lighting": {"mode": "mr360", "shadows": False, "itm": False},
                             "output": {"width": 640, "height": 180},
                             "camera": {"stereo": "left-right"}}, base_dir=tmp_path)
    scene.objects = [ObjectParams(model=model, position=[0.0, 0.0, -1.0])]
    img = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
    scene.objects = []
    bg = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
    left, right = img[:, :320], img[:, 320:]
    assert np.abs(bg[:, :320] - bg[:, 320:]).max() <= 1  # the video is the same for both eyes
    diff = np.abs(left - right).max(-1)
    ys, xs = np.nonzero(diff > 2)
    assert len(xs) and abs(xs.mean() - 160) < 40  # they differ only around the ball
    cl = np.nonzero(np.abs(left - bg[:, :320]).max(-1) > 20)[1].mean()
    cr = np.nonzero(np.abs(right - bg[:, 320:]).max(-1) > 20)[1].mean()
    assert cl - cr > 2  # the left eye sees it further right


def test_top_bottom_perspective_stereo(ctx, tmp_path):
    model = str(sphere_model(tmp_path / "ball.glb", radius=0.2, color=(250, 250, 250, 255)))
    scene = scene_from_dict({"video": {"path": str(env(tmp_path / "env.png"))},
                             "lighting": {"mode": "mr360", "shadows": False, "itm": False},
                             "output": {"width": 320, "height": 360},
                             "camera": {"stereo": "top-bottom"}}, base_dir=tmp_path)
    scene.objects = [ObjectParams(model=model, position=[0.0, 0.0, -1.0])]
    img = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
    # Each eye is the whole 320x180 view: the same as a mono render of that size, but for the ball.
    mono = scene.copy()
    mono.camera.stereo, mono.output.height = "mono", 180
    one = api.render_still(mono, None, ctx=ctx)[..., :3].astype(int)
    top, bottom = img[:180], img[180:]
    for eye in (top, bottom):
        assert (np.abs(eye - one).max(-1) > 20).mean() < 0.02  # not squeezed, not side by side
    diff = np.abs(top - bottom).max(-1)
    ys, xs = np.nonzero(diff > 2)
    assert len(xs) and abs(xs.mean() - 160) < 40 and abs(ys.mean() - 90) < 40  # only around the ball
    scene.objects = []
    bg = api.render_still(scene, None, ctx=ctx)[..., :3].astype(int)
    cl = np.nonzero(np.abs(top - bg[:180]).max(-1) > 20)[1].mean()
    cr = np.nonzero(np.abs(bottom - bg[180:]).max(-1) > 20)[1].mean()
    assert cl - cr > 2  # the left eye (on top) sees it further right


def video_with_sound(path, w=128, h=64, seconds=1.5, fps=10):
    import av
    with av.open(str(path), "w") as c:
        v = c.add_stream("libx264", rate=fps)
        v.width, v.height, v.pix_fmt = w, h, "yuv420p"
        a = c.add_stream("aac", rate=48000)
        a.layout = "mono"
        for i in range(int(seconds * fps)):
            img = np.full((h, w, 3), 40 + 8 * i, np.uint8)
            for pkt in v.encode(av.VideoFrame.from_ndarray(img, format="rgb24")):
                c.mux(pkt)
        n = int(seconds * 48000)
        tone = (0.2 * np.sin(2 * np.pi * 440 * np.arange(n) / 48000)).astype(np.float32)
        for k in range(0, n, 1024):
            frame = av.AudioFrame.from_ndarray(tone[None, k:k + 1024], format="flt", layout="mono")
            frame.sample_rate = 48000
            frame.pts = k
            for pkt in a.encode(frame):
                c.mux(pkt)
        for s in (v, a):
            for pkt in s.encode():
                c.mux(pkt)
    return path


def audio_seconds(path):
    import av
    with av.open(str(path)) as c:
        if not c.streams.audio:
            return None
        total = 0
        for frame in c.decode(audio=0):
            total += frame.samples
        return total / c.streams.audio[0].rate


@pytest.mark.parametrize("start", [0.0, 0.5])
def test_export_carries_the_source_audio_in_sync(ctx, tmp_path, start):
    src = video_with_sound(tmp_path / "sound.mp4")
    scene = api.build_scene(video=str(src), size="160x90", fps=10,
                            overrides=[f"video.start={start}", "output.quality=fast"])
    out = api.render_video(scene, tmp_path / "out.mp4", duration=0.8, ctx=ctx)
    assert abs(audio_seconds(out) - 0.8) <= 0.1  # one frame at 10 fps
    # Beyond the source's end the audio stops with it.
    out2 = api.render_video(scene, tmp_path / "long.mp4", duration=1.5 - start, ctx=ctx)
    assert abs(audio_seconds(out2) - (1.5 - start)) <= 0.1


@pytest.mark.parametrize("stereo", ["mono", "top-bottom"])
def test_equirect_export_is_tagged_360(ctx, tmp_path, stereo):
    import json
    import shutil
    import subprocess

    from uwmr.video.spherical import read_spherical
    size = "256x128" if stereo == "mono" else "256x256"
    scene = api.build_scene(size=size, overrides=["camera.projection=equirect", f'camera.stereo="{stereo}"'])
    out = api.render_video(scene, tmp_path / "360.mp4", frames=3, ctx=ctx)
    meta = read_spherical(out)
    assert meta["v1"]["ProjectionType"] == "equirectangular" and meta["v1"]["Spherical"] == "true"
    assert meta["v1"]["StereoMode"] == stereo
    assert meta["v2"]["projection"] == "equirectangular" and meta["v2"]["stereo_mode"] == stereo
    if shutil.which("ffprobe") is None:
        pytest.skip("ffprobe is not installed (Debian package ffmpeg); the boxes were read back above")
    probe = json.loads(subprocess.run(["ffprobe", "-v", "error", "-show_streams", "-of", "json", str(out)],
                                      capture_output=True, text=True, check=True).stdout)
    side = {d["side_data_type"]: d for d in probe["streams"][0].get("side_data_list", [])}
    assert side["Spherical Mapping"]["projection"] == "equirectangular"
    assert side["Stereo 3D"]["type"] == {"mono": "2D", "top-bottom": "top and bottom"}[stereo]


def test_perspective_export_is_not_tagged(ctx, tmp_path):
    from uwmr.video.spherical import read_spherical
    out = api.render_video(api.build_scene(size="160x90"), tmp_path / "flat.mp4", frames=2, ctx=ctx)
    meta = read_spherical(out)
    assert meta["v1"] is None and meta["v2"] is None
