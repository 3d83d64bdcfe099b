"""Particulates (paper §3.2, ARCHITECTURE item 8): the numpy reference and the GPU pass against it."""

from types import SimpleNamespace

import numpy as np
import pytest

from uwmr.analysis.ibl import sh9_project, sh9_shader_constants
from uwmr.render import particles as P
from uwmr.render.camera import Camera
from uwmr.scene import ParticlesParams, Scene

W, H = 128, 72


def uniform_sh(rgb):
    """SH9 shader constants of an environment of constant radiance ``rgb``."""
    env = np.broadcast_to(np.asarray(rgb, np.float32), (32, 64, 3))
    return sh9_shader_constants(sh9_project(env))


def make_frame(t=7.3, seed=3, count=48, size=0.15, speed=0.5, lifetime=4.0, yaw=20.0, pitch=10.0,
               rgb=(1.0, 1.0, 1.0), ambient=1.0, enabled=True):
    scene = Scene()
    scene.particles = ParticlesParams(enabled=enabled, count=count, size=size, speed=speed,
                                      lifetime=lifetime)
    scene.output.seed = seed
    return SimpleNamespace(scene=scene, t=t, camera=Camera(yaw, pitch, 90.0, W / H),
                           sh9=uniform_sh(rgb), ambient=ambient)


@pytest.fixture(scope="module")
def gl(ctx):
    """The pass and a float colour + depth target of W x H."""
    pp = P.ParticlePass(ctx)
    objs = {}
    for name, dtype in (("f4", "f4"), ("f2", "f2")):
        tex = ctx.texture((W, H), 4, dtype=dtype)
        depth = ctx.depth_renderbuffer((W, H))
        objs[name] = (ctx.framebuffer([tex], depth), tex, depth)
    yield SimpleNamespace(ctx=ctx, pp=pp, fbos={k: v[0] for k, v in objs.items()})
    pp.release()
    for fbo, tex, depth in objs.values():
        fbo.release(), tex.release(), depth.release()


def draw(gl, frame, clear=(0.0, 0.0, 0.0, 0.0), depth=1.0, target="f4", keep=False, **kw):
    """Render the particles; the (H, W, 4) float image, row 0 at the bottom (GL order)."""
    fbo = gl.fbos[target]
    fbo.use()
    if not keep:
        fbo.clear(*clear, depth=depth)
    gl.pp.draw(frame, **kw)
    return np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32).reshape(H, W, 4).copy()


def project(frame, pos):
    """Pixel centre (x, y from the bottom), clip w and window depth of world points."""
    clip = np.c_[pos, np.ones(len(pos))] @ frame.camera.view_proj().T
    ndc = clip[:, :3] / clip[:, 3:4]
    xy = (ndc[:, :2] + 1.0) * 0.5 * np.array([W, H])
    return xy, clip[:, 3], ndc[:, 2] * 0.5 + 0.5


def reference_image(frame, radiance, first=0, count=None):
    """What the pass must draw, from particle_state: every sprite rasterised at pixel centres."""
    p = frame.scene.particles
    pos, alpha = P.particle_state(p, frame.scene.output.seed, frame.t)
    n = p.count if count is None else count
    pos, alpha = pos[first:first + n], alpha[first:first + n]
    xy, w, z = project(frame, pos)
    drawn, coverage = P.sprite_pixels(p.size, w, frame.camera.tan_half()[1], H)
    ys, xs = np.mgrid[0:H, 0:W] + 0.5
    img = np.zeros((H, W, 3))
    for k in np.flatnonzero((w > 0) & (z > 0) & (z < 1) & (alpha > 0)):
        cx, cy = (xs - xy[k, 0]) / (drawn[k] / 2), (ys - xy[k, 1]) / (drawn[k] / 2)
        inside = (np.abs(cx) < 1) & (np.abs(cy) < 1)
        f = np.where(inside, P.sprite_falloff(cx * cx + cy * cy), 0.0)
        img += f[..., None] * (alpha[k] * coverage[k]) * np.asarray(radiance)
    return img, xy, alpha, w


def visible(frame, min_alpha=0.3, margin=6):
    """Indices of particles well inside the view and well faded in."""
    p = frame.scene.particles
    pos, alpha = P.particle_state(p, frame.scene.output.seed, frame.t)
    xy, w, z = project(frame, pos)
    ok = ((w > 0.5) & (alpha > min_alpha) & (xy[:, 0] > margin) & (xy[:, 0] < W - margin)
          & (xy[:, 1] > margin) & (xy[:, 1] < H - margin))
    return np.flatnonzero(ok), w


