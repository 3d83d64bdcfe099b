"""Gerstner waves: the numpy reference of the water surface (paper §3.2, eq. 1; ARCHITECTURE item 3).

Axes follow ARCHITECTURE: the water surface is horizontal, spanned by world **x** and **z**, and the
wave height is world **y** (added to the plane ``y = water.depth``). The paper writes eq. 1 with
the surface in (x, y) and the height as the third row; here it reads, for rest position
``(x, z)`` on the plane and time ``t``::

    theta_i = w_i (D_i.x x + D_i.z z) + phi_i t
    P(x, z, t) = ( x + sum_i Q_i A_i D_i.x cos(theta_i),
                       sum_i A_i sin(theta_i),
                   z + sum_i Q_i A_i D_i.z cos(theta_i) )

with, per wave ``i``:

* ``D_i`` the unit direction of travel in the (x, z) plane,
* ``w_i = 2 pi / lambda_i`` the wavenumber in rad/m (the paper calls ``w`` "wavelength" and GPU
  Gems 1 ch. 1 calls it "frequency"; it is derived from :attr:`Wave.wavelength`),
* ``A_i`` the amplitude in metres, ``Q_i`` the steepness ("sharpness") in [0, 1],
* ``phi_i = speed_i * w_i`` in rad/s (the paper calls ``phi`` the "period"): with this choice a
  crest moves along ``D_i`` at the phase speed :attr:`Wave.speed` in m/s, because ``theta`` is
  constant on ``D.(x, z) = const - speed * t``.

Wave generation follows §3.2: ``count`` (10) waves with roughly equal parameters and slight seeded
random variation, a direction offset drawn uniformly in [-180°, 180°], and the actual direction
``offset * alignment + direction`` (degrees), then the global multipliers of
:class:`uwmr.scene.WaterParams`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..scene import WaterParams

__all__ = [
    "Wave",
    "make_waves",
    "displace",
    "height_field",
    "single_wave_height",
    "GRAVITY",
    "BASE_WAVELENGTH",
    "BASE_AMPLITUDE",
    "BASE_STEEPNESS",
    "VARIATION",
]

#: Standard gravity (m/s²) of the deep-water dispersion relation ``omega² = g k``.
GRAVITY = 9.81
#: Base wavelength (m) of every wave before variation and the global multiplier: a few waves
#: per 8 m tile, short enough for the 90 % tiling to be seamless (§3.2: "as long as the
#: wavelengths are not too large compared to the size of the texture").
BASE_WAVELENGTH = 2.5
#: Base amplitude (m): gentle swell as seen from a few metres below.
BASE_AMPLITUDE = 0.03
#: Base steepness Q (GPU Gems 1 ch. 1: 0 gives sine waves, larger values sharper crests).
BASE_STEEPNESS = 0.5
#: Each base value is multiplied by ``uniform(1 - VARIATION, 1 + VARIATION)`` per wave.
VARIATION = 0.2


@dataclass(frozen=True)
class Wave:
    """One Gerstner wave, after the global multipliers.

    Attributes
    ----------
    direction : tuple of float
        Unit 2-vector ``(D.x, D.z)`` of the direction of travel, components along world x and z.
    wavelength : float
        Crest-to-crest distance in metres; the wavenumber is ``w = 2 pi / wavelength``.
    amplitude : float
        Crest height above the mean surface in metres.
    steepness : float
        Q in [0, 1]; the horizontal displacement is ``Q A D cos(theta)``.
    speed : float
        Phase speed in m/s; eq. 1's ``phi = speed * w`` in rad/s.
    """

    direction: tuple[float, float]
    wavelength: float
    amplitude: float
    steepness: float
    speed: float

    @property
    def wavenumber(self) -> float:
        """``w = 2 pi / wavelength`` in rad/m."""
        return 2.0 * math.pi / self.wavelength

    @property
    def phi(self) -> float:
        """Eq. 1's ``phi = speed * w`` in rad/s."""
        return self.speed * self.wavenumber


