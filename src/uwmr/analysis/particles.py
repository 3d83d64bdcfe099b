r"""The footage's suspended particles (issue 26), measured from a few consecutive frames.

The paper's participants ranked the particles last of the four effects, and its authors suggest
"a system to detect particles in the video to then produce similar particles". This module is that
detector; :mod:`uwmr.render.particle_match` turns its numbers into virtual particles.

Input: ``K`` (≥ 3) frames of one equirect eye, with their times. Work is done on a *working eye* at
most :data:`WORK_WIDTH` pixels wide (block means by an integer factor: a 4K eye is halved, so a
particle keeps ≥ 1 px and every angle below is converted with the working eye's pixel size).

1. **Moving blobs.** ``Y_k`` the luma of frame ``k`` (8-bit code values), ``M`` the per-pixel
   temporal median over the ``K`` frames (a particle that moves by more than its size over the
   frames is not in it; static texture — reef, a bright speck on a rock, a still repeated — is),
   ``R_k = Y_k − M`` the temporal difference. Candidates are the local maxima (5×5) of ``R_k``
   smoothed by a Gaussian of σ :data:`SMOOTH_PX`, above ``max(MIN_CONTRAST, K_SIGMA σ_n)`` (σ_n the
   MAD noise of the smoothed ``R_k``), in the latitude band ``|θ| ≤ MAX_LATITUDE`` (the poles of an
   equirect eye are stretched, and hold the tripod and the sun).
2. **Shape.** In a window of radius :data:`WINDOW_PX` round each peak, the moments of
   ``L_k = Y_k − min_k Y_k`` (the per-pixel minimum over the frames: a moving particle leaves no
   trace in it, where the median keeps part of its path and pushed the first and last frames'
   centroids outwards) less the median of the window's rim (the minimum's noise offset), clipped
   at 0: the sum ``S``, the centroid, the variances ``σx², σy²`` (less the 1/12 px² of a pixel's
   footprint); ``contrast = S / (2π σx σy)`` (a Gaussian's peak above the local background,
   8-bit levels), the colour the same per channel, and ``diameter`` the FWHM ``2.3548 √(σx σy)``
   in degrees (σx scaled by ``cos θ``: equirect pixels are ``360/W · cos θ`` by ``180/H`` degrees).
3. **Tracks.** Between consecutive frames every pair of detections closer than
   :data:`MAX_SPEED` · Δt gives a displacement ``[right, up]`` (degrees, ``right = Δφ cos θ``); a
   common drift makes a peak among them (random pairs are spread evenly), its mode the frame pair's
   drift. Each detection is then linked to the nearest one at its position plus that drift, within
   :data:`LINK_PX` (greedy, each used once); chains of at least :data:`MIN_TRACK` frames are tracks.
   A track's velocity is the least-squares slope of its positions; ``drift`` the component-wise
   median over tracks (deg/s, relative to the camera), ``speed_spread`` the MAD spread of their
   speeds. Blobs that do not move the same way over three frames (noise, flicker) form no tracks.
4. **Spread.** Particles fill the water: the ~10° cells the tracks fall in must be at least
   :data:`MIN_SPREAD` of those as many random points fill (1.0 on the generated footage; the Bled
   Lake 360° video's leaves blowing against the sky and glints on the lake read 0.30–0.48 in four
   windows out of five, and are refused; a fifth, 28 tracks, reads 0.63 and passes: a false find).
5. **Density.** The detections linked along the drift over at least two frames, per inner frame,
   per 10° latitude band: their density per pixel corrected for blobs closer than the merge
   distance read as one (Poisson), over the band's solid angle ``Σ cos θ Δφ Δθ``
   (latitude-weighted): visible particles per steradian.

Fewer than :data:`MIN_TRACKS` tracks: "no particles found" (``found = False``), nothing invented.
The time of one estimate is bounded: the working eye's size, at most :data:`MAX_DETECTIONS` blobs a
frame (the strongest), ``K`` frames (docs/PERFORMANCE.md has the measured cost).
Limits: particles slower than about their own diameter over the ``K`` frames read as static; a
moving camera or moving caustics make "particles" of the texture; dense fields (spacing below
~3 diameters) merge blobs and read fewer (corrected for, up to ×2); blobs wider than about
3 working pixels FWHM read up to ~20 % narrow (the moments' window, :data:`WINDOW_PX`, truncates
them; 1.2° at 0.35°/px read 0.95°).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from .camera_match import LUMA, code_values

#: The working eye's largest width, px (a wider eye is reduced by an integer factor).
WORK_WIDTH = 2048
#: Latitude band searched, degrees either side of the horizon.
MAX_LATITUDE = 70.0
#: Gaussian σ (working px) of the smoothing before the peaks are found.
SMOOTH_PX = 0.8
#: Fewest 8-bit levels a blob must stand above the temporal median, and the noise multiple.
MIN_CONTRAST, K_SIGMA = 4.0, 5.0
#: Radius (working px) of the window a blob's moments are taken over.
WINDOW_PX = 4
#: Fastest drift looked for, degrees per second; a link's tolerance round the predicted place, px.
MAX_SPEED, LINK_PX = 60.0, 1.6
#: Shortest track (frames) and fewest tracks for "found".
MIN_TRACK, MIN_TRACKS = 3, 8
#: Fewest frames of an estimate; most blobs kept a frame (the strongest): bounds the time of one.
MIN_FRAMES = 3
MAX_DETECTIONS = 20000
#: Particles fill the water: the cells (about 10°) the tracks fall in must be at least this part of
#: what as many points spread at random would fill (moving leaves, glints, a boat cluster).
MIN_SPREAD = 0.5
FWHM = 2.0 * np.sqrt(2.0 * np.log(2.0))


@dataclass
class ParticleEstimate:
    """The footage's particles (:func:`estimate_particles`).

    ``density`` visible particles per steradian; ``diameter`` / ``diameter_spread`` their FWHM and
    its MAD spread, degrees; ``contrast`` luma above the local background and ``color`` [R, G, B]
    above it, 8-bit levels; ``background`` the mean [R, G, B] levels of the frames' per-pixel minimum at them (for the brightness
    a virtual speck must add); ``drift`` the median angular velocity [right, up] deg/s relative to
    the camera and ``speed_spread`` the spread of the tracks' speeds, deg/s; ``count`` the tracks,
    ``frames`` the frames read, ``size`` the working eye (w, h), ``seconds`` the time it took;
    ``reason`` why nothing was found. ``detections`` (not in :meth:`to_dict`): per frame, the
    tracked particles' ``(x, y, diameter px)`` in source pixels of the eye, for the debug view.
    """

    found: bool
    density: float = 0.0
    diameter: float = 0.0
    diameter_spread: float = 0.0
    contrast: float = 0.0
    color: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    background: list = field(default_factory=lambda: [0.0, 0.0, 0.0])
    drift: list = field(default_factory=lambda: [0.0, 0.0])
    speed_spread: float = 0.0
    count: int = 0
    frames: int = 0
    size: tuple = (0, 0)
    seconds: float = 0.0
    reason: str = ""
    detections: list = field(default_factory=list, repr=False)

    def to_dict(self) -> dict:
        d = asdict(self)
        d.pop("detections")
        return _rounded(d)

    def summary(self) -> str:
        """One line for the command line and the panel."""
        if not self.found:
            return f"no particles found ({self.reason})"
        return (f"{self.density:.1f} particles/sr, diameter {self.diameter:.2f}° (± {self.diameter_spread:.2f}), "
                f"contrast {self.contrast:.1f} levels, drift [{self.drift[0]:+.2f}, {self.drift[1]:+.2f}] °/s "
                f"(speed spread {self.speed_spread:.2f}), {self.count} tracks over {self.frames} frames")


def _rounded(v):
    if isinstance(v, dict):
        return {k: _rounded(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_rounded(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return round(float(v), 4) if np.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def working_eye(image) -> np.ndarray:
    """(h, w, 3) float32 code values of one eye, block-averaged to at most :data:`WORK_WIDTH` wide
    (8-bit frames summed in integers before any conversion: a 4K eye costs tens of ms, not a second)."""
    a = np.asarray(image)[..., :3]
    f = int(np.ceil(a.shape[1] / WORK_WIDTH))
    if f <= 1:
        return code_values(a)
    h, w = a.shape[0] // f * f, a.shape[1] // f * f
    if a.dtype == np.uint8:
        acc = np.zeros((h // f, w // f, 3), np.uint32)
        for dy in range(f):
            for dx in range(f):
                acc += a[dy:h:f, dx:w:f]
        return acc.astype(np.float32) * np.float32(1.0 / (f * f))
    img = code_values(a)[:h, :w]
    return img.reshape(h // f, f, w // f, f, 3).mean(axis=(1, 3), dtype=np.float32)


def _angles(x, y, w: int, h: int):
    """Longitude and latitude (degrees) of working-eye pixel coordinates (pixel centres at +0.5)."""
    return (x + 0.5) / w * 360.0 - 180.0, 90.0 - (y + 0.5) / h * 180.0


def _detect(res: np.ndarray, low: np.ndarray, rgb_low: np.ndarray, band: np.ndarray, w: int, h: int):
    """Blobs of one frame's temporal difference: (x, y, lon, lat, sum, diameter deg, rgb (n, 3))."""
    sm = ndimage.gaussian_filter(res, SMOOTH_PX)
    sample = sm[band][::7]                                                  # the MAD on a sample
    noise = 1.4826 * float(np.median(np.abs(sample - np.median(sample))))
    thr = max(MIN_CONTRAST, K_SIGMA * noise)
    peaks = band & (sm > thr) & (sm == ndimage.maximum_filter(sm, size=5))
    ys, xs = np.nonzero(peaks)
    if len(ys) > MAX_DETECTIONS:
        keep = np.argsort(sm[ys, xs])[-MAX_DETECTIONS:]
        ys, xs = ys[keep], xs[keep]
    r = WINDOW_PX
    ok = (xs >= r) & (xs < w - r) & (ys >= r) & (ys < h - r)
    ys, xs = ys[ok], xs[ok]
    if len(xs) == 0:
        return None
    off = np.arange(-r, r + 1)
    oy, ox = np.meshgrid(off, off, indexing="ij")
    disc = (oy ** 2 + ox ** 2) <= r * r + 0.5
    oy, ox = oy[disc], ox[disc]
    ring = (oy ** 2 + ox ** 2) > (r - 1) ** 2 + 0.5
    taps = (ys[:, None] + oy, xs[:, None] + ox)
    lv = low[taps]
    ped = np.median(lv[:, ring], axis=1)                                    # the min's noise offset
    v = np.maximum(lv - ped[:, None], 0.0)                                  # (n, taps)
    s = v.sum(1)
    lit = s > 0                                  # nothing above the pedestal: not a blob after all
    if not lit.all():
        ys, xs, v, s = ys[lit], xs[lit], v[lit], s[lit]
        taps = (ys[:, None] + oy, xs[:, None] + ox)
        if len(xs) == 0:
            return None
    cx = (v * ox).sum(1) / s
    cy = (v * oy).sum(1) / s
    vx = np.maximum((v * (ox - cx[:, None]) ** 2).sum(1) / s - 1.0 / 12.0, 0.05)
    vy = np.maximum((v * (oy - cy[:, None]) ** 2).sum(1) / s - 1.0 / 12.0, 0.05)
    x, y = xs + cx, ys + cy
    lon, lat = _angles(x, y, w, h)
    sx = np.sqrt(vx) * 360.0 / w * np.cos(np.radians(lat))
    sy = np.sqrt(vy) * 180.0 / h
    area = 2.0 * np.pi * np.sqrt(vx * vy)                                   # px², Σ of a unit Gaussian
    rgb = []
    for c in range(3):
        lc = rgb_low[..., c][taps]
        rgb.append(np.maximum(lc - np.median(lc[:, ring], axis=1)[:, None], 0.0).sum(1))
    rgb = np.stack(rgb, 1) / area[:, None]
    return dict(x=x, y=y, lon=lon, lat=lat, contrast=s / area, diameter=FWHM * np.sqrt(sx * sy),
                rgb=rgb, xs=xs, ys=ys, dpx=FWHM * np.sqrt(np.sqrt(vx * vy)))


