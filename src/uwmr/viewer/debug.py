"""Debug views of the toolkit window: the water surface, the caustic map, the IBL and fog textures,
the frame with the detected sun marked, the levelled frame with the world's horizon drawn (set
video.orientation until the footage's horizon lies on it), the lit/shadow pairs the sun's energy is measured from
(:mod:`uwmr.analysis.shadows`), the footage's particles ringed, the caustic light field and the
god-ray profile the estimates saw and the camera's orientation track (:mod:`.estimate_views`), as
small 8-bit textures the panel shows, each with a caption line (:attr:`DebugViews.notes`)."""

from __future__ import annotations

import numpy as np

from ..analysis.equirect import direction_to_uv
from ..gl import shaders
from ..gl.utils import LINEAR, set_uniform
from .estimate_views import (
    NO_ESTIMATE,
    blank,
    estimate_note,
    flat_track,
    godray_profile_image,
    light_field_image,
    orientation_plot,
    track_at,
    track_range,
)

VIEWS = {  # name: (size, mode)
    "water normal": ((128, 128), 0),
    "water height": ((128, 128), 1),
    "caustic map": ((128, 128), 2),
    "IBL radiance": ((128, 64), 4),
    "fog texture": ((128, 64), 3),
    "frame and sun": ((256, 128), 5),
    "level (horizon)": ((256, 128), 6),  # the levelled frame, the world's horizon drawn
    "shadow pairs": ((256, 128), None),  # drawn on the CPU (draw_pairs)
    "footage particles": ((256, 128), None),  # drawn on the CPU (ring_particles)
    "caustic light field": ((128, 128), None),  # the caustics estimate's (estimate_views)
    "god-ray profile": ((256, 128), None),  # the god-ray estimate's
    "orientation track": ((256, 128), None),  # yaw, pitch, roll over the clip, the time marked
}


def ring_particles(rgb: np.ndarray, detections, color=(255, 64, 64), grow: float = 1.5,
                   min_radius: float = 2.5) -> np.ndarray:
    """A copy of ``rgb`` ((h, w, 3 or 4) ``uint8``) with a one-pixel ring round each detection
    ``(x, y, diameter)`` (pixels of ``rgb``; radius ``grow`` x diameter, at least ``min_radius``)."""
    img = np.array(rgb, np.uint8, copy=True)
    h, w = img.shape[:2]
    for x, y, d in detections:
        r = max(min_radius, grow * d)
        a = np.linspace(0.0, 2.0 * np.pi, max(12, int(2 * np.pi * r)), endpoint=False)
        xs = np.round(x + r * np.cos(a)).astype(int) % w
        ys = np.clip(np.round(y + r * np.sin(a)).astype(int), 0, h - 1)
        img[ys, xs, :3] = color
    return img


def particle_view(renderer, size=(256, 128)) -> np.ndarray:
    """The first eye of the last frame (sRGB, ``(h, w, 4)`` ``uint8`` at ``size``) with the footage's
    particles of the last estimate ringed (its last frame's detections), or black with none."""
    from ..analysis.equirect import downsample_area
    frame = renderer.last_frame
    est = getattr(frame, "particle_estimate", None)
    image = renderer.last_image
    out = np.zeros((size[1], size[0], 4), np.uint8)
    if image is None or image.dtype != np.uint8:
        return out
    x, y, sx, sy = renderer.source_region(0)
    h, w = image.shape[:2]
    eye = image[int(y * h):int((y + sy) * h), int(x * w):int((x + sx) * w)]
    k = size[0] / eye.shape[1]
    out[..., :3] = downsample_area(eye[..., :3].astype(np.float32), size[0], size[1]).astype(np.uint8)
    out[..., 3] = 255
    found = est is not None and est.found and est.detections
    dets = [(px * k, py * k, d * k) for px, py, d in est.detections[-1]] if found else []
    return ring_particles(out, dets)


def draw_pairs(linear_rgb: np.ndarray, estimate) -> np.ndarray:
    """The frame (sRGB, ``(h, w, 4)`` ``uint8``) with each lit/shadow pair of ``estimate``
    (:class:`uwmr.analysis.shadows.ShadowEstimate`) marked: the lit pixel green, the shadowed
    one red (pixel positions at the frame's own size)."""
    from ..analysis.color import linear_to_srgb

    a = np.clip(np.asarray(linear_rgb, np.float32)[..., :3], 0.0, 1.0)
    img = np.full(a.shape[:2] + (4,), 255, np.uint8)
    img[..., :3] = (linear_to_srgb(a) * 255.0 + 0.5).astype(np.uint8)
    px = np.asarray(estimate.pixels, int).reshape(-1, 2, 2)
    img[px[:, 0, 1], px[:, 0, 0], :3] = (0, 255, 0)
    img[px[:, 1, 1], px[:, 1, 0], :3] = (255, 0, 0)
    return img


