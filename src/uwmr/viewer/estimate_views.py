"""Images of the estimates for the window's debug views (numpy, no GL): the caustic light field
the caustics estimate saw, the god-ray profile round the sun, and the camera's orientation track
with the current time marked. Each is ``(h, w, 4)`` ``uint8`` RGBA, row 0 at the top, sampled
nearest (a view pixel is the array's element under its centre) so a test can compute it."""

from __future__ import annotations

import numpy as np

#: What a debug view shows when there is no estimate to draw.
NO_ESTIMATE = "no estimate (manual mode / a still)"
BACKGROUND = (24, 24, 28)
#: The curves of the orientation plot (yaw, pitch, roll), the zero line and the time marker.
TRACK_COLORS = ((255, 90, 90), (90, 230, 90), (90, 160, 255))
ZERO_LINE = (90, 90, 90)
MARKER = (255, 255, 255)


def blank(size) -> np.ndarray:
    """An empty view ``size`` (w, h): the background colour, opaque."""
    w, h = size
    img = np.empty((h, w, 4), np.uint8)
    img[..., :3] = BACKGROUND
    img[..., 3] = 255
    return img


def normalised(a, symmetric: bool = False) -> np.ndarray:
    """``a`` mapped to [0, 1]: its finite minimum to 0 and maximum to 1 (``symmetric``: ``-m`` to 0,
    0 to 0.5 and ``m`` to 1, ``m`` the largest finite ``|a|``); 0.5 where ``a`` is flat; NaN stays."""
    a = np.asarray(a, np.float64)
    ok = np.isfinite(a)
    out = np.full(a.shape, np.nan)
    if not ok.any():
        return out
    if symmetric:
        m = float(np.abs(a[ok]).max())
        out[ok] = 0.5 + 0.5 * a[ok] / m if m > 0 else 0.5
        return out
    lo, hi = float(a[ok].min()), float(a[ok].max())
    out[ok] = (a[ok] - lo) / (hi - lo) if hi > lo else 0.5
    return out


def nearest(a: np.ndarray, h: int, w: int) -> np.ndarray:
    """``a`` (rows, cols, ...) resampled to (h, w, ...): each pixel the element under its centre."""
    rows = np.minimum(((np.arange(h) + 0.5) * a.shape[0] / h).astype(int), a.shape[0] - 1)
    cols = np.minimum(((np.arange(w) + 0.5) * a.shape[1] / w).astype(int), a.shape[1] - 1)
    return a[rows][:, cols]


def grey(v: np.ndarray, nan=BACKGROUND) -> np.ndarray:
    """(h, w, 3) ``uint8`` of values ``v`` in [0, 1] (rounded to levels), ``nan`` where NaN."""
    out = np.empty(v.shape + (3,), np.uint8)
    ok = np.isfinite(v)
    out[ok] = np.round(np.clip(v[ok], 0.0, 1.0) * 255.0).astype(np.uint8)[:, None]
    out[~ok] = nan
    return out


def light_field_image(estimate, size=(128, 128)) -> np.ndarray | None:
    """The caustics estimate's light field (``debug["light_field"]``: the floor's light seen from
    above, the camera over the centre, after the texture is divided out; 0 off the floor used) in
    grey, normalised to its range on the floor (off it the background colour); None when ``estimate`` has none (manual mode, a still)."""
    field = floor_light(estimate)
    if field is None:
        return None
    img = blank(size)
    img[..., :3] = grey(nearest(normalised(field), size[1], size[0]))
    return img


def floor_light(estimate) -> np.ndarray | None:
    """The caustics estimate's light field with the points off the floor used (0 there) NaN."""
    field = None if estimate is None else estimate.debug.get("light_field")
    if field is None:
        return None
    field = np.array(field, np.float64)
    field[field == 0.0] = np.nan
    return field


def estimate_note(estimates: dict, view: str) -> str:
    """The caption of the estimate ``view`` ("caustic light field" or "god-ray profile") of the
    frame's ``estimates``: found/none/unknown and what its black and white stand for."""
    if view == "caustic light field":
        est = estimates["caustics"]
        f = floor_light(est)
        f = f[np.isfinite(f)]
        span = f"light/texture {f.min():.2f} black, {f.max():.2f} white" if f.size else "empty"
    else:
        est = estimates["godrays"]
        r, p = (np.asarray(est.debug[k], float) for k in ("residual", "profile"))
        m = [float(np.abs(a[np.isfinite(a)]).max()) if np.isfinite(a).any() else 0.0 for a in (r, p)]
        span = f"residual +/-{m[0]:.3f} (top), profile +/-{m[1]:.3f}"
    return {True: "found", False: "none", None: "unknown"}[est.found] + ": " + span


def _column_rows(v: np.ndarray, top: int, height: int) -> np.ndarray:
    """Rows of values ``v`` in [0, 1] (1 at the top) in a band ``height`` rows from ``top``."""
    return top + np.round((1.0 - np.clip(v, 0.0, 1.0)) * (height - 1)).astype(int)


def _polyline(img: np.ndarray, rows: np.ndarray, color) -> None:
    """A curve through ``rows[x]`` (NaN-free int) at every column ``x``, joined column to column."""
    for x in range(len(rows)):
        prev = rows[x - 1] if x else rows[x]
        lo, hi = sorted((int(prev), int(rows[x])))
        img[lo:hi + 1, x, :3] = color