def _tangent(a: dict, b: dict, ia, ib) -> np.ndarray:
    """Displacements [right, up] in degrees from detections ``ia`` of ``a`` to ``ib`` of ``b``."""
    dlon = (b["lon"][ib] - a["lon"][ia] + 180.0) % 360.0 - 180.0
    lat = 0.5 * (a["lat"][ia] + b["lat"][ib])
    return np.stack([dlon * np.cos(np.radians(lat)), b["lat"][ib] - a["lat"][ia]], 1)


def _link(a: dict, b: dict, dt: float, w: int, h: int):
    """Links (ia, ib) between two frames' detections that follow their common drift."""
    deg_px = 180.0 / h
    pa = np.stack([a["x"], a["y"]], 1)
    pb = np.stack([b["x"], b["y"]], 1)
    reach = MAX_SPEED * dt / deg_px + LINK_PX
    pairs = cKDTree(pa).query_ball_tree(cKDTree(pb), reach)
    ia = np.repeat(np.arange(len(pa)), [len(p) for p in pairs])
    ib = np.fromiter((j for p in pairs for j in p), int, len(ia))
    if len(ia) == 0:
        return np.zeros(0, int), np.zeros(0, int)
    d = _tangent(a, b, ia, ib) / deg_px                                     # px at the equator
    # The mode of the displacements: a histogram of LINK_PX bins, refined by the mean near it.
    bins = np.arange(-reach, reach + LINK_PX, LINK_PX)
    hist, ex, ey = np.histogram2d(d[:, 0], d[:, 1], bins=(bins, bins))
    hist = ndimage.uniform_filter(hist, 3, mode="constant")
    i, j = np.unravel_index(np.argmax(hist), hist.shape)
    mode = np.array([0.5 * (ex[i] + ex[i + 1]), 0.5 * (ey[j] + ey[j + 1])])
    for _ in range(3):
        near = np.linalg.norm(d - mode, axis=1) < 2.0 * LINK_PX
        if not near.any():
            break
        mode = d[near].mean(0)
    err = np.linalg.norm(d - mode, axis=1)
    keep = err < LINK_PX
    ia, ib, err = ia[keep], ib[keep], err[keep]
    order = np.argsort(err)
    used_a, used_b, la, lb = set(), set(), [], []
    for k in order:
        if ia[k] not in used_a and ib[k] not in used_b:
            used_a.add(ia[k]), used_b.add(ib[k])
            la.append(ia[k]), lb.append(ib[k])
    return np.asarray(la, int), np.asarray(lb, int)


