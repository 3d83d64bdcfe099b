r"""Ground truth for the frame lighting: a brute-force diffuse sphere and a generated test set.

The lighting that :func:`uwmr.analysis.analyse_frame` derives from a frame is judged the way the
issue that introduced this module measured it: a white Lambertian sphere lit the MR360 way (the
SH9 IBL times ``ambient_intensity = 1`` plus the detected sun at ``sun_intensity = 1``, no
shadows) against the same sphere under the true panorama.

Reference
---------
The irradiance of a surface with normal ``n`` under an equirect radiance map ``L`` is the sum over
all texels ``E(n) = sum_texels L(w) max(0, n.w) dOmega`` (exact solid angles,
:func:`uwmr.analysis.equirect.solid_angles`). This is what a path tracer converges to for a
white diffuse sphere without self-occlusion (a convex object sees the whole hemisphere of its
normal), so it stands in for one; the brute-force sum of an area-averaged copy differs from the
full-resolution sum by well under 0.5 % because the clamped cosine is smooth.

The sphere is seen orthographically by the camera at the origin looking along -Z (ARCHITECTURE), so its
visible normals are ``(x, y, sqrt(1 - x^2 - y^2))`` on a pixel grid (:func:`sphere_normals`).
Turning the camera by ``yaw`` shows other normals; :func:`yaw_panorama` turns the panorama the
other way instead, which is the same thing for the sphere.

Figures
-------
Over the sphere's pixels (RGB stacked) with ``o`` ours and ``t`` the truth:

* **shape**: ``RMSE(s o - t) / mean(t)`` with the one fitted scale ``s = <o, t> / <o, o>``;
* **level**: ``mean(o) / mean(t)``.

"Level" is measured in the frame's own exposure: an 8-bit copy made from ``k L`` (``k`` the
exposure) is compared with ``k L``, which its linear part reproduces exactly.

Test set
--------
:func:`analytic_sky` makes skies with a known sun: a horizon-to-zenith gradient, a darker ground,
a sun disk of given angular radius, radiance, colour and direction and a forward-scattering halo
``a (theta_s / max(theta, theta_s))^p`` (the aureole; clear skies a steep, narrow one, hazy skies a
broad one). :func:`camera_copy` makes an 8-bit sRGB copy through one of :data:`CURVES` at an
exposure that maps a given luminance percentile to 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError, ParameterError
from .color import linear_to_srgb, luminance
from .equirect import downsample_area, downsample_equirect, equirect_directions, solid_angles

__all__ = [
    "CURVES",
    "LINEAR_CURVES",
    "SkySpec",
    "TEST_SKIES",
    "analytic_sky",
    "brute_force_irradiance",
    "camera_copy",
    "direction",
    "model_irradiance",
    "renderer_irradiance",
    "shadow_scene",
    "SHADOW_BOX",
    "shape_and_level",
    "sphere_normals",
    "yaw_panorama",
]


def direction(elevation_deg: float, azimuth_deg: float) -> np.ndarray:
    """ARCHITECTURE's unit direction for an elevation and azimuth in degrees."""
    e, a = math.radians(elevation_deg), math.radians(azimuth_deg)
    return np.array([math.sin(a) * math.cos(e), math.sin(e), -math.cos(a) * math.cos(e)])


def sphere_normals(size: int = 48) -> np.ndarray:
    """Visible normals of a sphere seen orthographically along -Z, one per pixel of a square image.

    Parameters
    ----------
    size : int
        Image side in pixels.

    Returns
    -------
    numpy.ndarray
        ``(size, size, 3)`` ``float64`` unit normals, rows top-down; NaN outside the disk.
    """
    c = (np.arange(size) + 0.5) / size * 2.0 - 1.0
    x, y = np.meshgrid(c, -c)
    r2 = x * x + y * y
    z = np.sqrt(np.clip(1.0 - r2, 0.0, None))
    n = np.stack([x, y, z], axis=-1)
    n[r2 >= 1.0] = np.nan
    return n


