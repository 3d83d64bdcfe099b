r"""The footage's grain and blur, estimated from a frame, so the virtual objects can match the camera.

Compositing practice and MR research (Klein & Murray, *Simulating low-cost cameras for augmented
reality compositing*, IEEE TVCG 16(3), 2010; Fischer et al., *Stylized augmented reality*, 2005)
degrade the rendered layer like the camera: blur it like the lens and add the sensor's noise. The
paper's participants named that difference ("camera artifacts") as what still gave the objects away.
This module measures both on the source frame, at the source's resolution, in 8-bit code values.

Noise level function (NLF)
--------------------------
The high-pass residual of Immerkær (*Fast noise variance estimation*, CVIU 64(2), 1996): the image
convolved with ``M = [[1,-2,1],[-2,4,-2],[1,-2,1]] / 6``, which cancels constants, ramps and
bilinear shading and keeps white noise of standard deviation σ at σ. The frame is cut into 8×8
blocks; a block's *structure* is the energy of the Laplacian of the Gaussian-smoothed luma (σ 1.5
px: texture and edges respond, the noise barely does, so choosing by it does not pick the blocks
whose noise happened to be low), and its *level* per channel the mean of the channel. Per channel
and per brightness bin (``NLF_BINS`` bins of 0-255) the least structured quarter of the blocks
(at least ``MIN_BLOCKS``) are the flat regions, and σ is the median over those blocks of
each block's ``sqrt(π/2) · mean|r|`` (Immerkær's estimator per block, robust across blocks: a block
that holds an edge after all is an outlier the median ignores; a per-pixel MAD reads 0 on
compressed video, whose flat regions have mostly zero residuals). Blocks with a clipped pixel (≤ 1 or ≥ 254) are left out. The channels'
correlation (grain that is mostly luma, as compressed video's) is the Gnanadesikan–Kettenring
robust estimate ``(s(u+v)² − s(u−v)²) / (s(u+v)² + s(u−v)²)`` over the flat blocks' residuals
normalised by their σ (s the MAD scale). Luma (``Y = 0.299 R + 0.587 G + 0.114 B``) gets an NLF of
its own, for reports.

Blur
----
The slanted-edge idea of ISO 12233 (Burns, *Slanted-edge MTF for digital camera and scanner
analysis*, PICS 2000), local and automatic: at strong, straight edge points (non-maximum of the
smoothed gradient, a coherent structure tensor, one per 8×8 cell) the pixels of an 11×7 window
across and along the edge are placed by their signed distance to the edge line; their values are
fitted (Gauss–Newton) with a Gaussian-blurred step ``a + b Φ((d − δ0 − δ1 t) / σ)`` (``δ1`` takes
up the error of the edge's direction). Pixels at many sub-pixel distances make the fit exact for a
Gaussian PSF even at σ = 0.5 px. Fits that converge with a residual close to the noise and a
contrast well above it are kept; each half of the frame (top, bottom) gets their median σ.
Evidence decides which half's σ is the frame's: a half *has evidence* when at least ``MIN_EDGES``
edges passed the fit (whose residual and contrast already say the fit is good) and their median is
known to ``EVIDENCE_SE`` (the standard error of a median, 1.2533 · 1.4826 · MAD / √n, relative to
it). When both halves have evidence the sharper one is kept: no edge can be sharper than the
camera's blur, while soft content (clouds, haze, light shafts) only ever widens edges, so a few
edges that agree on a small σ outweigh many soft ones. When one half has evidence, that one; when
neither, the half with more edges. On the coral photo's top eye the reef below reads 0.57 px from 5
edges that agree to ±11 %, the cave's rim against the hazy water above 2.25 px from 304: the reef's
σ is kept. Rendered both ways, fish blurred by 2.25 px are plainly softer than the reef beside
them, and fish at 0.57 px match it (issue 27's note).
(Within a half the plain median, not that of the sharper
edges: the sharper half of the fits read 0.44 for 0.5 px on the generated footage, their scatter
making the sharp tail.)

Limits: compressed video has little high-frequency grain in flat regions (its σ there is what the
estimate reads), a bin of brightness with few flat blocks is noisy, and a half of the frame needs
a few clean, straight edges for its blur.
"""

from __future__ import annotations