def _density(ys_per_frame, lat_rows, w: int, h: int, merge: float, band_deg: float = 10.0) -> float:
    """Particles per steradian of the band from the rows of the counted detections of each frame.

    Per latitude band of ``band_deg``: the observed density per pixel, corrected for blobs closer
    than ``merge`` px read as one (Poisson: ``n_obs = n exp(-n π merge²)``, solved by fixed point,
    at most ×2), times the band's pixels, over its solid angle (``Σ cos θ Δφ Δθ``)."""
    inside = np.abs(lat_rows) <= MAX_LATITUDE
    edges = np.arange(-MAX_LATITUDE, MAX_LATITUDE + band_deg, band_deg)
    a = np.pi * merge * merge
    cols = w - 2 * WINDOW_PX                                    # the window's margins see nothing
    total_n, total_sr = 0.0, 0.0
    for lo, hi in zip(edges[:-1], edges[1:]):
        rows = np.flatnonzero(inside & (lat_rows >= lo) & (lat_rows < hi))
        if len(rows) == 0:
            continue
        px = len(rows) * cols
        sr = float(np.sum(np.cos(np.radians(lat_rows[rows])))) * cols * (2 * np.pi / w) * (np.pi / h)
        counts = [np.count_nonzero((ys >= rows[0] - 0.5) & (ys < rows[-1] + 0.5)) for ys in ys_per_frame]
        obs = float(np.mean(counts)) / px
        est = obs
        for _ in range(30):
            est = min(2.0 * obs, obs * np.exp(est * a))
        total_n += est * px
        total_sr += sr
    return total_n / total_sr