def brute_force_irradiance(radiance: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """``E(n) = sum_texels L(w) max(0, n.w) dOmega`` for every normal (the path-tracer stand-in).

    Parameters
    ----------
    radiance : numpy.ndarray
        ``(H, W, 3)`` linear equirect radiance, ``W = 2 H`` (use 256x128 or 512x256: area-average
        larger maps first, see the module docstring).
    normals : numpy.ndarray
        ``(..., 3)`` unit normals; NaN normals give NaN.

    Returns
    -------
    numpy.ndarray
        ``(..., 3)`` ``float64`` irradiance.
    """
    a = np.asarray(radiance, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] < 3 or a.shape[1] != 2 * a.shape[0]:
        raise InputError(f"radiance must be a 2:1 (H, W, 3) equirect image, got shape {a.shape}")
    h, w = a.shape[:2]
    d = equirect_directions(w, h).reshape(-1, 3).astype(np.float64)
    ld = (a[..., :3] * solid_angles(w, h)[..., None]).reshape(-1, 3)
    n = np.asarray(normals, dtype=np.float64)
    flat = n.reshape(-1, 3)
    out = np.full(flat.shape, np.nan)
    ok = np.all(np.isfinite(flat), axis=1)
    idx = np.nonzero(ok)[0]
    for s in range(0, idx.size, 256):  # chunks keep the (normals x texels) matrix small
        rows = idx[s : s + 256]
        out[rows] = np.maximum(flat[rows] @ d.T, 0.0) @ ld
    return out.reshape(n.shape)


def model_irradiance(
    sh9_constants: np.ndarray,
    sun_direction,
    sun_irradiance,
    normals: np.ndarray,
    ambient: float = 1.0,
) -> np.ndarray:
    """The renderer's diffuse irradiance, as ``lib/lighting.glsl`` and ``object.frag`` compute it.

    ``E(n) = ambient * max(sum_i K_i P_i(n), 0) + E_sun max(0, n.l)`` with ``K`` the SH9 shader
    constants (:func:`uwmr.analysis.ibl.sh9_shader_constants`), ``l`` the sun direction and
    ``E_sun`` the sun's RGB irradiance (colour x intensity x ``sun_intensity``).

    Parameters
    ----------
    sh9_constants : numpy.ndarray
        ``(9, 3)`` shader constants.
    sun_direction : array_like
        Unit vector towards the sun.
    sun_irradiance : array_like
        ``(3,)`` RGB irradiance of the sun (zeros when none).
    normals : numpy.ndarray
        ``(..., 3)`` unit normals.
    ambient : float
        ``lighting.ambient_intensity``.

    Returns
    -------
    numpy.ndarray
        ``(..., 3)`` ``float64``.
    """
    k = np.asarray(sh9_constants, dtype=np.float64)
    n = np.asarray(normals, dtype=np.float64)
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    p = np.stack([np.ones_like(x), y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], -1)
    e = ambient * np.maximum(p @ k, 0.0)
    ndl = np.maximum(n @ np.asarray(sun_direction, dtype=np.float64), 0.0)
    return e + ndl[..., None] * np.asarray(sun_irradiance, dtype=np.float64)


def shape_and_level(ours: np.ndarray, truth: np.ndarray) -> tuple[float, float]:
    """Shape error (RMSE after one fitted scale, relative to the mean) and level (mean ratio).

    Parameters
    ----------
    ours, truth : numpy.ndarray
        Irradiance images of the same shape; NaN pixels (outside the sphere) are ignored.

    Returns
    -------
    shape : float
        ``RMSE(s o - t) / mean(t)``, ``s = <o, t> / <o, o>`` (0.03 means 3 %).
    level : float
        ``mean(o) / mean(t)``.
    """
    o = np.asarray(ours, dtype=np.float64)
    t = np.asarray(truth, dtype=np.float64)
    if o.shape != t.shape:
        raise InputError(f"ours and truth differ in shape: {o.shape} vs {t.shape}")
    ok = np.isfinite(o) & np.isfinite(t)
    o, t = o[ok], t[ok]
    mt = float(t.mean())
    if mt <= 0:
        raise InputError("the truth is black: shape and level are undefined")
    oo = float(o @ o)
    s = float(o @ t) / oo if oo > 0 else 0.0
    shape = math.sqrt(float(np.mean((s * o - t) ** 2))) / mt
    return shape, float(o.mean()) / mt


def yaw_panorama(img: np.ndarray, yaw_deg: float) -> np.ndarray:
    """The panorama a camera turned right by ``yaw_deg`` sees at its centre (a whole-column roll).

    Parameters
    ----------
    img : numpy.ndarray
        ``(H, W, C)`` equirect image.
    yaw_deg : float
        Multiple of ``360 / W`` degrees (rounded to whole columns).

    Returns
    -------
    numpy.ndarray
        The rolled copy: what was at azimuth ``yaw_deg`` is at azimuth 0.
    """
    a = np.asarray(img)
    shift = int(round(yaw_deg / 360.0 * a.shape[1]))
    return np.roll(a, -shift, axis=1)


@dataclass(frozen=True)
class SkySpec:
    """One analytic sky with a known sun (radiances in linear units, angles in degrees).

    Attributes
    ----------
    name : str
        Label in tables.
    sun_elevation, sun_azimuth : float
        Direction of the sun's centre.
    sun_radius : float
        Angular radius of the disk (the real sun: 0.27 deg; haze and glare make it larger).
    sun_radiance : float
        Radiance of the disk.
    halo : float
        Radiance ``a`` of the halo at the disk's rim.
    halo_power : float
        Fall-off exponent ``p`` of the halo with angle.
    zenith, horizon, ground : float
        Sky radiance at the zenith and at the horizon, and the ground's radiance.
    sun_color, sky_color, ground_color : tuple of float
        Linear RGB tints.
    """

    name: str
    sun_elevation: float
    sun_azimuth: float
    sun_radius: float = 0.27
    sun_radiance: float = 2.0e4
    halo: float = 100.0
    halo_power: float = 2.5
    zenith: float = 0.3
    horizon: float = 0.8
    ground: float = 0.15
    sun_color: tuple = (1.0, 0.95, 0.85)
    sky_color: tuple = (0.55, 0.75, 1.0)
    ground_color: tuple = (0.8, 0.7, 0.55)


def analytic_sky(spec: SkySpec, width: int = 512, supersample: int = 4) -> np.ndarray:
    """Render an analytic sky (see :class:`SkySpec`) as a linear equirect image.

    Each pixel averages ``supersample^2`` sub-pixel directions, so a disk smaller than a pixel
    keeps its energy within a few per cent.

    Parameters
    ----------
    spec : SkySpec
        The sky.
    width : int
        Output width (height ``width / 2``), even.
    supersample : int
        Sub-samples per pixel side.

    Returns
    -------
    numpy.ndarray
        ``(width/2, width, 3)`` ``float32``.
    """
    if width < 8 or width % 2:
        raise ParameterError(f"width must be an even integer >= 8, got {width!r}")
    ss = int(supersample)
    w, h = width * ss, width // 2 * ss
    d = equirect_directions(w, h).astype(np.float64)
    s = direction(spec.sun_elevation, spec.sun_azimuth)
    up = d[..., 1]
    sky = spec.horizon + (spec.zenith - spec.horizon) * np.sqrt(np.clip(up, 0.0, 1.0))
    base = np.where(up >= 0, sky, spec.ground)[..., None]
    tint = np.where((up >= 0)[..., None], np.asarray(spec.sky_color), np.asarray(spec.ground_color))
    img = base * tint
    theta = np.degrees(np.arccos(np.clip(d @ s, -1.0, 1.0)))
    halo = spec.halo * (spec.sun_radius / np.maximum(theta, spec.sun_radius)) ** spec.halo_power
    disk = np.where(theta <= spec.sun_radius, spec.sun_radiance, 0.0)
    sun = (halo + disk) * (up >= 0)  # the ground hides what of the sun is below the horizon
    img = img + sun[..., None] * np.asarray(spec.sun_color)
    return downsample_area(img.astype(np.float32), width, width // 2)


#: The generated set: clear skies (a small, bright disk in a steep aureole; the sun gives about
#: 3/4 of the light, as on a clear day) and hazy ones (a larger, dimmer disk in a broad aureole),
#: high and low suns, in front of the sphere (azimuth > 90 deg), beside and behind it.
TEST_SKIES = (
    SkySpec("clear_high", 55, 150, 0.27, 8e4, 4000, 2.5),
    SkySpec("clear_low", 12, -120, 0.27, 8e4, 4000, 2.5, zenith=0.25, horizon=0.9),
    SkySpec("hazy_high", 40, 30, 0.8, 3000, 300, 1.8, zenith=0.6, horizon=0.9,
            sky_color=(0.8, 0.85, 0.95)),
    SkySpec("hazy_sunset", 5, 100, 0.6, 1500, 150, 1.6, zenith=0.15, horizon=0.5, ground=0.05,
            sun_color=(1.0, 0.6, 0.3), sky_color=(0.9, 0.6, 0.5)),
)


def renderer_irradiance(image: np.ndarray, normals: np.ndarray, *, itm: bool = True,
                        max_gain: float = 8.0, size: int = 256):
    """The diffuse irradiance the renderer derives from a frame, in numpy (the pipeline's steps).

    ``uint8`` frames are sRGB-decoded and area-averaged (solid-angle weighted) to
    ``size x size/2`` (what the GPU analysis pass hands over), expanded when ``itm`` (:func:`uwmr.analysis.itm.expand_highlights`), then
    analysed (:func:`uwmr.analysis.analyse_frame`); float frames are linear HDR and only averaged.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W, 3)`` equirect frame, ``uint8`` sRGB or float linear.
    normals : numpy.ndarray
        ``(..., 3)`` unit normals.
    itm : bool
        ``lighting.itm``.
    max_gain : float
        ``lighting.itm_max_luminance``.
    size : int
        Analysis width.

    Returns
    -------
    irradiance : numpy.ndarray
        ``(..., 3)`` from :func:`model_irradiance` at ``ambient = sun_intensity = 1``.
    lighting : uwmr.analysis.FrameLighting
        The analysis.
    """
    from .color import srgb_to_linear
    from .frame import analyse_frame
    from .itm import expand_highlights

    a = np.asarray(image)[..., :3]
    lin = srgb_to_linear(a) if a.dtype == np.uint8 else a.astype(np.float32)
    small = downsample_equirect(lin, size, size // 2)  # the GPU pass weighs taps by solid angle
    if a.dtype == np.uint8 and itm:
        small = expand_highlights(small, max_gain=max_gain, top_half_only=True)
    lighting = analyse_frame(small)
    sun = lighting.sun
    irr = np.asarray(sun.color) * sun.intensity if sun.found else np.zeros(3)
    return model_irradiance(lighting.sh9, sun.direction, irr, normals), lighting


def _filmic(x: np.ndarray) -> np.ndarray:
    # Narkowicz's fit of the ACES filmic curve: a toe and a shoulder, white at about 10.
    return np.clip(x * (2.51 * x + 0.03) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


#: Camera curves from scene-linear ``x`` (exposure applied) to display-linear [0, 1]; the result is
#: sRGB-encoded to 8 bits, except "gamma", which writes ``x^(1/2.2)`` as the 8-bit code itself.
CURVES = {
    "clip": lambda x: np.clip(x, 0.0, 1.0),
    "gamma": lambda x: np.clip(x, 0.0, 1.0),
    "reinhard": lambda x: x / (1.0 + x),
    "filmic": _filmic,
}
#: Curves that are linear (up to the 8-bit quantisation and gamma 2.2 vs sRGB) below their clip.
LINEAR_CURVES = ("clip", "gamma")


def camera_copy(hdr: np.ndarray, curve: str, percentile: float = 98.0) -> tuple[np.ndarray, float]:
    """An 8-bit copy of a linear panorama as a camera would record it.

    The exposure ``k`` maps the given percentile of the luminance (solid-angle weighted, so the
    poles do not count more than the equator) to 1; the curve is applied to ``k L`` and the
    result encoded.

    Parameters
    ----------
    hdr : numpy.ndarray
        ``(H, W, 3)`` linear panorama.
    curve : str
        A key of :data:`CURVES`.
    percentile : float
        Luminance percentile that maps to 1 (98: the brightest 2 % of the sphere clip).

    Returns
    -------
    image : numpy.ndarray
        ``(H, W, 3)`` ``uint8``.
    exposure : float
        ``k``: the truth in the copy's own exposure is ``k * hdr``.
    """
    if curve not in CURVES:
        raise ParameterError(f"curve must be one of {', '.join(CURVES)}, got {curve!r}")
    a = np.asarray(hdr, dtype=np.float64)[..., :3]
    h, w = a.shape[:2]
    y = luminance(a).ravel()
    order = np.argsort(y)
    cw = np.cumsum(np.broadcast_to(solid_angles(w, h), (h, w)).ravel()[order])
    i = min(int(np.searchsorted(cw, percentile / 100.0 * cw[-1])), y.size - 1)
    k = 1.0 / max(float(y[order][i]), 1e-12)
    x = CURVES[curve](k * a)
    code = x ** (1.0 / 2.2) if curve == "gamma" else linear_to_srgb(x)
    return (np.clip(code, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8), k


def _ray_box(o: np.ndarray, d: np.ndarray, lo, hi) -> np.ndarray:
    """Distance along rays ``o + t d`` to an axis-aligned box (inf where they miss it)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (np.asarray(lo) - o) / d
        t2 = (np.asarray(hi) - o) / d
    tn = np.nanmax(np.minimum(t1, t2), axis=-1)
    tf = np.nanmin(np.maximum(t1, t2), axis=-1)
    hit = (tf >= np.maximum(tn, 0.0))
    return np.where(hit, np.maximum(tn, 0.0), np.inf)


#: The box of :func:`shadow_scene` (camera height 1, ground at y = -1): 0.8 wide, 0.9 tall.
SHADOW_BOX = ((0.6, -1.0, -2.2), (1.4, -0.1, -1.4))


def shadow_scene(spec: SkySpec, caster: bool = True, width: int = 512,
                 albedo=(0.25, 0.22, 0.18), seed: int = 0,
                 texture: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """A sky over a Lambertian ground plane, optionally with a box casting a shadow, in numpy.

    The camera is one unit above the plane. The ground reflects ``albedo / pi (E(+Y) - E_sun n.l
    vis)`` less nothing where lit: ``E(+Y)`` is the sky's brute-force irradiance of an upward
    normal and ``E_sun`` the sun that :func:`uwmr.analysis.analyse_frame` takes out of the HDR sky
    (the truth the shadow estimate is judged against), so a shadow lacks exactly ``E_sun n.l``.
    The ground has a multiplicative per-pixel texture ``exp(texture N(0, 1))`` (0.04: 4 %; 0.4:
    pebbles whose neighbouring pixels differ as much as a shadow's step); the box (:data:`SHADOW_BOX`) is a grey of a
    third of the ground's shade. The part of the sky the box hides from the ground is ignored.

    Returns
    -------
    image : numpy.ndarray
        ``(width/2, width, 3)`` ``float32`` linear panorama.
    sun_irradiance : numpy.ndarray
        ``(3,)`` the true sun (RGB irradiance at normal incidence).
    """
    from .frame import analyse_frame

    sky = analytic_sky(spec, width, supersample=2)
    h = width // 2
    lit = analyse_frame(downsample_equirect(sky, 256, 128)).sun
    e_sun = np.asarray(lit.color) * lit.intensity
    l = np.asarray(lit.direction, np.float64)
    e_up = brute_force_irradiance(downsample_equirect(sky, 256, 128), np.array([[0.0, 1.0, 0.0]]))[0]
    d = equirect_directions(width, h).astype(np.float64)
    below = d[..., 1] < -1e-6
    t = np.where(below, -1.0 / np.where(below, d[..., 1], -1.0), np.inf)
    p = d * t[..., None]  # ground points
    rng = np.random.default_rng(seed)
    tex = np.exp(float(texture) * rng.standard_normal((h, width)))
    shade = np.broadcast_to(e_up, p.shape).copy()
    if caster:
        lo, hi = SHADOW_BOX
        shadowed = np.isfinite(_ray_box(p, np.broadcast_to(l, p.shape), lo, hi)) & below
        shade[shadowed] -= e_sun * max(float(l[1]), 0.0)
    ground = np.asarray(albedo) / np.pi * shade * tex[..., None]
    img = np.where(below[..., None], ground, sky)
    if caster:
        tb = _ray_box(np.zeros(3), d, *SHADOW_BOX)
        box = np.isfinite(tb) & (tb < t)
        img[box] = np.asarray(albedo) / np.pi * e_up / 3.0
    return img.astype(np.float32), e_sun