def make_waves(params: WaterParams | None = None, count: int = 10) -> list[Wave]:
    """Generate the seeded wave set of §3.2 with the global multipliers of ``params`` applied.

    Per wave ``i`` (all random draws come from ``numpy.random.default_rng(params.seed)``, in a
    fixed order that does not depend on any other parameter, so moving a slider never reshuffles
    the waves):

    * ``lambda_i = BASE_WAVELENGTH * u_i1 * params.wavelength``,
    * ``A_i = BASE_AMPLITUDE * u_i2 * params.amplitude``,
    * ``Q_i = min(BASE_STEEPNESS * u_i3 * params.steepness, 1, 1 / (w_i A_i count))``,
    * ``speed_i = sqrt(g / w_i) * params.speed`` (deep-water dispersion ``omega = sqrt(g w)``,
      so ``phi_i = speed_i w_i = sqrt(g w_i)`` at ``params.speed = 1``; the speed varies between
      waves only through their wavelengths, which keeps the dispersion relation exact),
    * angle ``a_i = offset_i * params.alignment + params.direction`` in degrees with
      ``offset_i ~ uniform(-180, 180)``, and ``D_i = (cos a_i, sin a_i)`` in (x, z),

    where ``u_ij ~ uniform(0.8, 1.2)``.

    The steepness clamp ``Q_i w_i A_i count <= 1`` guarantees ``sum_i Q_i w_i A_i <= 1``, the
    condition under which the Gerstner surface never folds over itself into loops (GPU Gems 1
    ch. 1, "Q_i = Q / (w_i A_i numWaves)"); it only bites for large amplitude or steepness
    multipliers (the defaults give ``Q w A count`` of about 0.4).

    Alignment follows the paper's formula literally: ``alignment = 0`` multiplies every offset by
    zero, so all waves travel along ``direction``; ``alignment = 1`` keeps the full random
    offsets (waves from all directions).

    Parameters
    ----------
    params : uwmr.scene.WaterParams, optional
        Water section of the scene (``seed``, ``amplitude``, ``wavelength``, ``steepness``,
        ``speed``, ``direction``, ``alignment``); defaults to ``WaterParams()``.
    count : int
        Number of waves (10 in the paper).

    Returns
    -------
    list of Wave
    """
    if params is None:
        params = WaterParams()
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise ParameterError(f"wave count must be a positive integer, got {count!r}")
    count = int(count)
    for name in ("amplitude", "wavelength", "steepness", "speed", "direction", "alignment"):
        v = getattr(params, name)
        if not isinstance(v, (int, float, np.number)) or not math.isfinite(v):
            raise ParameterError(f"water.{name} must be a finite number, got {v!r}")
    if params.wavelength <= 0:
        raise ParameterError(f"water.wavelength must be > 0, got {params.wavelength!r}")
    for name in ("amplitude", "steepness", "speed"):
        if getattr(params, name) < 0:
            raise ParameterError(f"water.{name} must be >= 0, got {getattr(params, name)!r}")

    rng = np.random.default_rng(int(params.seed))
    factors = rng.uniform(1.0 - VARIATION, 1.0 + VARIATION, size=(count, 3))
    offsets = rng.uniform(-180.0, 180.0, size=count)

    waves = []
    for i in range(count):
        wavelength = BASE_WAVELENGTH * factors[i, 0] * params.wavelength
        amplitude = BASE_AMPLITUDE * factors[i, 1] * params.amplitude
        w = 2.0 * math.pi / wavelength
        q = min(BASE_STEEPNESS * factors[i, 2] * params.steepness, 1.0)
        wa = w * amplitude * count
        if wa > 0.0:
            q = min(q, 1.0 / wa)  # no loops: sum Q w A <= 1 (GPU Gems 1 ch. 1)
        speed = math.sqrt(GRAVITY / w) * params.speed
        angle = math.radians(offsets[i] * params.alignment + params.direction)
        waves.append(Wave(direction=(math.cos(angle), math.sin(angle)), wavelength=float(wavelength),
                          amplitude=float(amplitude), steepness=float(q), speed=float(speed)))
    return waves