def _spread(dets, tracks, cell_deg: float = 10.0) -> float:
    """Cells of about ``cell_deg`` (equal area over the band) holding a track (at its first frame),
    over the cells as many uniformly random points would fill: ~1 for particles, small when clustered."""
    first = np.argmax(tracks >= 0, axis=1)
    lon = np.array([dets[k]["lon"][i] for k, i in zip(first, tracks[np.arange(len(tracks)), first])])
    lat = np.array([dets[k]["lat"][i] for k, i in zip(first, tracks[np.arange(len(tracks)), first])])
    edges = np.arange(-MAX_LATITUDE, MAX_LATITUDE + cell_deg, cell_deg)
    cells, filled = 0, 0
    for lo, hi in zip(edges[:-1], edges[1:]):
        n_lon = max(1, int(round(360.0 * np.cos(np.radians(0.5 * (lo + hi))) / cell_deg)))
        cells += n_lon
        sel = (lat >= lo) & (lat < hi)
        filled += len(np.unique(np.floor((lon[sel] + 180.0) / 360.0 * n_lon).astype(int)))
    expected = cells * (1.0 - np.exp(-len(lon) / cells))
    return filled / expected


def estimate_particles(frames, times) -> ParticleEstimate:
    """The particles of ``frames`` (one equirect eye each: uint8 sRGB or float linear, (h, w, 3|4))
    at ``times`` (seconds, increasing); see the module's docstring."""
    t0 = time.perf_counter()
    n = len(frames)
    times = np.asarray(times, float)
    if n < MIN_FRAMES:
        return ParticleEstimate(False, frames=n, reason=f"{n} frame(s): at least {MIN_FRAMES} needed",
                                seconds=time.perf_counter() - t0)
    if np.any(np.diff(times) <= 0):
        return ParticleEstimate(False, frames=n, reason="frame times do not increase (a still)",
                                seconds=time.perf_counter() - t0)
    src_w = np.asarray(frames[0]).shape[1]
    eyes = [working_eye(f) for f in frames]
    h, w = eyes[0].shape[:2]
    scale = src_w / w
    stack = np.stack(eyes)                                                  # (n, h, w, 3)
    luma = LUMA.astype(np.float32)
    ys_ = stack @ luma
    res = ys_ - np.median(ys_, axis=0)[None]
    del ys_
    # Measured against the per-pixel minimum: a moving particle leaves no trace in it (the median
    # keeps part of its path, which pushed the centroids of the first and last frames outwards).
    floor = stack.min(axis=0)
    low_rgb = stack - floor[None]
    low = low_rgb @ luma
    lat_rows = 90.0 - (np.arange(h) + 0.5) / h * 180.0
    band = np.broadcast_to((np.abs(lat_rows) <= MAX_LATITUDE)[:, None], (h, w))
    dets = [_detect(res[k], low[k], low_rgb[k], band, w, h) for k in range(n)]
    base = dict(frames=n, size=(w, h))
    if any(d is None for d in dets):
        return ParticleEstimate(False, reason="nothing moving stands out of the background",
                                seconds=time.perf_counter() - t0, **base)
    # Chains of links: nxt[k][i] is the detection of frame k + 1 that detection i of frame k became,
    # disp[k][i] its displacement [right, up] in degrees.
    nxt, disp = [], []
    for k in range(n - 1):
        la, lb = _link(dets[k], dets[k + 1], times[k + 1] - times[k], w, h)
        m = np.full(len(dets[k]["x"]), -1)
        m[la] = lb
        dk = np.zeros((len(m), 2))
        if len(la):
            dk[la] = _tangent(dets[k], dets[k + 1], la, lb)
        nxt.append(m)
        disp.append(dk)
    has_prev = [np.zeros(len(d["x"]), bool) for d in dets]
    for k, m in enumerate(nxt):
        has_prev[k + 1][m[m >= 0]] = True
    # Every chain as a row of detection indices over the frames (-1: not in that frame).
    rows = []
    for k in range(n - 1):
        start = np.flatnonzero(~has_prev[k] & (nxt[k] >= 0))
        idx = np.full((len(start), n), -1)
        idx[:, k] = start
        for kk in range(k, n - 1):
            cur = idx[:, kk]
            ok = cur >= 0
            idx[ok, kk + 1] = nxt[kk][cur[ok]]
        rows.append(idx)
    chains = np.vstack(rows) if rows else np.zeros((0, n), int)
    length = (chains >= 0).sum(1)
    counted = [np.zeros(len(d["x"]), bool) for d in dets]
    for k in range(n):                 # linked along the common drift (>= 2 frames): visible
        counted[k][chains[chains[:, k] >= 0, k]] = True
    tracks = chains[length >= MIN_TRACK]
    if len(tracks) < MIN_TRACKS:
        return ParticleEstimate(False, count=len(tracks), seconds=time.perf_counter() - t0,
                                reason=f"{len(tracks)} blob(s) moved consistently over {MIN_TRACK} frames "
                                       f"(at least {MIN_TRACKS} needed)", **base)
    spread = _spread(dets, tracks)
    if spread < MIN_SPREAD:
        return ParticleEstimate(False, count=len(tracks), seconds=time.perf_counter() - t0,
                                reason=f"the {len(tracks)} moving blobs cluster in a few places ({spread:.2f} "
                                       f"of the cells random points fill; at least {MIN_SPREAD}): moving "
                                       "leaves, glints or an object, not particles", **base)
    # Positions along each track (cumulated displacements), and the least-squares slope over time.
    inside = tracks >= 0
    steps = np.zeros(tracks.shape + (2,))
    for k in range(n - 1):
        ok = inside[:, k] & inside[:, k + 1]
        steps[ok, k + 1] = disp[k][tracks[ok, k]]
    pos = np.cumsum(steps, axis=1)
    wgt = inside.astype(float)
    cnt = wgt.sum(1, keepdims=True)
    tm = (wgt * times[None]).sum(1, keepdims=True) / cnt
    pm = (wgt[..., None] * pos).sum(1) / cnt
    dt_ = (times[None] - tm) * wgt
    vel = (dt_[..., None] * (pos - pm[:, None])).sum(1) / (dt_ ** 2).sum(1, keepdims=True)
    sel = [tracks[inside[:, k], k] for k in range(n)]
    cat = lambda key: np.concatenate([dets[k][key][sel[k]] for k in range(n)])  # noqa: E731
    diam, contrast, sizes = cat("diameter"), cat("contrast"), cat("dpx")
    rgb = np.concatenate([dets[k]["rgb"][sel[k]] for k in range(n)])
    where = np.stack([cat("ys"), cat("xs")], 1)
    shown = [[(float(x * scale), float(y * scale), float(d * scale))
              for x, y, d in zip(dets[k]["x"][sel[k]], dets[k]["y"][sel[k]], dets[k]["dpx"][sel[k]])]
             for k in range(n)]
    speed = np.linalg.norm(vel, axis=1)
    inner = range(1, n - 1)
    # Two blobs closer than 2 σ (of the smoothed image the peaks are found in) show one peak; the
    # 5x5 peak filter merges those within 2.5 px.
    sigma_px = float(np.median(sizes)) / FWHM
    merge = max(2.5, 2.0 * float(np.hypot(sigma_px, SMOOTH_PX)))
    density = _density([dets[k]["y"][counted[k]] for k in inner], lat_rows, w, h, merge)
    ys, xs = where.T
    bg = floor[ys, xs].mean(0)
    return ParticleEstimate(
        True, density=density, diameter=float(np.median(diam)),
        diameter_spread=float(1.4826 * np.median(np.abs(diam - np.median(diam)))),
        contrast=float(np.median(contrast)), color=np.median(np.asarray(rgb), 0).tolist(),
        background=bg.tolist(), drift=np.median(vel, 0).tolist(),
        speed_spread=float(1.4826 * np.median(np.abs(speed - np.median(speed)))),
        count=len(tracks), seconds=time.perf_counter() - t0, detections=shown, **base)
