"""Camera matching's apply step: the GPU passes against the numpy reference, and the grain's rules
(a pure function of seed, frame and eye)."""

from __future__ import annotations

import numpy as np
import pytest

from uwmr.analysis import camera_grain as cg
from uwmr.render.camera_match import CameraMatchPass, MatchSettings, cholesky

LEVELS = (np.arange(8) + 0.5) * 32.0


def _settings(blur_src=1.3, frame=7, seed=3, size=(96, 48), corr=None):
    sig = np.stack([np.linspace(2, 8, 8), np.linspace(3, 5, 8), np.full(8, 4.0)], axis=1)
    corr = np.eye(3) if corr is None else corr
    # own = 1/6 takes off the bilinear tent the shader adds at k = 1: σ_out = blur_src.
    return MatchSettings(blur_src, 1.0 / 6.0, LEVELS, sig, cholesky(corr), 1.0, frame, seed, size, False)


def _scene(h, w, seed=0):
    rng = np.random.default_rng(seed)
    bg = rng.uniform(0.05, 0.6, (h, w, 3))
    yy, xx = np.mgrid[0:h, 0:w]
    a = (((yy - h / 2) / (h / 3)) ** 2 + ((xx - w / 2) / (w / 4)) ** 2 < 1).astype(float)
    col = np.stack([0.2 + 0.5 * xx / w, 0.4 * np.ones_like(xx, float), 0.1 + 0.6 * yy / h], -1)
    return bg, np.concatenate([col * a[..., None], a[..., None]], -1)


def _run_gpu(ctx, bg, layer, s, layout=0, wrap_x=True):
    h, w = bg.shape[:2]
    p = CameraMatchPass(ctx)
    tex = ctx.texture((w, h), 4, np.ascontiguousarray(layer[::-1], np.float16).tobytes(), dtype="f2")
    tgt = ctx.texture((w, h), 4, np.ascontiguousarray(
        np.concatenate([bg, np.ones((h, w, 1))], -1)[::-1], np.float32).tobytes(), dtype="f4")
    fbo = ctx.framebuffer([tgt])
    try:
        p.apply(s, tex, fbo, equirect=True, layout=layout, wrap_x=wrap_x)
        return np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(h, w, 4)[::-1, :, :3]
    finally:
        for o in (fbo, tgt, tex, p):
            o.release()


def test_gpu_matches_numpy_reference(ctx):
    h, w = 48, 96
    bg, layer = _scene(h, w)
    corr = np.array([[1, 0.8, 0.7], [0.8, 1, 0.9], [0.7, 0.9, 1]])
    s = _settings(corr=corr, size=(w, h))
    out = _run_gpu(ctx, bg, layer, s)
    yy, xx = np.mgrid[0:h, 0:w]
    src = np.stack([xx + 0.5, yy + 0.5], -1).astype(float)
    grain = cg.grain_field(src, (w, h), np.ones((h, w)), s.frame, s.seed, 0, mipmapped=False)
    layer16 = layer.astype(np.float16).astype(np.float64)
    sigma_out = cg.output_blur(s.blur_src, 1.0, False, s.own)
    assert sigma_out == pytest.approx(1.3)
    ref = cg.apply_reference(bg, layer16, sigma_out, grain, LEVELS, s.sigma, s.chol, wrap_x=True)
    # float16 intermediate (the x-blurred layer) bounds the difference.
    assert np.abs(out - ref).max() < 2e-3, np.abs(out - ref).max()
    # Outside the blurred silhouette the background is exactly as it was.
    far = cg.blur_layer(layer, sigma_out, True)[..., 3] == 0
    assert far.sum() > 100 and np.array_equal(out[far], bg[far].astype(np.float32))


def test_grain_is_a_function_of_frame_seed_and_eye():
    yy, xx = np.mgrid[0:32, 0:32]
    src = np.stack([xx + 0.5, yy + 0.5], -1).astype(float)
    one = np.ones((32, 32))
    a = cg.grain_field(src, (32, 32), one, 5, 1, 0, False)
    assert np.array_equal(a, cg.grain_field(src, (32, 32), one, 5, 1, 0, False))
    for other in (cg.grain_field(src, (32, 32), one, 6, 1, 0, False),
                  cg.grain_field(src, (32, 32), one, 5, 2, 0, False),
                  cg.grain_field(src, (32, 32), one, 5, 1, 1, False)):
        assert abs(np.corrcoef(a.ravel(), other.ravel())[0, 1]) < 0.1
    # Unit normals, independent channels.
    big = cg.normals(*np.mgrid[0:200, 0:200], 3, 9).reshape(-1, 3)
    assert np.allclose(big.std(0), 1, atol=0.02) and np.abs(np.corrcoef(big.T) - np.eye(3)).max() < 0.02


def test_output_blur_at_the_output_scale():
    # Magnified 2x: (σ k)² + k²/6; the objects' own resampling taken off; never negative.
    assert cg.output_blur(1.0, 2.0, True) == pytest.approx(np.sqrt(4 + 4 / 6))
    assert cg.output_blur(1.0, 1.0, False, own=1 / 6) == pytest.approx(1.0)
    assert cg.output_blur(0.0, 1.0, False, own=1.0) == 0.0
    assert cg.output_blur(2.0, 0.5, True) == pytest.approx(np.sqrt(1 + 0.25))