import copy
import hashlib
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import ndimage
from scipy.special import ndtr

#: Brightness bins of the noise level function (8-bit code values 0-255).
NLF_BINS = 8
#: Fewest flat blocks a bin needs for an estimate.
MIN_BLOCKS = 12
#: Fewest fitted edges a half of the frame needs to have evidence ...
MIN_EDGES = 3
#: ... with the standard error of their median σ at most this fraction of it.
EVIDENCE_SE = 0.15
BLOCK = 8
#: Immerkær's mask, normalised so that white noise of σ gives a residual of σ.
IMMERKAER = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], float) / 6.0
LUMA = np.array([0.299, 0.587, 0.114])
#: The estimate reads at most this many pixels: tiles spread over a large frame (cheap on 4K).
MAX_PIXELS = 1_000_000
TILE = 256


@dataclass
class CameraEstimate:
    """The footage's grain and blur (:func:`estimate_camera`).

    ``levels`` are the bin centres (8-bit code values); ``sigma`` (bins, 3) the noise σ of R, G, B
    there and ``sigma_luma`` (bins,) of luma, in code values (NaN where no flat region had that
    brightness: :meth:`noise_at` interpolates and holds the ends); ``correlation`` the channels'
    3×3 noise correlation; ``blur_top`` / ``blur_bottom`` / ``blur`` the equivalent Gaussian σ
    in source pixels of the top half, the bottom half and all of it (NaN: no edge found);
    ``edges`` the edges fitted per half; ``blur_from`` which half's σ ``blur`` is (``"top"``,
    ``"bottom"``, ``"all"`` or ``"none"``) and ``blur_why`` why, in words; ``size`` the frame's
    (width, height); ``blur_xy`` the σ along the frame's x and y apart (source px; both ``blur``
    unless the edges across x and across y differ by more than :data:`ANISOTROPY` — a squeezed eye
    is blurred differently along each).
    """

    levels: list
    sigma: list
    sigma_luma: list
    correlation: list
    blur: float
    blur_top: float
    blur_bottom: float
    edges: list = field(default_factory=lambda: [0, 0])
    size: tuple = (0, 0)
    blur_from: str = "none"
    blur_why: str = ""
    blur_xy: tuple = (float("nan"), float("nan"))

    def noise_at(self, level, channel: int | None = None) -> np.ndarray:
        """σ (code values) at brightness ``level`` (code values) of ``channel`` (0-2), or of luma."""
        s = np.asarray(self.sigma_luma if channel is None else np.asarray(self.sigma)[:, channel], float)
        ok = np.isfinite(s)
        if not ok.any():
            return np.zeros_like(np.asarray(level, float))
        return np.interp(level, np.asarray(self.levels)[ok], s[ok])

    def nlf_table(self) -> np.ndarray:
        """(bins, 3) σ of R, G, B at :attr:`levels` with the gaps filled (what the shader reads)."""
        return np.stack([self.noise_at(self.levels, c) for c in range(3)], axis=1)

    def to_dict(self) -> dict:
        d = asdict(self)
        return _json_safe(d)


