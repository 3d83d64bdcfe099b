r"""The sun's energy from the shadows the frame shows (Madsen & Nielsen 2008; Madsen & Lal 2011).

A clipped sun does not say how bright it is; its effect on the scene does. A Lambertian ground of
albedo ``rho`` with normal ``n`` reflects ``rho / pi (E_sky(n) + E_sun n.l)`` where the sun reaches
it and ``rho / pi E_sky(n)`` in a shadow, so the ratio of a lit to a shadowed pixel of the same
material is

.. math:: C = 1 + E_{sun}\, (n \cdot l) / E_{sky}(n), \qquad
          E_{sun} = (C - 1)\, E_{sky}(n) / (n \cdot l),

in unclipped pixels, whatever the exposure (it cancels in ``C``). ``E_sky(n)`` is the sun-free
IBL's irradiance (the frame's own SH9 without the sun, :mod:`uwmr.analysis.frame`).

Pairs
-----
The ground is taken as the plane one camera height below the camera, ``n = +Y`` (the seabed or
floor of a 360° rig). Points of a grid on it within :data:`REACH` camera heights are looked up in
the frame; each is paired with the point ``DELTA`` away along the sun's horizontal direction and
across it (shadow edges run both ways: the sides of a shadow along the sun, its end across).
A pair is kept when both pixels are unclipped (every channel below 0.95) and lit from the
ground's side, their luminance ratio is at least :data:`MIN_RATIO`, and it is **colour-matched**:
a shadow edge changes every channel by ``C_c - 1 = E_sun,c (n.l) / E_sky,c``, so
``(C_c - 1) E_sky,c / sun_c`` must agree across the three channels within :data:`COLOUR_TOL` (a
change of material, e.g. dark rock on pale sand, does not follow the sun-to-sky colour ratio).

Coherent edges, not texture
---------------------------
On real ground (pebbles, grass, tyre tracks) those tests pass for a thousand pairs per frame on
every panorama of the real set, the overcast one included (docs/LIGHTING.md): at 0.35-0.7 deg a
pixel, texture has steps as large as a shadow's. What texture lacks is what a cast shadow has:
**a step between two plateaus** (the lit ground goes on lit, the shadow goes on dark: the points
``DELTA`` before and after the pair differ from their neighbour by at most the step ratio to the
power :data:`PLATEAU`, i.e. the step is twice any change around it in log luminance) **along a
long edge** (the pair's grid points form an 8-connected chain at least :data:`EDGE_MIN` camera
heights across). Only pairs on such edges count. On the generated scene (a 0.8 x 0.9 box) that
keeps 45-220 pairs on its one shadow and none without the box, at 4-40 % albedo grain; on six of
the seven real panoramas of docs/LIGHTING.md it keeps none (their ground shows no cast shadow one
camera height down; Poly Haven removes the rig's), so the estimate abstains there; on the
seventh it keeps ~150 along a paving's border, at 1.61x its sun. The part of the sky a caster
hides from its shadow is not taken off (it makes ``C`` too large; it needs the caster's shape).
``E_sun`` is the median over the kept pairs; the estimate abstains with fewer than
:data:`MIN_PAIRS` pairs or ``n.l <`` :data:`MIN_NDL`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from .color import luminance

__all__ = ["COLOUR_TOL", "DELTA", "EDGE_MIN", "MIN_NDL", "MIN_PAIRS", "MIN_RATIO", "PLATEAU", "REACH",
           "ShadowEstimate", "sky_irradiance", "sun_energy", "sun_from_shadows"]

#: Ground points within this many camera heights of the camera's foot are used.
REACH = 4.0
#: Distance (camera heights) between the two points of a pair.
DELTA = 0.12
#: Luminance ratio a pair must reach to straddle a shadow edge (texture stays below it).
MIN_RATIO = 1.4
#: Largest max/min across channels of the per-channel sun estimates of one pair.
COLOUR_TOL = 1.25
#: Largest change, as a power of the pair's step ratio, between a pair's pixel and the next point
#: on its own side: the step must be the largest change around it (in log luminance, twice).
PLATEAU = 0.5
#: Shortest extent (camera heights) of a connected chain of pairs that counts as a shadow edge.
EDGE_MIN = 0.5
#: Fewest pairs for an estimate.
MIN_PAIRS = 20
#: Smallest n.l (the sun's elevation's sine for the ground): below it shadows say little.
MIN_NDL = 0.1


@dataclass
class ShadowEstimate:
    """The sun's irradiance from shadows, or why there is none.

    Attributes
    ----------
    irradiance : numpy.ndarray or None
        ``(3,)`` RGB irradiance of the sun at normal incidence, in the frame's units.
    pairs : int
        Colour-matched lit/shadow pairs used.
    source : str
        ``"shadows"`` where this is the estimate, ``"none"`` where it abstains.
    reason : str
        Why it abstained (empty otherwise).
    pixels : numpy.ndarray
        ``(pairs, 2, 2)`` ``(x, y)`` pixel positions (lit, shadow) in the frame, for the debug view.
    """

    irradiance: np.ndarray | None
    pairs: int
    source: str
    reason: str = ""
    pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2, 2)))

    def to_dict(self) -> dict:
        """JSON-ready fields (``uwmr detect-sun --json``)."""
        irr = None if self.irradiance is None else [float(v) for v in self.irradiance]
        return {"source": self.source, "irradiance": irr,
                "intensity": None if irr is None else float(luminance(np.asarray(irr))),
                "pairs": int(self.pairs), "reason": self.reason}


def sky_irradiance(sh9: np.ndarray, n=(0.0, 1.0, 0.0)) -> np.ndarray:
    """RGB irradiance ``E(n)`` of SH9 shader constants (:func:`uwmr.analysis.ibl.sh9_shader_constants`)."""
    x, y, z = (float(v) for v in n)
    p = np.array([1, y, z, x, x * y, y * z, 3 * z * z - 1, x * z, x * x - y * y], np.float64)
    return np.maximum(p @ np.asarray(sh9, np.float64), 0.0)


def _lookup(img: np.ndarray, pts: np.ndarray):
    """Nearest pixels of ground points ``(N, 2)`` (x, z; camera height 1): values and (x, y) pixels."""
    h, w = img.shape[:2]
    d = np.stack([pts[:, 0], -np.ones(len(pts)), pts[:, 1]], axis=1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # ARCHITECTURE's equirect mapping: u = 0.5 + atan2(x, -z) / 2pi, v = 0.5 - asin(y) / pi.
    u = 0.5 + np.arctan2(d[:, 0], -d[:, 2]) / (2 * np.pi)
    v = 0.5 - np.arcsin(np.clip(d[:, 1], -1, 1)) / np.pi
    px = np.clip((u * w).astype(int), 0, w - 1)
    py = np.clip((v * h).astype(int), 0, h - 1)
    return img[py, px], np.stack([px, py], axis=1)


def _sample(img: np.ndarray, ground_mask: np.ndarray, pts: np.ndarray):
    """Values, usable flags (ground, unclipped, not black) and pixels of ground points."""
    v, px = _lookup(img, pts)
    ok = ground_mask[px[:, 1], px[:, 0]] & (v.max(1) < 0.95) & (v.min(1) > 1e-4)
    return v, ok, px


def sun_from_shadows(linear_rgb: np.ndarray, sun_direction, sun_color, sh9,
                     ground_mask: np.ndarray | None = None, step: float = 0.04) -> ShadowEstimate:
    """Estimate the sun's irradiance from lit/shadow pairs on the ground (module docstring).

    Parameters
    ----------
    linear_rgb : numpy.ndarray
        ``(H, W, 3)`` linear frame (8-bit sRGB-decoded, in [0, 1], or HDR), *not* expanded.
    sun_direction : array_like
        Unit vector towards the sun (e.g. the detected one).
    sun_color : array_like
        ``(3,)`` the sun's colour (luminance 1).
    sh9 : numpy.ndarray
        ``(9, 3)`` shader constants of the sun-free IBL.
    ground_mask : numpy.ndarray, optional
        ``(H, W)`` bool: pixels that are ground (default: everything 5 deg or more below the horizon).
    step : float
        Grid spacing on the ground, camera heights.

    Returns
    -------
    ShadowEstimate
    """
    img = np.asarray(linear_rgb, dtype=np.float64)[..., :3]
    l = np.asarray(sun_direction, np.float64)
    l = l / max(float(np.linalg.norm(l)), 1e-12)
    ndl = float(l[1])
    if ndl < MIN_NDL:
        return ShadowEstimate(None, 0, "none", f"the sun is too low for shadows (n.l = {ndl:.2f})")
    e_sky = sky_irradiance(sh9)
    sun_c = np.maximum(np.asarray(sun_color, np.float64), 1e-6)
    if float(luminance(e_sky)) <= 0:
        return ShadowEstimate(None, 0, "none", "no sky light")
    h, w = img.shape[:2]
    if ground_mask is None:
        lat = 90.0 - (np.arange(h) + 0.5) / h * 180.0
        ground_mask = np.broadcast_to((lat <= -5.0)[:, None], (h, w))
    g = np.arange(-REACH, REACH + 1e-9, step)
    gx, gz = np.meshgrid(g, g)
    grid = np.stack([gx.ravel(), gz.ravel()], 1)
    inside = np.flatnonzero(np.hypot(grid[:, 0], grid[:, 1]) <= REACH)
    pts = grid[inside]
    along = np.array([l[0], l[2]])
    along = along / max(float(np.linalg.norm(along)), 1e-9) if np.linalg.norm(along) > 1e-6 else np.array([1.0, 0])
    across = np.array([-along[1], along[0]])
    keep_l, ratio_l, px_l = [], [], []
    mark = np.zeros(len(grid), bool)  # on the square grid, for the edge labels
    v0, ok0, px0 = _sample(img, ground_mask, pts)
    for u in (along, across):
        _, okm, pxm = _sample(img, ground_mask, pts - DELTA * u)
        v1, ok1, px1 = _sample(img, ground_mask, pts + DELTA * u)
        _, ok2, px2 = _sample(img, ground_mask, pts + 2.0 * DELTA * u)
        ok = okm & ok0 & ok1 & ok2 & np.any(px0 != px1, axis=1)
        ym, y0, y1, y2 = (luminance(img[q[:, 1], q[:, 0]]) for q in (pxm, px0, px1, px2))
        a_lit = y0 >= y1
        lit = np.where(a_lit[:, None], v0, v1)
        sh = np.where(a_lit[:, None], v1, v0)
        ratio = luminance(lit) / np.maximum(luminance(sh), 1e-12)
        # A step between plateaus: each side goes on as it is for one more DELTA, changing by no
        # more than the PLATEAU-th power of the step (0.5: a step twice the texture's, in log).
        lim = np.maximum(ratio, 1.0) ** PLATEAU
        flat = (np.maximum(ym, y0) <= lim * np.minimum(ym, y0)) & \
               (np.maximum(y1, y2) <= lim * np.minimum(y1, y2))
        # Colour match: per channel (C_c - 1) E_sky,c / sun_c is the sun's luminance-1 irradiance
        # times n.l; it must agree across channels for a shadow edge.
        k = (lit / np.maximum(sh, 1e-12) - 1.0) * e_sky / sun_c
        kmin, kmax = k.min(axis=1), k.max(axis=1)
        keep = ok & flat & (ratio >= MIN_RATIO) & (kmin > 0) & (kmax <= COLOUR_TOL * np.maximum(kmin, 1e-12))
        mark[inside] |= keep
        keep_l.append(keep), ratio_l.append(ratio)
        px_l.append(np.stack([np.where(a_lit[:, None], px0, px1), np.where(a_lit[:, None], px1, px0)], 1))
    # Long edges only: 8-connected chains of grid points with a kept pair, EDGE_MIN or more across.
    lab, n_lab = ndimage.label(mark.reshape(len(g), len(g)), structure=np.ones((3, 3), bool))
    good = np.zeros(n_lab + 1, bool)
    for i, sl in enumerate(ndimage.find_objects(lab), 1):
        good[i] = step * np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) >= EDGE_MIN
    on_edge = good[lab.ravel()[inside]]
    c = np.concatenate([ratio_l[j][keep_l[j] & on_edge] for j in range(2)])
    px = np.concatenate([px_l[j][keep_l[j] & on_edge] for j in range(2)])
    n_edges = int(good.sum())
    n_steps = int(sum(int(k.sum()) for k in keep_l))
    n_pairs = len(c)
    if n_pairs < MIN_PAIRS:
        return ShadowEstimate(None, n_pairs, "none",
                              f"{n_pairs} lit/shadow pairs on {n_edges} shadow edges (fewer than "
                              f"{MIN_PAIRS}; {n_steps} steps in all)", px)
    e_sun = (float(np.median(c)) - 1.0) * float(luminance(e_sky)) / ndl
    col = sun_c / float(luminance(sun_c))
    return ShadowEstimate(col * e_sun, n_pairs, "shadows", "", px)


def sun_energy(image: np.ndarray, *, itm: bool = True, max_luminance: float = 8.0,
               sigma_k: float = 2.0) -> tuple:
    """The frame's sun and where its energy comes from: shadows, the expansion, the HDR, or none.

    Parameters
    ----------
    image : numpy.ndarray
        ``(H, W, 3|4)`` equirect frame, ``uint8`` sRGB or float linear HDR.
    itm, max_luminance, sigma_k
        As :func:`uwmr.analysis.analyse_frame`.

    Returns
    -------
    lighting : uwmr.analysis.FrameLighting
        The frame's analysis (its sun as the pipeline finds it).
    shadows : ShadowEstimate
        The estimate from shadows (``source`` ``"shadows"`` or ``"none"``).
    source : str
        ``"shadows"`` where the shadows give the sun's energy, else ``"expansion"`` (an 8-bit frame
        whose sun was found), ``"frame"`` (an HDR frame holds its sun) or ``"none"`` (no sun).
    """
    from .color import srgb_to_linear
    from .equirect import downsample_equirect
    from .frame import analyse_frame

    a = np.asarray(image)[..., :3]
    lighting = analyse_frame(a, itm=itm, max_luminance=max_luminance, sigma_k=sigma_k)
    sun = lighting.sun
    if not sun.found:
        return lighting, ShadowEstimate(None, 0, "none", "no sun was detected"), "none"
    lin = srgb_to_linear(a) if a.dtype == np.uint8 else a.astype(np.float32)
    if lin.shape[1] > 512:
        lin = downsample_equirect(lin, 512, 256)
    est = sun_from_shadows(lin, sun.direction, sun.color, lighting.sh9)
    if est.source == "shadows":
        return lighting, est, "shadows"
    return lighting, est, "expansion" if a.dtype == np.uint8 else "frame"
