"""Camera matching measured on the output image (issue 19): over generated footage of known noise and
blur, a flat grey object's grain is the background's around it (within 20 %) and its silhouette
edge as wide (10-90 %) as a background edge (within 25 %), flat and equirect; ``mode = off`` leaves
the image as before; the grain is a function of the frame."""

from __future__ import annotations

import functools

import numpy as np
import pytest
from PIL import Image
from scipy import ndimage

from uwmr import api
from uwmr.render.pipeline import Renderer
from uwmr.scene import ObjectParams, apply_override, scene_from_dict

from .camera_footage import SS, footage

SRC_W, SRC_H = 512, 256
BLUR, NOISE = 1.5, 4.0


@functools.lru_cache(maxsize=1)
def _frame() -> np.ndarray:
    """A flat equirect frame (level 120) with blocks of 200 and 60 away from the view's centre."""
    H, W = SRC_H * SS, SRC_W * SS
    sharp = np.full((H, W, 3), 120.0, np.float32)
    # The block at 18.4° above the cube shares its right edge's longitude: in a perspective view
    # (pitch 0) a meridian's magnification across it is the same at every latitude.
    for lon0, lon1, lat0, lat1, lev in ((38, 58, -12, 14, 200.0), (18.43, 34, 23, 35, 200.0),
                                        (-60, -35, -20, 10, 60.0),
                                        (100, 140, 20, 50, 200.0), (-150, -110, -50, -20, 60.0),
                                        (60, 80, -60, -35, 200.0), (160, 175, 30, 60, 60.0)):
        x0, x1 = ((np.array([lon0, lon1]) + 180) / 360 * W).astype(int)
        y0, y1 = ((90 - np.array([lat1, lat0])) / 180 * H).astype(int)
        sharp[y0:y1, x0:x1] = lev
    return footage(SRC_H, SRC_W, BLUR, NOISE, False, 4, scene=sharp)


def _cube(path):
    import trimesh
    mesh = trimesh.creation.box((1.0, 1.0, 1.0))
    mat = trimesh.visual.material.PBRMaterial(baseColorFactor=[255, 255, 255, 255], metallicFactor=0.0)
    mesh.visual = trimesh.visual.TextureVisuals(material=mat)
    mesh.export(path)
    return path


def _scene(tmp_path, projection, size=None, **sets):
    video = tmp_path / "footage.png"
    if not video.exists():
        Image.fromarray(_frame()).save(video)
    size = size or {"equirect": (SRC_W, SRC_H), "perspective": (320, 240)}[projection]
    # Naive lighting: a flat grey (0.5 linear, 188 in 8 bits), no fog, particles or god rays.
    scene = scene_from_dict({"video": {"path": str(video)}, "output": {"width": size[0], "height": size[1]},
                             "lighting": {"mode": "naive", "naive_ambient": 0.5},
                             "camera": {"projection": projection, "fov": 75.0}}, base_dir=tmp_path)
    scene.objects = [ObjectParams(model=str(_cube(tmp_path / "cube.glb")), position=[0.0, 0.0, -2.0])]
    for k, v in sets.items():
        apply_override(scene, f"{k.replace('__', '.')}={v}")
    return scene


def _render(ctx, scene, t=0.0, index=0):
    with api.open_video(scene) as src:
        r = Renderer(ctx, scene)
        try:
            return r.render(src.frame_at(0.0), t, index)[..., :3].astype(float), r.last_frame
        finally:
            r.release()


def _width_10_90(profile: np.ndarray) -> float:
    """10-90 % width (px) of a monotonic-ish edge profile, by linear interpolation."""
    p = (profile - profile[:3].mean()) / (profile[-3:].mean() - profile[:3].mean())
    def cross(level):
        i = int(np.argmax(p >= level))
        return i - 1 + (level - p[i - 1]) / (p[i] - p[i - 1])
    return cross(0.9) - cross(0.1)


def _edge_width(img, rows, col, half=12) -> float:
    """Width of the vertical edge near column ``col`` over ``rows`` (profile averaged over rows)."""
    prof = img[rows, col - half:col + half].mean(axis=(0, 2))
    if prof[0] > prof[-1]:
        prof = prof[::-1]
    return _width_10_90(prof)