def test_hash_matches_python_integer_arithmetic():
    def lowbias32(x):
        x &= 0xFFFFFFFF
        x ^= x >> 16
        x = (x * 0x7FEB352D) & 0xFFFFFFFF
        x ^= x >> 15
        x = (x * 0x846CA68B) & 0xFFFFFFFF
        return x ^ (x >> 16)

    xs = [0, 1, 2, 12345, 0x7FFFFFFF, 0xFFFFFFFF, 2**31]
    assert P.lowbias32(np.array(xs, np.uint32)).tolist() == [lowbias32(x) for x in xs]
    # particle_hash chains with wrapping adds; a negative cycle wraps to its two's complement.
    h = lowbias32(lowbias32(lowbias32(lowbias32(7) + 5) + (-3 & 0xFFFFFFFF)) + 2)
    assert int(P.particle_hash(7, 5, -3, 2)[0]) == h
    assert 0.0 <= P.hash_to_unit(np.uint32(0xFFFFFFFF))[()] < 1.0


@pytest.mark.parametrize("kw", [dict(), dict(t=123.45, seed=11, yaw=-60.0, pitch=-20.0, count=64)])
def test_gpu_image_matches_numpy_reference(gl, kw):
    frame = make_frame(**kw)
    idx, _ = visible(frame)
    assert len(idx) >= 4, "the view must hold a few particles for this test to mean anything"
    radiance = P.ALBEDO * 1.0  # white environment of radiance 1: E = pi, albedo / pi x E
    ref, _, _, _ = reference_image(frame, [radiance] * 3)
    img = draw(gl, frame)
    assert ref.max() > 0.1
    # llvmpipe matches to ~4e-6; a centre off by 0.01 px changes the steepest pixels by ~1e-3.
    np.testing.assert_allclose(img[..., :3], ref, atol=2e-4 * radiance)
    assert np.all(img[..., 3] == 0.0)  # alpha untouched


def test_an_ods_eye_draws_each_particle_where_its_own_ray_sees_it(gl, monkeypatch):
    """With an equirect stereo eye's ODS (issue 25) each sprite is drawn at p − e(p), e the eye whose
    omni-directional-stereo ray reaches p (render/ods.py): the reference image of the moved
    particles, for either eye; and the eyes differ."""
    from uwmr.render.ods import Ods, ods_eye
    radiance = P.ALBEDO * 1.0
    frame = make_frame(t=123.45, seed=11, yaw=-60.0, pitch=-20.0, count=64)
    plain = draw(gl, frame)
    state = P.particle_state
    images = []
    for half in (-0.06, 0.06):
        frame.ods = Ods(half)
        monkeypatch.setattr(P, "particle_state", lambda p, seed, t: (
            lambda pos, a: (pos - ods_eye(pos, Ods(half)), a))(*state(p, seed, t)))
        ref, _, _, _ = reference_image(frame, [radiance] * 3)
        monkeypatch.setattr(P, "particle_state", state)
        images.append(draw(gl, frame))
        assert ref.max() > 0.1
        np.testing.assert_allclose(images[-1][..., :3], ref, atol=2e-4 * radiance)
    assert np.abs(images[0] - plain).max() > 0.05 and np.abs(images[0] - images[1]).max() > 0.05


def test_render_is_deterministic_and_seeded(gl):
    a = draw(gl, make_frame())
    assert a.max() > 0
    np.testing.assert_array_equal(a, draw(gl, make_frame()))
    assert np.abs(a - draw(gl, make_frame(seed=4))).max() > 0.05
    assert np.abs(a - draw(gl, make_frame(t=7.8))).max() > 0.01   # they drift and fade


def test_alpha_is_zero_at_birth_and_death_and_at_most_one():
    params = ParticlesParams(count=200, speed=0.2, lifetime=3.0)
    t = np.linspace(0.0, 20.0, 801)
    alphas = np.array([P.particle_state(params, 1, x)[1] for x in t])
    assert alphas.min() >= 0.0 and alphas.max() <= 1.0
    assert alphas.max() > 0.999 and alphas.min() < 1e-3
    assert np.abs(np.diff(alphas, axis=0)).max() < 0.1        # no pops, also across rebirths
    offset = P.hash_to_unit(P.particle_hash(1, np.arange(200), 0, P.KEY_PHASE))
    birth = (4.0 - offset) * params.lifetime                  # the start of each one's 4th cycle
    for i in (0, 17, 199):
        for tt in (birth[i], birth[i] - 1e-9, birth[i] + 1e-9):  # birth, just before: death
            assert P.particle_state(params, 1, tt)[1][i] < 1e-12
        assert P.particle_state(params, 1, birth[i] + params.lifetime / 2)[1][i] > 1 - 1e-9


def test_gpu_particle_is_dark_at_birth(gl):
    frame = make_frame(count=200, size=0.3)
    lifetime = frame.scene.particles.lifetime
    offset = P.hash_to_unit(P.particle_hash(3, np.arange(200), 0, P.KEY_PHASE))
    for i in range(200):
        birth = (3.0 - offset[i]) * lifetime
        frame.t = birth + 0.05 * lifetime
        if i in visible(frame, min_alpha=0.0)[0]:
            break
    else:
        pytest.fail("no particle in view after its birth")
    assert draw(gl, frame, count=1, first=i)[..., :3].max() > 5e-3   # faded in a little
    frame.t = birth
    assert draw(gl, frame, count=1, first=i)[..., :3].max() < 1e-5