def _json_safe(v):
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_json_safe(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return None if not np.isfinite(v) else round(float(v), 4)
    if isinstance(v, np.integer):
        return int(v)
    return v


def code_values(image: np.ndarray) -> np.ndarray:
    """(h, w, 3) float32 in 8-bit code values: uint8 as it is, float linear encoded to sRGB × 255."""
    img = np.asarray(image)[..., :3]
    if img.dtype == np.uint8:
        return img.astype(np.float32)
    from .color import linear_to_srgb
    return (np.clip(linear_to_srgb(np.clip(img, 0.0, 1.0)), 0, 1) * 255.0).astype(np.float32)


def _tiles(h: int, w: int) -> list:
    """Slices of tiles spread evenly over an h × w frame holding at most :data:`MAX_PIXELS`."""
    if h * w <= MAX_PIXELS:
        return [(slice(0, h), slice(0, w))]
    n = max(1, MAX_PIXELS // (TILE * TILE))
    ny = max(1, int(round(np.sqrt(n * h / w))))
    nx = max(1, n // ny)
    ys = np.linspace(0, h - TILE, ny).astype(int)
    xs = np.linspace(0, w - TILE, nx).astype(int)
    return [(slice(y, y + TILE), slice(x, x + TILE)) for y in ys for x in xs]


def _blocks(a: np.ndarray) -> np.ndarray:
    """(h, w, ...) -> (blocks, BLOCK*BLOCK, ...) non-overlapping 8×8 blocks (the rest dropped)."""
    h, w = a.shape[0] // BLOCK * BLOCK, a.shape[1] // BLOCK * BLOCK
    a = a[:h, :w]
    b = a.reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, *a.shape[2:]).swapaxes(1, 2)
    return b.reshape((h // BLOCK) * (w // BLOCK), BLOCK * BLOCK, *a.shape[2:])


def _mad(x: np.ndarray, axis=None) -> np.ndarray:
    return 1.4826 * np.median(np.abs(x), axis=axis)


def _block_sigma(r: np.ndarray) -> np.ndarray:
    """Immerkær's σ of each block's residuals, ``sqrt(π/2) · mean|r|`` (continuous on quantised
    video, where most residuals of a compressed flat region are exactly 0 and a MAD reads 0)."""
    return np.sqrt(np.pi / 2) * np.mean(np.abs(r), axis=1)


def _noise_samples(img: np.ndarray):
    """Per block of one tile: residuals (n, 64, 4: R, G, B, Y), levels (n, 4), structure (n,),
    clipped (n, 4)."""
    y = img @ LUMA
    chans = np.concatenate([img, y[..., None]], axis=2)
    res = np.stack([ndimage.convolve(chans[..., c], IMMERKAER, mode="reflect") for c in range(4)], axis=2)
    log = ndimage.gaussian_laplace(y, 1.5)
    # The residual's border rows see the reflection: drop them.
    sl = (slice(1, -1), slice(1, -1))
    r, c, s = _blocks(res[sl]), _blocks(chans[sl]), _blocks(log[sl] ** 2)
    clipped = (c.min(axis=1) <= 1.0) | (c.max(axis=1) >= 254.0)
    return r, c.mean(axis=1), s.mean(axis=1), clipped


def estimate_noise(img: np.ndarray, bins: int = NLF_BINS):
    """The noise level function of an (h, w, 3) code-value image: (levels, sigma (bins, 3),
    sigma_luma (bins,), correlation (3, 3)); see the module's docstring."""
    parts = [_noise_samples(img[ys, xs]) for ys, xs in _tiles(*img.shape[:2])]
    r = np.concatenate([p[0] for p in parts])
    lev = np.concatenate([p[1] for p in parts])
    struct = np.concatenate([p[2] for p in parts])
    clipped = np.concatenate([p[3] for p in parts])
    edges = np.linspace(0.0, 256.0, bins + 1)
    levels = 0.5 * (edges[:-1] + edges[1:])
    sigma = np.full((bins, 4), np.nan)
    chosen = np.zeros((len(r), 4), bool)
    for ch in range(4):
        b = np.clip(np.digitize(lev[:, ch], edges) - 1, 0, bins - 1)
        for k in range(bins):
            idx = np.flatnonzero((b == k) & ~clipped[:, ch])
            if len(idx) < MIN_BLOCKS:
                continue
            keep = idx[np.argsort(struct[idx])[:max(MIN_BLOCKS, len(idx) // 4)]]
            sigma[k, ch] = np.median(_block_sigma(r[keep, :, ch]))
            chosen[keep, ch] = True
    corr = np.eye(3)
    # Correlation over the blocks flat in every channel, residuals normalised by their bin's σ.
    flat = chosen[:, :3].all(axis=1)
    if flat.sum() >= MIN_BLOCKS:
        u = np.empty((int(flat.sum()), BLOCK * BLOCK, 3))
        for ch in range(3):
            b = np.clip(np.digitize(lev[flat, ch], edges) - 1, 0, bins - 1)
            u[..., ch] = r[flat, :, ch] / np.maximum(sigma[b, ch], 1e-6)[:, None]
        for i in range(3):
            for j in range(i + 1, 3):
                sp, sm = _mad(u[..., i] + u[..., j]) ** 2, _mad(u[..., i] - u[..., j]) ** 2
                corr[i, j] = corr[j, i] = (sp - sm) / max(sp + sm, 1e-12)
    return levels, sigma[:, :3], sigma[:, 3], corr


# -- blur ---------------------------------------------------------------------------------------
HALF_ACROSS, HALF_ALONG = 5, 3


def _edge_points(y: np.ndarray, noise: float, max_points: int):
    """Strong straight edge points of luma ``y``: (rows, cols, normal (n, 2) as (ny, nx))."""
    gy = ndimage.gaussian_filter(y, 1.0, order=(1, 0))
    gx = ndimage.gaussian_filter(y, 1.0, order=(0, 1))
    mag = np.hypot(gx, gy)
    # Structure tensor at a wider scale: the edge's direction, and how straight it is (coherence).
    jxx = ndimage.gaussian_filter(gx * gx, 2.0)
    jyy = ndimage.gaussian_filter(gy * gy, 2.0)
    jxy = ndimage.gaussian_filter(gx * gy, 2.0)
    tr = jxx + jyy
    disc = np.sqrt((jxx - jyy) ** 2 + 4 * jxy ** 2)
    coherence = disc / np.maximum(tr, 1e-12)
    # Non-maximum suppression along the gradient, quantised to 4 directions.
    ang = (np.round(np.arctan2(gy, gx) / (np.pi / 4)) % 4).astype(int)
    offs = [(0, 1), (1, 1), (1, 0), (1, -1)]
    nms = np.zeros_like(mag, bool)
    for k, (dy, dx) in enumerate(offs):
        a = np.roll(mag, (dy, dx), axis=(0, 1))
        b = np.roll(mag, (-dy, -dx), axis=(0, 1))
        nms |= (ang == k) & (mag >= a) & (mag > b)
    # A gradient of a step of contrast C blurred to ~1 px is ~0.3 C: ask for C above ~12 σ noise.
    strong = nms & (mag > max(1.5 * noise, 3.0)) & (coherence > 0.85)
    m = HALF_ACROSS + 2
    strong[:m], strong[-m:], strong[:, :m], strong[:, -m:] = False, False, False, False
    # One point per 8×8 cell (its strongest), so long edges do not dominate.
    score = np.where(strong, mag, 0.0)
    cells = _blocks(score)
    best = cells.argmax(axis=1)
    ok = cells.max(axis=1) > 0
    nbx = y.shape[1] // BLOCK
    cell = np.flatnonzero(ok)
    by, bx = cell // nbx, cell % nbx
    rows = by * BLOCK + best[cell] // BLOCK
    cols = bx * BLOCK + best[cell] % BLOCK
    if len(rows) > max_points:
        pick = np.linspace(0, len(rows) - 1, max_points).astype(int)
        rows, cols = rows[pick], cols[pick]
    # The normal: the structure tensor's leading eigenvector (sign from the gradient).
    th = 0.5 * np.arctan2(2 * jxy[rows, cols], jxx[rows, cols] - jyy[rows, cols])
    nx, ny = np.cos(th), np.sin(th)
    sgn = np.sign(nx * gx[rows, cols] + ny * gy[rows, cols])
    sgn[sgn == 0] = 1
    return rows, cols, np.stack([ny * sgn, nx * sgn], axis=1)


def _fit_edges(y: np.ndarray, rows, cols, normal, noise: float, iters: int = 10):
    """Gauss–Newton fit of ``a + b Φ((d − δ0 − δ1 t)/σ)`` per edge point; (sigma, ok) arrays."""
    r = np.arange(-HALF_ACROSS, HALF_ACROSS + 1)
    oy, ox = np.meshgrid(r, r, indexing="ij")
    oy, ox = oy.ravel().astype(float), ox.ravel().astype(float)
    ny, nx = normal[:, :1], normal[:, 1:]
    d = oy[None] * ny + ox[None] * nx               # across the edge
    t = -oy[None] * nx + ox[None] * ny              # along it
    mask = (np.abs(d) <= HALF_ACROSS) & (np.abs(t) <= HALF_ALONG)
    v = y[rows[:, None] + oy.astype(int)[None], cols[:, None] + ox.astype(int)[None]]
    w = mask.astype(float)
    lo = np.sum(v * w * (d < -1.5), 1) / np.maximum(np.sum(w * (d < -1.5), 1), 1)
    hi = np.sum(v * w * (d > 1.5), 1) / np.maximum(np.sum(w * (d > 1.5), 1), 1)
    p = np.stack([lo, hi - lo, np.zeros_like(lo), np.zeros_like(lo), np.ones_like(lo)], axis=1)
    lam = np.full(len(p), 1e-2)
    def residual(p):
        z = (d - p[:, 2:3] - p[:, 3:4] * t) / p[:, 4:5]
        return (p[:, :1] + p[:, 1:2] * ndtr(z) - v) * w, z
    res, z = residual(p)
    cost = np.sum(res ** 2, 1)
    for _ in range(iters):
        phi = np.exp(-0.5 * z ** 2) / np.sqrt(2 * np.pi)
        s = p[:, 4:5]
        J = np.stack([np.ones_like(z), ndtr(z), -p[:, 1:2] * phi / s, -p[:, 1:2] * phi * t / s,
                      -p[:, 1:2] * phi * z / s], axis=2) * w[..., None]
        Jt = J.transpose(0, 2, 1)
        A = Jt @ J
        g = (Jt @ res[..., None])[..., 0]
        A = A + lam[:, None, None] * (np.eye(5)[None] * np.maximum(np.einsum("nii->ni", A)[:, :, None], 1e-9))
        try:
            step = np.linalg.solve(A, -g[..., None])[..., 0]
        except np.linalg.LinAlgError:
            break
        q = p + step
        q[:, 4] = np.clip(q[:, 4], 0.15, 8.0)
        q[:, 2] = np.clip(q[:, 2], -3.0, 3.0)
        q[:, 3] = np.clip(q[:, 3], -0.5, 0.5)
        res_q, z_q = residual(q)
        cost_q = np.sum(res_q ** 2, 1)
        better = cost_q < cost
        p[better], res[better], z[better], cost[better] = q[better], res_q[better], z_q[better], cost_q[better]
        lam = np.where(better, lam * 0.3, lam * 10.0)
    n = w.sum(1)
    rms = np.sqrt(cost / np.maximum(n - 5, 1))
    contrast = np.abs(p[:, 1])
    ok = ((contrast > max(6.0 * noise, 8.0)) & (rms < 2.0 * max(noise, 0.5) + 0.03 * contrast)
          & (np.abs(p[:, 2]) < 1.5) & (p[:, 4] > 0.16) & (p[:, 4] < 7.9))
    return p[:, 4], ok, contrast


def _median(sig: np.ndarray) -> float:
    return float(np.median(sig)) if len(sig) else float("nan")


def _median_error(sig: np.ndarray) -> float:
    """Standard error of the median of ``sig`` (normal scatter from its MAD), relative to it."""
    m = _median(sig)
    if len(sig) < 2 or not m > 0:
        return float("inf")
    return 1.2533 * 1.4826 * float(np.median(np.abs(sig - m))) / np.sqrt(len(sig)) / m


def choose_half(sig_top: np.ndarray, sig_bottom: np.ndarray) -> tuple[str, str]:
    """Which half's median σ is the frame's blur, and why (module docstring: evidence decides)."""
    halves = {"top": np.asarray(sig_top, float), "bottom": np.asarray(sig_bottom, float)}
    def state(name):
        s = halves[name]
        if not len(s):
            return f"{name} half: no edge"
        return f"{name} half {_median(s):.2f} px from {len(s)} edges (±{100 * min(_median_error(s), 9.99):.0f} %)"
    have = [k for k, s in halves.items() if len(s) >= MIN_EDGES and _median_error(s) <= EVIDENCE_SE]
    if len(have) == 2:
        k = min(have, key=lambda k: _median(halves[k]))
        other = "bottom" if k == "top" else "top"
        return k, f"both halves have evidence; the sharper kept: {state(k)} over {state(other)}"
    if len(have) == 1:
        k = have[0]
        other = "bottom" if k == "top" else "top"
        return k, (f"only the {k} half has evidence ({MIN_EDGES}+ edges, median to "
                   f"{100 * EVIDENCE_SE:.0f} %): {state(k)}; {state(other)}")
    some = [k for k, s in halves.items() if len(s)]
    if some:
        k = max(some, key=lambda k: len(halves[k]))
        return k, f"neither half has evidence; the one with more edges: {state(k)}"
    return "none", "no edge fitted"


#: The blur along x and y is taken apart when their edges' σ differ by more than this factor (below
#: it, the difference is the estimate's own scatter: measured 0.95-1.03 on isotropic footage).
ANISOTROPY = 1.25
#: Fewest edges across x and across y each for their blur to be taken apart.
MIN_XY_EDGES = 12


def _blur_xy(blur: float, sig: np.ndarray, nx: np.ndarray) -> tuple:
    """(σ_x, σ_y): ``blur`` scaled by the ratio of the edges across x (|n_x| > 0.9) to those across
    y (|n_y| > 0.9), their geometric mean ``blur``; ``(blur, blur)`` when the ratio is within
    :data:`ANISOTROPY` or either side has fewer than :data:`MIN_XY_EDGES`."""
    across_x, across_y = sig[np.abs(nx) > 0.9], sig[np.abs(nx) < np.sqrt(1 - 0.81)]
    if min(len(across_x), len(across_y)) < MIN_XY_EDGES or not np.isfinite(blur):
        return blur, blur
    r = float(np.median(across_x) / np.median(across_y))
    if 1 / ANISOTROPY <= r <= ANISOTROPY:
        return blur, blur
    return blur * np.sqrt(r), blur / np.sqrt(r)


def estimate_blur(img: np.ndarray, noise: float = 1.0, max_points: int = 4000, xy: bool = False):
    """Equivalent Gaussian σ (source px) of an (h, w, 3) code-value image: (all, top, bottom,
    counts, which half, why), and with ``xy`` (σ_x, σ_y) after them (:func:`_blur_xy`)."""
    h = img.shape[0]
    sig_all, top_all, nx_all = [], [], []
    tiles = _tiles(*img.shape[:2])
    for ys, xs in tiles:
        y = img[ys, xs] @ LUMA
        rows, cols, nrm = _edge_points(y, noise, max(32, max_points // len(tiles)))
        if len(rows) == 0:
            continue
        sig, ok, _ = _fit_edges(y, rows, cols, nrm, noise)
        sig_all.append(sig[ok])
        top_all.append((rows[ok] + ys.start) < h / 2)
        nx_all.append(nrm[ok, 1])
    sig = np.concatenate(sig_all) if sig_all else np.zeros(0)
    top = np.concatenate(top_all) if top_all else np.zeros(0, bool)
    which, why = choose_half(sig[top], sig[~top])
    blur = {"top": _median(sig[top]), "bottom": _median(sig[~top])}.get(which, _median(sig))
    out = blur, _median(sig[top]), _median(sig[~top]), [int(top.sum()), int((~top).sum())], which, why
    return (*out, _blur_xy(blur, sig, np.concatenate(nx_all) if nx_all else np.zeros(0))) if xy else out


#: The last few estimates by the frame's content: a still (and every render, preview and chunk of
#: a scene over it) is estimated once per process, not once per renderer.
_ESTIMATES: dict = {}
_KEEP = 8


def estimate_camera(image: np.ndarray) -> CameraEstimate:
    """Grain and blur of one frame (uint8 sRGB or float linear, (h, w, 3 or 4)) at its resolution."""
    a = np.ascontiguousarray(image)
    key = (a.shape, a.dtype.str, hashlib.blake2b(a.data, digest_size=16).digest())
    if key not in _ESTIMATES:
        if len(_ESTIMATES) >= _KEEP:
            _ESTIMATES.pop(next(iter(_ESTIMATES)))
        _ESTIMATES[key] = _estimate(a)
    return copy.deepcopy(_ESTIMATES[key])


def _estimate(image: np.ndarray) -> CameraEstimate:
    img = code_values(image)
    levels, sigma, sigma_luma, corr = estimate_noise(img)
    ok = np.isfinite(sigma_luma)
    noise = float(np.median(sigma_luma[ok])) if ok.any() else 1.0
    blur, top, bottom, counts, which, why, blur_xy = estimate_blur(img, noise, xy=True)
    return CameraEstimate(levels=levels.tolist(), sigma=sigma.tolist(), sigma_luma=sigma_luma.tolist(),
                          correlation=corr.tolist(), blur=blur, blur_top=top, blur_bottom=bottom,
                          edges=counts, size=(img.shape[1], img.shape[0]), blur_from=which, blur_why=why,
                          blur_xy=tuple(map(float, blur_xy)))
