r"""The apply step of camera matching (issue 19), in numpy: the reference of ``camera_match*.frag``.

The object layer (premultiplied linear colour and coverage, at the output's resolution, after
lighting and fog) is blurred with a Gaussian whose σ is the footage's blur at the output's scale,
then the footage's grain is added where the objects are, weighted by their coverage, and the layer
goes over the background, which stays as filmed (Klein & Murray 2010: blur the rendered layer like
the lens, add the sensor's noise).

* **Blur at the output's scale.** A source pixel covers ``k`` output pixels. The background shows
  the footage's blur σ_s scaled by ``k`` and the resampling it gets on the way: bilinear
  magnification (a tent, variance 1/6 source px²) or, through the mip chain, a box of the footprint
  plus a bilinear tap at that level (≈ 1/4 output px²). The objects already carry the blur of their
  own resampling (the equirect view's cube faces, ≈ 1/6 px²), which is taken off:
  ``σ_out² = (strength σ_s k)² + σ_resample² − σ_own²`` (:func:`output_blur`).
* **Grain at the output's scale.** White noise lives on the source's texel grid (a pure hash of the
  texel, the seed, the frame index and the eye: split renders stay frame-identical, the eyes and the
  frames get independent grain), bilinearly interpolated at the pixel's position in the source like
  the background's own noise; where the view minifies through the mip chain it lives on that mip
  level's grid with σ divided by the level's box size. Channels are correlated through the Cholesky
  factor of the estimated correlation. σ comes from the noise level function (code values) at the
  object's own brightness, taken to linear light through the slope of the sRGB curve, so that the
  output's encoding gives it back in code values.
"""

from __future__ import annotations

import numpy as np

M32 = np.uint64(0xFFFFFFFF)


def pcg4d(v: np.ndarray) -> np.ndarray:
    """Jarzynski & Olano, *Hash functions for GPU rendering* (JCGT 9(3), 2020): (..., 4) uint32 ->
    (..., 4) uint32, the same integer steps as ``lib/grain.glsl``."""
    v = v.astype(np.uint64) & M32
    v = (v * np.uint64(1664525) + np.uint64(1013904223)) & M32
    x, y, z, w = (v[..., i] for i in range(4))

    def mix(x, y, z, w):
        x = (x + y * w) & M32
        y = (y + z * x) & M32
        z = (z + x * y) & M32
        w = (w + y * z) & M32
        return x, y, z, w

    x, y, z, w = mix(x, y, z, w)
    x, y, z, w = (a ^ (a >> np.uint64(16)) for a in (x, y, z, w))
    x, y, z, w = mix(x, y, z, w)
    return np.stack([x, y, z, w], axis=-1).astype(np.uint32)


def grain_key(seed: int, eye: int, level: int) -> int:
    """The hash's fourth input: seed, eye and mip level of the grain grid."""
    return (int(seed) * 64 + int(eye) * 16 + int(level)) & 0xFFFFFFFF


def normals(ix, iy, frame: int, key: int) -> np.ndarray:
    """(..., 3) standard normal values of the grain at integer texels (ix, iy) (Box–Muller)."""
    ix, iy = np.broadcast_arrays(np.asarray(ix, np.int64), np.asarray(iy, np.int64))
    v = np.stack([ix & 0xFFFFFFFF, iy & 0xFFFFFFFF, np.full(ix.shape, frame & 0xFFFFFFFF),
                  np.full(ix.shape, key)], axis=-1)
    u = (pcg4d(v).astype(np.float64) + 0.5) / 4294967296.0
    r0 = np.sqrt(-2.0 * np.log(u[..., 0]))
    r1 = np.sqrt(-2.0 * np.log(u[..., 2]))
    a0, a1 = 2 * np.pi * u[..., 1], 2 * np.pi * u[..., 3]
    return np.stack([r0 * np.cos(a0), r0 * np.sin(a0), r1 * np.cos(a1)], axis=-1)


def grain_field(src_xy: np.ndarray, src_size, footprint: np.ndarray, frame: int, seed: int,
                eye: int = 0, mipmapped: bool = True) -> np.ndarray:
    """(h, w, 3) unit-variance-per-source-texel grain at source texel positions ``src_xy`` (h, w, 2:
    continuous texel coordinates, texel centres at i + 0.5) with ``footprint`` source texels per
    output pixel; the grid is the nearest mip level's where ``mipmapped`` and the view minifies."""
    W, H = int(src_size[0]), int(src_size[1])
    lev = np.zeros(footprint.shape, int)
    if mipmapped:
        lev = np.clip(np.floor(np.log2(np.maximum(footprint, 1.0)) + 0.5), 0, 12).astype(int)
    out = np.zeros(src_xy.shape[:2] + (3,))
    for L in np.unique(lev):
        m = lev == L
        s = float(2 ** L)
        wl, hl = max(1, W >> L), max(1, H >> L)
        p = src_xy[m] / s - 0.5
        i0 = np.floor(p).astype(np.int64)
        f = p - i0
        acc = np.zeros((len(p), 3))
        for dy in (0, 1):
            for dx in (0, 1):
                ix = (i0[:, 0] + dx) % wl
                iy = np.clip(i0[:, 1] + dy, 0, hl - 1)
                wgt = (f[:, 0] if dx else 1 - f[:, 0]) * (f[:, 1] if dy else 1 - f[:, 1])
                acc += wgt[:, None] * normals(ix, iy, frame, grain_key(seed, eye, L))
        out[m] = acc / s  # a box of s × s white texels has σ / s
    return out