def test_zero_count_or_disabled_draws_nothing(gl):
    bg = (0.1, 0.2, 0.3, 0.4)
    base = draw(gl, make_frame(count=0), clear=bg)
    np.testing.assert_array_equal(base, np.broadcast_to(np.float32(bg), base.shape))
    np.testing.assert_array_equal(draw(gl, make_frame(enabled=False), clear=bg), base)
    np.testing.assert_array_equal(draw(gl, make_frame(), clear=bg, count=0), base)
    assert np.abs(draw(gl, make_frame(), clear=bg) - base).max() > 0.05


def test_positions_stay_in_the_box_around_the_camera():
    params = ParticlesParams(count=500, speed=0.3, lifetime=5.0)
    cam = np.array([1.0, -2.0, 3.0])
    bound = P.BOX_HALF_SIZE + params.speed * params.lifetime
    spread = 0.0
    for seed in (0, 9):
        for t in np.linspace(0.0, 60.0, 37):
            pos, _ = P.particle_state(params, seed, t, camera_pos=cam)
            assert np.all(np.abs(pos - cam) <= bound + 1e-9)
            spread = max(spread, np.abs(pos - cam).max())
    assert spread > 0.9 * P.BOX_HALF_SIZE   # they fill the box rather than clump


def test_drift_matches_speed_and_is_mostly_horizontal():
    params = ParticlesParams(count=1000, speed=0.07, lifetime=6.0)
    dt = 1e-3
    a, _ = P.particle_state(params, 2, 10.0)
    b, _ = P.particle_state(params, 2, 10.0 + dt)
    v = (b - a) / dt
    speed = np.linalg.norm(v, axis=1)
    same_life = speed < 10 * params.speed       # the few reborn in between jumped
    assert same_life.mean() > 0.99
    np.testing.assert_allclose(speed[same_life], params.speed, rtol=1e-5)
    v = v[same_life]
    assert np.all(np.abs(v[:, 1]) <= P.VERTICAL_DRIFT * params.speed + 1e-9)
    assert np.abs(v[:, 1]).max() > 0.5 * P.VERTICAL_DRIFT * params.speed  # some rise, some sink
    assert np.linalg.norm(v.mean(axis=0)) < 0.2 * params.speed             # no common current


def test_blending_is_additive(gl):
    frame = make_frame(size=0.4)
    i = visible(frame)[0][0]
    bg = np.float32([0.1, 0.2, 0.3, 0.5])
    once = draw(gl, frame, clear=tuple(bg), count=1, first=i)
    speck = once - bg
    assert speck.max() > 0.1
    twice = draw(gl, frame, keep=True, count=1, first=i)
    np.testing.assert_allclose(twice, bg + 2 * speck, atol=1e-5)


def test_depth_tested_against_the_objects_without_writing_depth(gl):
    frame = make_frame(size=0.4)
    idx, w = visible(frame)
    i = idx[np.argmax(w[idx])]                   # the farthest: nothing else draws in front of it
    proj = frame.camera.projection()

    def depth_at(dist):                          # window depth of a surface dist metres ahead
        c = proj @ [0.0, 0.0, -dist, 1.0]
        return c[2] / c[3] * 0.5 + 0.5

    free = draw(gl, frame, target="f2", count=1, first=i)
    assert free.max() > 0.1
    hidden = draw(gl, frame, target="f2", depth=depth_at(w[i] - 0.05), count=1, first=i)
    assert hidden.max() == 0.0
    behind = draw(gl, frame, target="f2", depth=depth_at(w[i] + 0.05), count=1, first=i)
    np.testing.assert_array_equal(behind, free)
    fbo = gl.fbos["f2"]
    assert fbo.depth_mask                        # restored for the passes that follow
    z = np.frombuffer(fbo.read(components=1, attachment=-1, dtype="f4"), np.float32)
    np.testing.assert_allclose(z, depth_at(w[i] + 0.05), atol=1e-6)   # no depth written


def test_particles_take_the_colour_of_the_ibl(gl):
    blue = np.array([0.05, 0.2, 0.6])
    sh = uniform_sh(blue)
    np.testing.assert_allclose(sh[0], np.pi * blue, rtol=1e-3)  # L0 of a uniform sky is pi x c
    img = draw(gl, make_frame(rgb=blue))[..., :3].sum(axis=(0, 1))
    assert img.min() > 0
    np.testing.assert_allclose(img / img.sum(), blue / blue.sum(), rtol=2e-3)
    brighter = draw(gl, make_frame(rgb=blue, ambient=2.0))[..., :3].sum(axis=(0, 1))
    np.testing.assert_allclose(brighter, 2 * img, rtol=1e-4)
    assert draw(gl, make_frame(rgb=(0.0, 0.0, 0.0))).max() == 0.0