def _arrays(waves) -> tuple[np.ndarray, ...]:
    waves = list(waves)
    if not waves or not all(isinstance(wv, Wave) for wv in waves):
        raise ParameterError("waves must be a non-empty list of Wave (see make_waves)")
    dx = np.array([wv.direction[0] for wv in waves], dtype=np.float64)
    dz = np.array([wv.direction[1] for wv in waves], dtype=np.float64)
    n = np.hypot(dx, dz)
    if np.any(n == 0) or not np.all(np.isfinite(n)):
        raise ParameterError("every wave direction must be a finite non-zero 2-vector")
    lam = np.array([wv.wavelength for wv in waves], dtype=np.float64)
    if np.any(~np.isfinite(lam) | (lam <= 0)):
        raise ParameterError("every wavelength must be finite and > 0")
    w = 2.0 * np.pi / lam
    a = np.array([wv.amplitude for wv in waves], dtype=np.float64)
    q = np.array([wv.steepness for wv in waves], dtype=np.float64)
    phi = np.array([wv.speed for wv in waves], dtype=np.float64) * w
    return dx / n, dz / n, w, a, q, phi


def _horizontal(arr, x, z, t):
    """Horizontal Gerstner displacement (the x and z rows of eq. 1 without the rest position)."""
    dx, dz, w, a, q, phi = arr
    ox = np.zeros(np.broadcast(x, z, t).shape)
    oz = np.zeros_like(ox)
    for i in range(len(w)):
        c = np.cos(w[i] * (dx[i] * x + dz[i] * z) + phi[i] * t)
        qa = q[i] * a[i]
        ox += qa * dx[i] * c
        oz += qa * dz[i] * c
    return ox, oz


def _evaluate(arr, x, z, t, normal_model):
    dx, dz, w, a, q, phi = arr
    shape = np.broadcast(x, z, t).shape
    px = np.zeros(shape)
    py = np.zeros(shape)
    pz = np.zeros(shape)
    # Sums of the analytic derivatives (GPU Gems 1 ch. 1, eqs. 10-11, written for x, z):
    # dP/dx = (1 - sa, ex, -sb), dP/dz = (-sb, ez, 1 - sc).
    sa = np.zeros(shape)
    sb = np.zeros(shape)
    sc = np.zeros(shape)
    ex = np.zeros(shape)
    ez = np.zeros(shape)
    for i in range(len(w)):
        theta = w[i] * (dx[i] * x + dz[i] * z) + phi[i] * t
        c = np.cos(theta)
        s = np.sin(theta)
        qa = q[i] * a[i]
        px += qa * dx[i] * c
        pz += qa * dz[i] * c
        py += a[i] * s
        wa = w[i] * a[i]
        qwas = q[i] * wa * s
        sa += qwas * dx[i] * dx[i]
        sb += qwas * dx[i] * dz[i]
        sc += qwas * dz[i] * dz[i]
        ex += wa * dx[i] * c
        ez += wa * dz[i] * c
    pos = np.stack([x + px, py, z + pz], axis=-1)
    if normal_model == "exact":
        # N = dP/dz x dP/dx (points +y for a flat surface); its y component is
        # det(I - M) with M = sum Q w A sin(theta) D D^T, >= 0 whenever sum Q w A <= 1.
        n = np.stack([-ex + sc * ex - sb * ez,
                      (1.0 - sa) * (1.0 - sc) - sb * sb,
                      -ez + sa * ez - sb * ex], axis=-1)
    else:
        # GPU Gems 1 ch. 1 eq. 12: the cross product with the products of sums dropped; exact
        # for a single wave, first-order accurate for a sum of waves.
        n = np.stack([-ex, 1.0 - (sa + sc), -ez], axis=-1)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    n = n / np.where(length > 0, length, 1.0)
    n[..., 1] = np.where(length[..., 0] > 0, n[..., 1], 1.0)  # a cusp: report straight up
    return pos, n