def srgb_slope(lin: np.ndarray) -> np.ndarray:
    """d sRGB / d linear (the encoding's slope), floored at the linear segment's 12.92."""
    lin = np.maximum(lin, 1e-4)
    return np.where(lin <= 0.0031308, 12.92, 1.055 / 2.4 * lin ** (1 / 2.4 - 1.0))


def linear_sigma(color_lin: np.ndarray, levels, sigma_code: np.ndarray) -> np.ndarray:
    """Per channel σ in linear light of grain that is ``sigma_code`` (bins, 3; code values at
    ``levels``) at the colour ``color_lin`` (..., 3, linear)."""
    from .color import linear_to_srgb
    code = np.clip(linear_to_srgb(np.clip(color_lin, 0.0, 1.0)), 0.0, 1.0) * 255.0
    s = np.stack([np.interp(code[..., c], levels, sigma_code[:, c]) for c in range(3)], axis=-1)
    return s / 255.0 / srgb_slope(color_lin)


def output_blur(source_sigma: float, k: float, mipmapped: bool, own: float = 0.0) -> float:
    """σ (output px) of the blur to apply: the footage's σ_s at ``k`` output px per source px plus
    the background's resampling, less the objects' own resampling variance ``own`` (output px²)."""
    if k >= 1.0 or not mipmapped:
        resample = k * k / 6.0
    else:
        resample = 0.25
    return float(np.sqrt(max(0.0, (source_sigma * k) ** 2 + resample - own)))


def gaussian_taps(sigma: float) -> np.ndarray:
    """Normalised weights at offsets -r..r (r = ceil(3σ), at most 24): the shader's kernel."""
    if sigma < 0.2:
        return np.ones(1)
    r = int(min(24, np.ceil(3.0 * sigma)))
    x = np.arange(-r, r + 1, dtype=float)
    w = np.exp(-0.5 * (x / sigma) ** 2)
    return w / w.sum()


def blur_layer(layer: np.ndarray, sigma: float, wrap_x: bool = False) -> np.ndarray:
    """Separable Gaussian of an (h, w, 4) layer by texel taps (edges clamp; ``wrap_x``: x wraps);
    ``sigma`` one σ or (σ_x, σ_y) apart (a squeezed eye's blur)."""
    sx, sy = (sigma, sigma) if np.isscalar(sigma) else sigma
    w = gaussian_taps(sx)
    r = len(w) // 2
    h, wd = layer.shape[:2]
    out = np.zeros_like(layer, dtype=np.float64)
    cols = np.arange(wd)
    for i, wi in enumerate(w):
        c = (cols + i - r) % wd if wrap_x else np.clip(cols + i - r, 0, wd - 1)
        out += wi * layer[:, c]
    res = np.zeros_like(out)
    rows = np.arange(h)
    w = gaussian_taps(sy)
    r = len(w) // 2
    for i, wi in enumerate(w):
        res += wi * out[np.clip(rows + i - r, 0, h - 1)]
    return res


def apply_reference(background: np.ndarray, layer: np.ndarray, sigma_out: float, grain: np.ndarray,
                    levels, sigma_code: np.ndarray, chol: np.ndarray, strength: float = 1.0,
                    wrap_x: bool = False) -> np.ndarray:
    """The matched composite (h, w, 3, linear): ``background`` (h, w, 3) under ``layer`` (h, w, 4,
    premultiplied) blurred by ``sigma_out`` px, plus ``grain`` (h, w, 3 unit normals per source texel,
    :func:`grain_field`) correlated by ``chol`` and scaled to the noise level function at the
    layer's colour, times ``strength``, weighted by the blurred coverage."""
    b = blur_layer(layer, sigma_out, wrap_x)
    a = b[..., 3:4]
    color = b[..., :3] / np.maximum(a, 1e-6)
    sig = strength * linear_sigma(color, levels, sigma_code)
    n = sig * (grain @ np.asarray(chol, float).T)
    return background * (1.0 - a) + b[..., :3] + a * n