def _grain(img, mask) -> float:
    """Standard deviation of the image less its 9×9 local mean, over ``mask`` (luma-ish mean of RGB)."""
    g = img.mean(axis=2)
    return float((g - ndimage.uniform_filter(g, 9))[mask].std())


@pytest.mark.parametrize("projection", ["equirect", "perspective"])
def test_object_grain_and_edges_match_the_background(ctx, tmp_path, projection):
    on, frame = _render(ctx, _scene(tmp_path, projection))
    off, _ = _render(ctx, _scene(tmp_path, projection, camera_match__mode="off"))
    empty, _ = _render(ctx, _scene(tmp_path, projection, objects__0__visible="false"))
    est = frame.camera_match
    assert abs(est.blur / BLUR - 1) < 0.2 and abs(est.noise_at(120.0, 1) / NOISE - 1) < 0.2
    obj = np.abs(off - empty).max(axis=2) > 20
    h, w = obj.shape
    inner = ndimage.binary_erosion(obj, iterations=8)
    ring = ndimage.binary_dilation(obj, iterations=24) & ~ndimage.binary_dilation(obj, iterations=8)
    flat = np.abs(ndimage.uniform_filter(empty.mean(axis=2), 15) - 120) < 6  # the flat background
    ring &= flat
    assert inner.sum() > 300 and ring.sum() > 300
    g_obj, g_bg = _grain(on, inner), _grain(on, ring)
    assert abs(g_obj / g_bg - 1) < 0.2, (g_obj, g_bg)
    assert _grain(off, inner) < 0.3 * g_bg  # the clean render has none
    # Silhouette: the cube's right edge (at 18.4°); background: the left edge of the block above
    # it at the same longitude (the same magnification of the source across it).
    rows = np.flatnonzero(obj[:, w // 2])
    rows = rows[len(rows) // 4: 3 * len(rows) // 4]
    edge_obj = int(np.flatnonzero(obj[rows[len(rows) // 2]])[-1])
    bright = np.abs(ndimage.uniform_filter(empty.mean(axis=2), 5) - 200) < 20
    rows_bg = np.flatnonzero(bright[:, edge_obj + 8] & ~bright[:, edge_obj - 8] & ~obj.any(axis=1))
    rows_bg = rows_bg[2:-2]
    assert len(rows_bg) > 5
    edge_bg = int(np.flatnonzero(bright[rows_bg[len(rows_bg) // 2]])[0])
    w_obj, w_bg = _edge_width(on, rows, edge_obj), _edge_width(empty, rows_bg, edge_bg)
    assert abs(w_obj / w_bg - 1) < 0.25, (w_obj, w_bg)
    assert _edge_width(off, rows, edge_obj) < 0.6 * w_bg  # sharp without matching


def test_grain_follows_the_frame_and_repeats(ctx, tmp_path):
    scene = _scene(tmp_path, "equirect")
    a, _ = _render(ctx, scene, 0.0)
    b, _ = _render(ctx, scene, 0.0)
    c, _ = _render(ctx, scene, 1.0 / scene.output.fps)
    assert np.array_equal(a, b)
    d = np.abs(a - c).max(axis=2)
    assert 0 < (d > 0).mean() < 0.2  # only the object's pixels change


def test_mode_off_and_strength_zero_leave_the_render_unchanged(ctx, tmp_path):
    off, _ = _render(ctx, _scene(tmp_path, "perspective", camera_match__mode="off"))
    zero, _ = _render(ctx, _scene(tmp_path, "perspective", camera_match__strength=0))
    assert np.array_equal(off, zero)


def test_split_render_keeps_the_grain_of_one_process(ctx, tmp_path):
    """Chunks that start inside a camera-match slot (refresh 0.35 s at 10 fps: slots at frames
    0, 4, 7, 11) estimate from the slot's first frame, as one process does."""
    from uwmr.distributed.chunk import render_chunk
    from uwmr.distributed.join import join_chunks

    from .distributed_util import max_difference, sun_video
    video = sun_video(tmp_path / "sun.mp4", audio=False)
    scene = api.build_scene(video=str(video), size="160x90", fps=10,
                            overrides=["output.crf=0", "output.quality=fast", "camera_match.refresh=0.35",
                                       "camera_match.mode=auto"])
    one = api.render_video(scene, tmp_path / "one.mp4", frames=12, ctx=ctx)
    with api.open_video(scene) as source:
        times = api.frame_times(scene, source, 12)
    parts = []
    for k, (a, b) in enumerate([(0, 5), (5, 6), (6, 12)]):
        parts.append(tmp_path / f"c{k}.mp4")
        render_chunk(scene, times, a, b, parts[-1])
    joined = join_chunks(parts, tmp_path / "joined.mp4", scene.output.fps)
    assert max_difference(one, joined) <= 1


def _object_mask(ctx, tmp_path, projection="equirect", **sets):
    off, _ = _render(ctx, _scene(tmp_path, projection, camera_match__mode="off", **sets))
    empty, _ = _render(ctx, _scene(tmp_path, projection, objects__0__visible="false", **sets))
    return np.abs(off - empty).max(axis=2) > 20, off


def test_manual_noise_and_strength_set_the_grain(ctx, tmp_path):
    """Manual mode: σ = noise (8-bit levels, every channel) on the object, times strength."""
    obj, _ = _object_mask(ctx, tmp_path)
    inner = ndimage.binary_erosion(obj, iterations=8)
    for noise, strength in ((3.0, 1.0), (3.0, 2.0), (8.0, 1.0)):
        img, _ = _render(ctx, _scene(tmp_path, "equirect", camera_match__mode="manual",
                                     camera_match__noise=noise, camera_match__blur=0,
                                     camera_match__strength=strength))
        g = img[..., 1] - ndimage.uniform_filter(img[..., 1], 9)
        # The 9×9 local mean takes 1/81 of white noise's variance off.
        measured = g[inner].std() / np.sqrt(1 - 1 / 81)
        assert abs(measured / (noise * strength) - 1) < 0.12, (noise, strength, measured)


@pytest.mark.parametrize("blur, strength, scale", [(1.0, 1.0, 1.0), (2.5, 1.0, 1.0), (2.5, 0.5, 1.0), (2.5, 1.0, 0.5)],
                         ids=["1px", "2.5px", "2.5px-strength-half", "2.5px-output-half-size"])
def test_manual_blur_sets_the_silhouette_width(ctx, tmp_path, blur, strength, scale):
    """Manual mode: the silhouette's 10-90 % width is 2.563 σ output px, σ = blur × strength × the
    output's scale of the source (equirect: its width over the source's), plus the background's
    resampling (a mip level's 1/4 px² when the output is smaller: camera_match_common.glsl)."""
    size = {"size": (int(SRC_W * scale), int(SRC_H * scale))}
    obj, _ = _object_mask(ctx, tmp_path, **size)
    rows = np.flatnonzero(obj[:, obj.shape[1] // 2])
    rows = rows[len(rows) // 4: 3 * len(rows) // 4]
    edge = int(np.flatnonzero(obj[rows[len(rows) // 2]])[-1])
    img, _ = _render(ctx, _scene(tmp_path, "equirect", camera_match__mode="manual", camera_match__noise=0,
                                 camera_match__blur=blur, camera_match__strength=strength, **size))
    width = _edge_width(img, rows, edge, half=int(14 * scale))
    sigma = blur * strength * scale
    if scale < 1.0:
        sigma = np.sqrt(sigma ** 2 + 0.25)
    assert abs(width / (2.563 * sigma) - 1) < 0.2, (blur, strength, scale, width, 2.563 * sigma)


def test_refresh_sets_how_often_auto_re_estimates(monkeypatch):
    from uwmr.render import camera_match as cm
    calls = []
    monkeypatch.setattr(cm, "estimate_camera", lambda img: calls.append(1) or cm.manual_estimate(1, 1))
    scene = scene_from_dict({"camera_match": {"refresh": 0.5}})
    match = cm.CameraMatch()
    for i in range(31):  # 3 s at 10 fps: slots at 0, 0.5, ..., 3.0
        match.update(scene, i / 10, np.zeros((4, 8, 3), np.uint8))
    assert len(calls) == 7