class DebugViews:
    """Renders :data:`VIEWS` from a :class:`uwmr.render.pipeline.Renderer` after its frame."""

    def __init__(self, ctx):
        self.ctx = ctx
        self.prog = shaders.program(ctx, "fullscreen.vert", "debug_view.frag")
        self.vao = ctx.vertex_array(self.prog, [])
        self.textures, self.fbos = {}, {}
        #: A caption line per view (the panel draws it over the view): what it shows this frame.
        self.notes: dict[str, str] = {}
        self.track_now = None  # [yaw, pitch, roll] of the orientation track at the frame's time
        for name, (size, _) in VIEWS.items():
            self.textures[name] = ctx.texture(size, 4)
            self.fbos[name] = ctx.framebuffer([self.textures[name]])
        self.ibl = ctx.texture((64, 32), 3, dtype="f4")
        self.fog = ctx.texture((16, 8), 3, dtype="f4")
        for t in (self.ibl, self.fog):
            t.filter = (LINEAR, LINEAR)

    def update(self, renderer, track=None, track_words: str = "") -> None:
        """Draw every view of ``renderer``'s last frame; ``track`` the video's orientation track
        ((N, 4) [t, yaw, pitch, roll]; None: the scene's fixed ``video.orientation``) and
        ``track_words`` where it comes from (the track view's caption)."""
        frame = renderer.last_frame
        self.ibl.write(np.ascontiguousarray(frame.lighting.radiance, np.float32).tobytes())
        self.fog.write(np.ascontiguousarray(renderer.fog, np.float32).tobytes())
        sun = frame.sun
        sun_uv = direction_to_uv(np.asarray(sun.direction)) if sun is not None and sun.found else (-1.0, -1.0)
        sources = {"water normal": renderer.water.tex, "water height": renderer.water.tex,
                   "caustic map": renderer.caustics.tex, "IBL radiance": self.ibl,
                   "fog texture": self.fog, "frame and sun": renderer.video_tex,
                   "level (horizon)": renderer.video_tex}
        if sun is not None and sun.found and frame.lighting.specular is not None:
            from ..analysis.shadows import sun_from_shadows

            # The ground of the analysis frame is as filmed (the expansion touches the sky only).
            spec = frame.lighting.specular
            est = sun_from_shadows(np.clip(spec, 0.0, 1.0), sun.direction, sun.color, frame.lighting.sh9)
            pairs = draw_pairs(spec, est)
        else:
            pairs = np.zeros((128, 256, 4), np.uint8)
        tex = self.textures["shadow pairs"]
        if pairs.shape[:2] != (tex.height, tex.width):
            from ..analysis.equirect import downsample_area
            pairs = downsample_area(pairs, tex.width, tex.height).astype(np.uint8)
        tex.write(np.ascontiguousarray(pairs).tobytes())
        self.textures["footage particles"].write(np.ascontiguousarray(particle_view(renderer)).tobytes())
        self.update_estimates(frame, track, track_words)
        self.ctx.disable(self.ctx.DEPTH_TEST | self.ctx.BLEND)
        for name, (_, mode) in VIEWS.items():
            if mode is None:
                continue
            sources[name].use(0)
            set_uniform(self.prog, "u_src", 0)
            set_uniform(self.prog, "u_mode", mode)
            set_uniform(self.prog, "u_scale", 0.1)
            set_uniform(self.prog, "u_sun_uv", tuple(float(v) for v in sun_uv))
            self.fbos[name].use()
            self.vao.render(vertices=3)

    def update_estimates(self, frame, track=None, track_words: str = "") -> None:
        """The estimate views of ``frame`` (its ``estimates``) and the orientation track at its time,
        with their captions: "no estimate" where the frame has none (manual mode, a still)."""
        estimates = getattr(frame, "estimates", None) or {}
        for name, image in (("caustic light field", light_field_image(estimates.get("caustics"), (128, 128))),
                            ("god-ray profile", godray_profile_image(estimates.get("godrays")))):
            tex = self.textures[name]
            self.notes[name] = NO_ESTIMATE if image is None else estimate_note(estimates, name)
            if image is None:
                image = blank((tex.width, tex.height))
            tex.write(np.ascontiguousarray(image).tobytes())
        if track is None:
            track = flat_track(frame.scene.video.orientation, frame.t)
        tex = self.textures["orientation track"]
        tex.write(np.ascontiguousarray(orientation_plot(track, frame.t, (tex.width, tex.height))).tobytes())
        self.track_now = track_at(track, frame.t)
        (t0, t1), (lo, hi) = track_range(track)
        yaw, pitch, roll = self.track_now
        self.notes["orientation track"] = (f"yaw {yaw:+.1f} pitch {pitch:+.1f} roll {roll:+.1f}; "
                                           f"{t0:.1f}-{t1:.1f} s, {lo:.0f} to {hi:.0f} deg"
                                           + (f"; {track_words}" if track_words else ""))
        # The level view shows this frame levelled with its own orientation: say which.
        self.notes["level (horizon)"] = f"camera at {frame.t:.2f} s: [{yaw:.1f}, {pitch:.1f}, {roll:.1f}]"

    def release(self) -> None:
        for o in list(self.fbos.values()) + list(self.textures.values()) + [self.ibl, self.fog, self.vao,
                                                                            self.prog]:
            o.release()