def godray_profile_image(estimate, size=(256, 128)) -> np.ndarray | None:
    """The god-ray estimate's view round the sun: the top half its residual ``debug["residual"]``
    (rings out from the sun down, azimuth across; grey 0.5 is the smooth background, normalised
    symmetrically; the background colour where unused), the bottom half the azimuthal profile
    ``debug["profile"]`` as a white curve about a grey zero line (normalised symmetrically). None
    without an estimate or its profile."""
    debug = {} if estimate is None else estimate.debug
    if debug.get("profile") is None or debug.get("residual") is None:
        return None
    w, h = size
    half = h // 2
    img = blank(size)
    img[:half, :, :3] = grey(nearest(normalised(debug["residual"], symmetric=True), half, w))
    p = nearest(normalised(np.asarray(debug["profile"], float)[:, None], symmetric=True), w, 1)[:, 0]
    band = h - half
    img[half + (band - 1) // 2, :, :3] = ZERO_LINE
    ok = np.isfinite(p)
    rows = _column_rows(np.where(ok, p, 0.5), half, band)
    _polyline(img, rows, MARKER)
    img[half:, ~ok, :3] = BACKGROUND  # no profile there (too few rings usable)
    return img


def flat_track(orientation, duration: float) -> np.ndarray:
    """The (2, 4) track of a camera held at the fixed ``orientation`` [yaw, pitch, roll] (degrees;
    anything else, e.g. a track file's path, reads as level) from 0 to ``duration`` s."""
    try:
        o = [float(v) for v in orientation]
    except (TypeError, ValueError):
        o = []
    o = o if len(o) == 3 else [0.0, 0.0, 0.0]
    return np.array([[0.0, *o], [max(float(duration), 0.0), *o]])


def shown_track(state) -> np.ndarray:
    """The (N, 4) track the window plots for a :class:`~uwmr.viewer.state.ViewerState`: its
    ``orientation_track`` (a track file, the metadata's), the rows the live pipeline's worker has
    estimated from the footage so far (read again only when new ones came), or the fixed
    ``video.orientation`` over the clip (flat)."""
    if state.orientation_track is not None:
        return state.orientation_track
    live = getattr(state.playback, "orientation", None)
    if live is not None and live.tracked:
        kept = getattr(state, "_live_rows", None)
        if kept is None or kept[1] != live.tracked:
            kept = state._live_rows = (np.asarray(live.rows(), float), live.tracked)
        return kept[0]
    return flat_track(state.scene.video.orientation, state.duration)


def track_words(state) -> str:
    """Where the window's track comes from, for the track view's caption: the live estimate's
    progress ("from the footage, live: 40 frames tracked (26 skipped, 12 refined)"), else the
    renderer's track's source, else ""."""
    live = getattr(state.playback, "orientation", None)
    if live is not None:
        more = f" ({live.skipped} skipped, {live.refined} refined)" if live.skipped else ""
        return f"from the footage, live: {live.tracked} frames tracked{more}"
    track = getattr(state.renderer.options.orientation_track, "track", None)
    return f"source {track.source}, up {track.up}" if hasattr(track, "source") and hasattr(track, "up") else ""


def track_at(track, t: float) -> np.ndarray:
    """[yaw, pitch, roll] (degrees) of the (N, 4) ``track`` [t, yaw, pitch, roll] at time ``t``
    (linear between its rows, held beyond its ends; yaw interpolated unwrapped, so a turn through
    ±180° does not swing back, and given in [-180, 180))."""
    tr = np.asarray(track, float).reshape(-1, 4)
    ang = _unwrapped(tr[:, 1:])
    out = np.array([np.interp(t, tr[:, 0], ang[:, k]) for k in range(3)])
    out[0] = (out[0] + 180.0) % 360.0 - 180.0
    return out


def _unwrapped(angles: np.ndarray) -> np.ndarray:
    out = np.array(angles, float)
    out[:, 0] = np.degrees(np.unwrap(np.radians(out[:, 0])))
    return out


def track_range(track) -> tuple:
    """(time span, angle span) the orientation plot covers: the track's times (one second about a
    single time) and its angles padded by 10 % (at least ±5° about their middle)."""
    tr = np.asarray(track, float).reshape(-1, 4)
    t0, t1 = float(tr[:, 0].min()), float(tr[:, 0].max())
    if t1 - t0 < 1e-6:
        t0, t1 = t0 - 0.5, t1 + 0.5
    ang = _unwrapped(tr[:, 1:])
    lo, hi = float(ang.min()), float(ang.max())
    mid, half = (lo + hi) / 2.0, max((hi - lo) / 2.0 * 1.1, 5.0)
    return (t0, t1), (mid - half, mid + half)


def orientation_plot(track, t: float, size=(256, 128)) -> np.ndarray:
    """The camera's orientation ``track`` ((N, 4) [t, yaw, pitch, roll], degrees, times increasing)
    over time: yaw red, pitch green, roll blue (:data:`TRACK_COLORS`), the angle 0 a grey line, and
    the time ``t`` a white vertical line. The axes are :func:`track_range`'s; each column shows the
    track at its centre's time (linear between rows)."""
    w, h = size
    tr = np.asarray(track, float).reshape(-1, 4)
    (t0, t1), (lo, hi) = track_range(tr)
    img = blank(size)
    if lo < 0.0 < hi:
        img[_column_rows(np.array([(0.0 - lo) / (hi - lo)]), 0, h)[0], :, :3] = ZERO_LINE
    times = t0 + (np.arange(w) + 0.5) / w * (t1 - t0)
    ang = _unwrapped(tr[:, 1:])
    for k in (2, 1, 0):  # yaw drawn last: on top where the curves meet
        v = np.interp(times, tr[:, 0], ang[:, k])
        _polyline(img, _column_rows((v - lo) / (hi - lo), 0, h), TRACK_COLORS[k])
    x = int(np.clip(np.floor((t - t0) / (t1 - t0) * w), 0, w - 1))
    img[:, x, :3] = MARKER
    return img