def displace(waves, x, z, t: float = 0.0, normal_model: str = "exact"):
    """Displaced surface points and unit normals of the Gerstner waves (eq. 1).

    Parameters
    ----------
    waves : sequence of Wave
        From :func:`make_waves`.
    x, z : array_like
        Rest positions on the surface plane (world x and z, metres); broadcast together.
    t : float or array_like
        Time in seconds; an array broadcasts with ``x`` and ``z``.
    normal_model : {"exact", "gpugems"}
        ``"exact"`` (default): the normalised cross product ``dP/dz x dP/dx`` of the analytic
        tangents of eq. 1 (GPU Gems 1 ch. 1, eqs. 10-11), the true normal of the displaced
        surface. ``"gpugems"``: GPU Gems 1 ch. 1 eq. 12,
        ``N = (-sum D.x w A C, 1 - sum Q w A S, -sum D.z w A C)`` with ``C = cos(theta)``,
        ``S = sin(theta)``, which drops the products of sums; identical for one wave and
        first-order accurate for several (what a cheap shader computes).

    Returns
    -------
    positions : numpy.ndarray
        ``(..., 3)`` ``float64`` displaced points ``(x', height, z')``; ``height`` is relative to
        the mean surface (add ``water.depth`` for world y).
    normals : numpy.ndarray
        ``(..., 3)`` ``float64`` unit normals pointing up (+y), evaluated at the same rest
        positions.
    """
    if normal_model not in ("exact", "gpugems"):
        raise ParameterError(f"normal_model must be 'exact' or 'gpugems', got {normal_model!r}")
    arr = _arrays(waves)
    x = np.asarray(x, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    return _evaluate(arr, x, z, t, normal_model)


def single_wave_height(x, z, t, A, w, phi, D):
    """Height of one wave, eq. 1's third row written out by hand: ``A sin(w D.(x, z) + phi t)``.

    A test oracle for :func:`displace`; it does not use :class:`Wave`.

    Parameters
    ----------
    x, z : array_like
        Rest positions (m).
    t : float
        Time (s).
    A : float
        Amplitude (m).
    w : float
        Wavenumber ``2 pi / wavelength`` (rad/m).
    phi : float
        Eq. 1's ``phi`` in rad/s (``speed * w``).
    D : sequence of float
        Direction ``(D.x, D.z)``.

    Returns
    -------
    numpy.ndarray
        Height in metres, ``float64``.
    """
    x = np.asarray(x, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    return A * np.sin(w * (D[0] * x + D[1] * z) + phi * t)


def _rest_positions(arr, xw, zw, t, tol, max_iter=200):
    """Invert the horizontal displacement: rest (x, z) whose displaced point lies above (xw, zw).

    Fixed-point iteration ``x <- xw - dx(x)``: a contraction with factor at most
    ``sum Q w A <= 1`` (the no-loop clamp of :func:`make_waves`), a few steps for normal waves.
    """
    x, z = xw.copy(), zw.copy()
    for _ in range(max_iter):
        ox, oz = _horizontal(arr, x, z, t)
        xn, zn = xw - ox, zw - oz
        err = max(float(np.max(np.abs(xn - x))), float(np.max(np.abs(zn - z))))
        x, z = xn, zn
        if err < tol:
            break
    return x, z


def _crossfade(a: np.ndarray, res: int, band: int, axis: int) -> np.ndarray:
    """Wrap the ``band`` samples past ``res`` onto the first ``band`` ones with a linear weight."""
    a = np.moveaxis(a, axis, 0)
    out = a[:res].copy()
    if band:
        alpha = (np.arange(band, dtype=np.float64) / band).reshape((band,) + (1,) * (a.ndim - 1))
        out[:band] = (1.0 - alpha) * a[res:res + band] + alpha * a[:band]
    return np.moveaxis(out, 0, axis)


def height_field(waves, size_m: float, resolution: int, t: float = 0.0, tile_fraction: float = 0.9,
                 sampling: str = "world", normal_model: str = "exact"):
    """Seamlessly tiling height and normal texture of the water surface (§3.2, ARCHITECTURE item 3).

    Tiling (the paper: "up-scaling the texture to only use 90 % of the pixels. The unused pixels
    are wrapped to the opposite side of the texture and blended using linear interpolation"),
    precisely, with ``L = size_m``, ``N = resolution``, texel spacing ``h = L / N`` and
    ``B = round(N (1 / tile_fraction - 1))`` band texels (57 for N = 512, 7 for N = 64):

    1. The raw field ``R`` is sampled at texel centres ``(k + 0.5) h`` for ``k = 0 .. N + B - 1``
       along x and z: a span of ``L / tile_fraction``, of which the texture keeps the first
       ``N`` texels (the first 90 %).
    2. Along x, texels ``i < B`` become ``(1 - a_i) R[i + N] + a_i R[i]`` with ``a_i = i / B``:
       the unused 10 % band past the tile is wrapped onto its start and cross-faded linearly;
       texels ``i >= B`` are ``R[i]`` unchanged. Then the same is done along z.

    Texel 0 then equals the raw sample that follows texel ``N - 1``, so the step across the wrap
    seam is an ordinary neighbour step and the texture repeats with period ``L`` without a seam
    (non-periodic in content, seamless in value, as the paper says). Blending lowers the
    contrast inside the band a little (two uncorrelated fields mixed half-half in its middle).
    Normals are cross-faded the same way and renormalised. ``tile_fraction = 1`` gives the raw,
    untiled field.

    Parameters
    ----------
    waves : sequence of Wave
        From :func:`make_waves`.
    size_m : float
        World size ``L`` of one tile (``water.tile_size``); texel ``[j, i]`` is at world
        ``x = (i + 0.5) L / N``, ``z = (j + 0.5) L / N`` (rows follow z, columns follow x).
    resolution : int
        Texture size ``N`` (square).
    t : float
        Time in seconds.
    tile_fraction : float
        Share of the computed span that the texture keeps, in [0.5, 1] (0.9 in the paper).
    sampling : {"world", "rest"}
        ``"world"`` (default): the height of the displaced surface directly above each texel's
        world position, what rasterising the displaced plane from above gives (the rest position
        is found by inverting eq. 1's horizontal displacement). ``"rest"``: the height of the
        surface point whose rest position is the texel (cheaper; differs only when Q > 0).
    normal_model : {"exact", "gpugems"}
        See :func:`displace`.

    Returns
    -------
    height : numpy.ndarray
        ``(N, N)`` ``float32`` height above the mean surface (m).
    normal : numpy.ndarray
        ``(N, N, 3)`` ``float32`` unit normals (world x, y, z), pointing up.
    """
    try:
        size = float(size_m)
    except (TypeError, ValueError):
        raise ParameterError(f"size_m must be a number, got {size_m!r}") from None
    if not math.isfinite(size) or size <= 0:
        raise ParameterError(f"size_m must be finite and > 0, got {size_m!r}")
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) or resolution < 2:
        raise ParameterError(f"resolution must be an integer >= 2, got {resolution!r}")
    if not isinstance(tile_fraction, (int, float, np.number)) or not 0.5 <= tile_fraction <= 1.0:
        raise ParameterError(f"tile_fraction must be in [0.5, 1], got {tile_fraction!r}")
    if sampling not in ("world", "rest"):
        raise ParameterError(f"sampling must be 'world' or 'rest', got {sampling!r}")
    if normal_model not in ("exact", "gpugems"):
        raise ParameterError(f"normal_model must be 'exact' or 'gpugems', got {normal_model!r}")
    arr = _arrays(waves)
    res = int(resolution)
    band = min(int(round(res * (1.0 / float(tile_fraction) - 1.0))), res - 1)
    h = size / res
    c = (np.arange(res + band, dtype=np.float64) + 0.5) * h
    xw, zw = np.meshgrid(c, c, indexing="xy")  # [j, i]: x along columns, z along rows
    t = float(t)
    if sampling == "world":
        x, z = _rest_positions(arr, xw, zw, t, tol=1e-7 * h)
    else:
        x, z = xw, zw
    pos, nrm = _evaluate(arr, x, z, t, normal_model)
    height = pos[..., 1]
    # §3.2 tiling: wrap and blend the unused band, first along x (columns), then along z (rows).
    height = _crossfade(_crossfade(height, res, band, axis=1), res, band, axis=0)
    nrm = _crossfade(_crossfade(nrm, res, band, axis=1), res, band, axis=0)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    return height.astype(np.float32), nrm.astype(np.float32)
