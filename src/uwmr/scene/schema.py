"""The one parameter schema: typed sections, and for each parameter its doc, unit, range and when
it takes effect.

Every parameter is a dataclass field whose metadata carries a one-line doc, its unit, its range or
choices, whether changing it rebuilds GPU resources (``rebuild=True``) or is a cheap uniform, and
``when``: the conditions (:class:`When`) under which it has an effect, else its section's
(:data:`SECTION_WHEN`). :func:`is_active` and :func:`effect_on` read those conditions for the
renderer's effects, :func:`uwmr.scene.catalog.overridden` for the warnings about given values
that have no effect, and the window's panel greys out what is not active. The same schema drives the scene file, the
command line, the panel and the tests.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path

from .when import (
    CAUSTICS_AUTO,
    CAUSTICS_ON,
    CLIP_PLAYS,
    EQUIRECT,
    FOG_AUTO,
    FOG_EXPONENTIAL,
    FOG_ON,
    GODRAYS_AUTO,
    GODRAYS_ON,
    ITM,
    MATCH_AUTO,
    MATCH_MANUAL,
    NAIVE,
    NOT_EQUIRECT,
    NOT_NAIVE,
    PARTICLES_AUTO,
    PARTICLES_ON,
    SHADOWS,
    STEREO_OUTPUT,
    STEREO_SOURCE,
    SUN_DETECTED,
    SUN_GIVEN,
    SWIMS,
    UNDERWATER,
    WATER_USED,
)

MODES = ("naive", "mr360", "underwater")
AUTO_MANUAL = ("auto", "manual")   # an estimate's mode (issue 31: fog, caustics, god rays)
#: How two eyes are packed in one frame (a source's ``video.layout``, an output's ``camera.stereo``).
STEREO_LAYOUTS = ("mono", "top-bottom", "left-right")
#: A source's ``video.layout``: ``auto`` (the file's metadata, else the eye's aspect) or a layout.
SOURCE_LAYOUTS = ("auto", *STEREO_LAYOUTS)
#: Stereo layouts of an equirect output: width : height of the whole frame, and the code the
#: shaders use (lib/equirect.glsl ``u_stereo``).
EQUIRECT_ASPECT = {"mono": 2, "top-bottom": 1, "left-right": 4}
STEREO_CODES = {"mono": 0, "top-bottom": 1, "left-right": 2}
#: ``video.motion``: where the per-frame orientation of the filming camera comes from.
MOTION_MODES = ("auto", "file", "footage", "off")
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
                "veryslow", "placebo")


def eye_width(stereo: str, width: int) -> int:
    """Width (px) of one eye's image in a frame ``width`` px wide packed as ``stereo``."""
    return width // 2 if stereo == "left-right" else width


def param(default, doc, *, unit="", lo=None, hi=None, choices=None, rebuild=False, length=None, when=None):
    """A schema field: ``default`` plus its doc, unit, range (``lo``..``hi``) or ``choices``, and
    ``when``: the conditions under which it takes effect (None: its section's, :data:`SECTION_WHEN`)."""
    meta = dict(doc=doc, unit=unit, lo=lo, hi=hi, choices=choices, rebuild=rebuild, length=length, when=when)
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)




@dataclass
class VideoParams:
    path: str = param("", "video file or still image (jpg/png: sRGB LDR; hdr/exr: linear HDR)", rebuild=True)
    layout: str = param("auto", "stereo packing of the source (one eye is used); auto: the file's "
                        "metadata (st3d, StereoMode), else the frame's aspect (1:1 top-bottom, 4:1 "
                        "left-right, otherwise mono)", choices=SOURCE_LAYOUTS, rebuild=True)
    eye: str = param("left", "which eye of a stereo source (left = top for top-bottom)",
                     choices=("left", "right"), rebuild=True, when=(STEREO_SOURCE,))
    loop: bool = param(True, "loop the video when a render is longer than it")
    # hi: one day; render times are float32 on the GPU and particle cycles (t / lifetime) int32
    start: float = param(0.0, "time in the video where a render starts", unit="s", lo=0.0, hi=86400.0)
    decode: str = param("auto", "auto: decode on the GPU (CUDA) when FFmpeg opens a CUDA device, else "
                        "in software; software; cuda (one line where there is none)",
                        choices=("auto", "software", "cuda"), rebuild=True)
    orientation: list = param([0.0, 0.0, 0.0], "the 360° camera's [yaw, pitch, roll] while filming "
                              "(yaw right, pitch up, roll clockwise seen from behind; the file's sv3d "
                              "pose when all 0); the frame is levelled: R = Ry(-yaw) Rx(pitch) Rz(-roll)",
                              unit="deg", lo=-180.0, hi=180.0, length=3)
    motion: str = param("auto", "the per-frame orientation when video.orientation and video.track are not "
                        "given: auto (the file's motion metadata, CAMM/GPMF/Insta360, when present, else "
                        "estimated from the frames: a camera the frames show still is fixed), file (the "
                        "metadata only, else fixed), footage (estimated from the frames from video.start "
                        "on, once per file), off (fixed: video.orientation or the file's pose)",
                        choices=MOTION_MODES)
    track: str = param("", "a CSV or JSON orientation track (rows of time s, yaw, pitch, roll deg, as "
                       "`uwmr orientation -o` writes), interpolated per frame; it replaces video.orientation "
                       "and the file's motion")

    stabilize: str = param("level", "with a per-frame orientation track (a moving camera): level "
                           "removes pitch and roll every frame, the heading following the camera's "
                           "yaw smoothed over 1 s (horizon lock); full also holds the heading "
                           "(world-locked); off shows the frames as filmed. The objects, water, sun "
                           "and fog stay in the world in every mode", choices=("level", "full", "off"))


@dataclass
class CameraParams:
    yaw: float = param(0.0, "0 looks at the frame centre (-Z), positive turns right", unit="deg",
                       lo=-360.0, hi=360.0, when=(NOT_EQUIRECT,))
    pitch: float = param(0.0, "positive looks up", unit="deg", lo=-90.0, hi=90.0, when=(NOT_EQUIRECT,))
    fov: float = param(90.0, "vertical field of view", unit="deg", lo=10.0, hi=150.0, when=(NOT_EQUIRECT,))
    projection: str = param("perspective", "perspective: the view of a headset; equirect: the full "
                            "360° frame (output 2:1, or 1:1 top-bottom / 4:1 left-right stereo)",
                            choices=("perspective", "equirect"))
    stereo: str = param("mono", "stereo output: equirect top-bottom/left-right (omni-directional), or "
                        "a perspective view per eye, packed the same way",
                        choices=STEREO_LAYOUTS)
    ipd: float = param(0.064, "distance between the eyes for stereo output", unit="m", lo=0.0, hi=1.0,
                       when=(STEREO_OUTPUT,))
    ods_fade: list = param([60.0, 90.0], "stereo 360° (omni-directional): exact below the first "
                           "elevation, the eyes' baseline faded by a smooth step to 0 at the second, "
                           "so looking up or down has no swirl", unit="deg", lo=0.0, hi=90.0, length=2,
                           when=(STEREO_OUTPUT, EQUIRECT))
    # A headset eye's view (what `uwmr xr --record` writes per eye), for a still of it.
    fov_angles: list = param([0.0, 0.0, 0.0, 0.0], "all 0 uses yaw/pitch/fov; else a headset eye's "
                             "asymmetric field of view [left, right, up, down] as OpenXR's XrFovf "
                             "(left and down negative), at camera.position and camera.orientation; a "
                             "stereo source gives it video.eye's half, lit as uwmr xr lights both eyes",
                             unit="rad", lo=-1.57, hi=1.57, length=4)
    position: list = param([0.0, 0.0, 0.0], "the eye's position with camera.fov_angles (the 360° "
                           "camera is at the origin)", unit="m", lo=-100.0, hi=100.0, length=3)
    orientation: list = param([0.0, 0.0, 0.0, 1.0], "the eye's rotation with camera.fov_angles, a "
                              "quaternion [x, y, z, w] (normalised; all 0: no rotation)", lo=-1.0,
                              hi=1.0, length=4)


@dataclass
class LightingParams:
    mode: str = param("underwater", "naive: constant ambient; mr360: IBL + sun + shadows; "
                      "underwater: mr360 plus the underwater effects", choices=MODES, when=())
    ambient_intensity: float = param(1.0, "scale of the image-based (IBL) ambient light", lo=0.0, hi=10.0)
    detect_sun: bool = param(True, "detect the sun in every frame; false uses sun_direction")
    sun_intensity: float = param(1.0, "scale of the sun's direct light", lo=0.0, hi=20.0)
    sun_color: list = param([1.0, 1.0, 1.0], "tint of the sun's light (linear RGB)", lo=0.0, hi=10.0,
                            length=3)
    sun_direction: list = param([0.0, 1.0, 0.0], "used when detect_sun = false (points towards the light)",
                                lo=-1.0, hi=1.0, length=3, when=(NOT_NAIVE, SUN_GIVEN))
    manual_sun_irradiance: float = param(3.0, "sun irradiance when detect_sun = false", lo=0.0, hi=100.0,
                                         when=(NOT_NAIVE, SUN_GIVEN))
    sun_threshold_sigma: float = param(2.0, "sun detection threshold k in mu + k*sigma", lo=0.5, hi=6.0,
                                       when=(NOT_NAIVE, SUN_DETECTED))
    sun_smoothing: float = param(0.8, "temporal smoothing of the detected sun (0 = none)", lo=0.0, hi=0.99,
                                 when=(NOT_NAIVE, SUN_DETECTED))
    shadows: bool = param(True, "cast shadows from the sun onto the ground plane and the objects")
    shadow_strength: float = param(1.0, "how dark the shadows on the ground plane are (1 = physical)",
                                   lo=0.0, hi=1.0, when=(NOT_NAIVE, SHADOWS))
    soft_shadows: bool = param(True, "filter shadow edges over 3x3 shadow-map texels (false: 2x2, cheaper)",
                               when=(NOT_NAIVE, SHADOWS))
    shadow_map_size: int = param(2048, "shadow map resolution", unit="px", lo=256, hi=8192, rebuild=True,
                                 when=(NOT_NAIVE, SHADOWS))
    ground_height: float = param(-1.5, "the shadow-catcher plane y", unit="m", lo=-100.0, hi=0.0,
                                 when=(NOT_NAIVE, SHADOWS))
    itm: bool = param(True, "inverse tone mapping; never applied to linear HDR input")
    itm_max_luminance: float = param(8.0, "inverse tone mapping: gain inside a large clipped region",
                                     lo=1.01, hi=1000.0, when=(NOT_NAIVE, ITM))  # the expansion's g_max (analysis.itm)
    naive_ambient: float = param(0.8, "constant ambient light of the naive mode", lo=0.0, hi=10.0,
                                 when=(NAIVE,))


@dataclass
class FogParams:
    enabled: bool = param(True, "image-based fog (underwater mode)", when=UNDERWATER)
    mode: str = param("auto", "auto: the exponential law, attenuation and darken measured from the video "
                      "(issue 31; none: off, unknown: as manual); manual: the values below", choices=AUTO_MANUAL)
    refresh: float = param(4.0, "auto mode: seconds of video between two estimates", unit="s", lo=0.1,
                           hi=86400.0, when=UNDERWATER + (FOG_ON, FOG_AUTO))
    law: str = param("linear", "linear: the paper's ramp from start to end; exponential: 1 - e^(-attenuation "
                     "x distance) per channel (the water's image formation)", choices=("linear", "exponential"))
    attenuation: list = param([0.25, 0.15, 0.1], "the exponential law's attenuation per channel [r, g, b]",
                              unit="1/m", lo=0.0, hi=10.0, length=3, when=UNDERWATER + (FOG_ON, FOG_EXPONENTIAL))
    start: float = param(2.0, "distance where fog starts", unit="m", lo=0.0, hi=999.0)  # < fog.end's hi
    end: float = param(12.0, "distance where objects are fully fog-coloured", unit="m", lo=0.01, hi=1000.0)
    darken: float = param(1.7, "s in fogcolor = tanh(rgb)/s (paper eq. 2)", lo=0.1, hi=10.0)
    overexposure: float = param(0.5, "fog texels above this are filled from their neighbours", lo=0.0, hi=1.0)


@dataclass
class WaterParams:
    depth: float = param(5.0, "camera depth below the water surface", unit="m", lo=0.1, hi=1000.0)
    amplitude: float = param(1.0, "global wave amplitude multiplier", lo=0.0, hi=10.0)
    wavelength: float = param(1.0, "global wavelength multiplier", lo=0.01, hi=10.0)
    steepness: float = param(1.0, "global steepness (Q) multiplier", lo=0.0, hi=2.0)
    speed: float = param(1.0, "global wave speed multiplier", lo=0.0, hi=10.0)
    direction: float = param(0.0, "global wave direction", unit="deg", lo=-360.0, hi=360.0)
    alignment: float = param(0.3, "spread of the wave directions: angle = offset x alignment + direction "
                             "(0 = all along direction, 1 = fully random)", lo=0.0, hi=1.0)
    detail_strength: float = param(0.3, "strength of the two scrolling detail normal maps", lo=0.0, hi=1.0)
    detail_scale: float = param(1.0, "scale of the detail normal maps", lo=0.01, hi=10.0)
    tile_size: float = param(8.0, "world size of one water/caustic tile", unit="m", lo=0.1, hi=1000.0)
    resolution: int = param(256, "size of the water height/normal texture", unit="px", lo=16, hi=4096,
                            rebuild=True)
    seed: int = param(1, "seed of the wave set", lo=0, hi=2**31 - 1, rebuild=True)


@dataclass
class CausticsParams:
    enabled: bool = param(True, "caustics on the objects (underwater mode)", when=UNDERWATER)
    mode: str = param("auto", "auto: intensity, wave length and speed, focus measured from the video (issue "
                      "31; none: off, a still: as manual); manual: the values below", choices=AUTO_MANUAL)
    refresh: float = param(4.0, "auto mode: seconds of video between two estimates", unit="s", lo=0.1,
                           hi=86400.0, when=UNDERWATER + (CAUSTICS_ON, CAUSTICS_AUTO))
    intensity: float = param(1.0, "caustic strength", lo=0.0, hi=10.0,
                             when=UNDERWATER + (WATER_USED, CAUSTICS_ON))
    resolution: int = param(512, "caustic map size", unit="px", lo=64, hi=4096, rebuild=True)
    grid: int = param(256, "ray grid size of the caustic mesh", lo=16, hi=1024, rebuild=True)
    update_every: int = param(1, "render the water and caustic map every N frames (the caustics "
                              "still move; a software renderer's budget uses 2)", lo=1, hi=30)
    focus_depth: float = param(6.0, "depth below the water surface of the plane the caustic map is "
                               "projected to (where the pattern is sharpest)", unit="m", lo=0.1, hi=1000.0)


@dataclass
class GodraysParams:
    enabled: bool = param(True, "god rays (underwater mode)", when=UNDERWATER)
    mode: str = param("auto", "auto: the intensity measured from the shafts round the video's sun (issue "
                      "31; none: off, a still: as manual); manual: the values below", choices=AUTO_MANUAL)
    refresh: float = param(4.0, "auto mode: seconds of video between two estimates", unit="s", lo=0.1,
                           hi=86400.0, when=UNDERWATER + (GODRAYS_ON, GODRAYS_AUTO))
    intensity: float = param(1.0, "god-ray strength", lo=0.0, hi=10.0)
    phase_g: float = param(0.6, "Henyey-Greenstein g: how close to the light the rays scatter",
                           lo=-0.99, hi=0.99)
    steps: int = param(32, "ray-march steps", lo=1, hi=256)
    distance: float = param(10.0, "ray-march distance from the camera", unit="m", lo=0.1, hi=1000.0)
    scale: float = param(0.25, "god-ray buffer size relative to the output", lo=0.05, hi=1.0, rebuild=True)
    bilateral: bool = param(True, "upsample the god rays depth-aware, so they end sharply at objects "
                            "(false: bilinear, cheaper on a CPU)")
    # Issue 31: the footage's own shafts kept, only what the objects change added (render/godrays.py).
    composite: str = param("auto", "differential: the footage keeps its own shafts and the objects add "
                           "their shadow in the water column and the in-scatter in front of them; additive: "
                           "in-scatter over the whole frame (the paper's Fig. 4); auto: differential where "
                           "the footage's god-ray estimate found shafts, else additive",
                           choices=("auto", "differential", "additive"))


@dataclass
class ParticlesParams:
    enabled: bool = param(True, "floating particles (underwater mode)", when=UNDERWATER)
    count: int = param(300, "number of particles", lo=0, hi=100000, rebuild=True)
    size: float = param(0.02, "particle size", unit="m", lo=0.0001, hi=1.0)
    speed: float = param(0.05, "drift speed", unit="m/s", lo=0.0, hi=10.0)
    lifetime: float = param(6.0, "seconds from fade-in to fade-out", unit="s", lo=0.1, hi=600.0)
    # Issue 26 (uwmr.analysis.particles): the footage's particles measured, and made to match.
    mode: str = param("auto", "auto: density, angular size, brightness, colour and drift measured from "
                      "the video (count, size, speed, color and current when it finds none: a still); "
                      "manual: count, size, speed, color and current", choices=("auto", "manual"))
    refresh: float = param(2.0, "auto mode: seconds of video between two estimates", unit="s", lo=0.1,
                           hi=86400.0, when=UNDERWATER + (PARTICLES_ON, PARTICLES_AUTO))
    brightness: float = param(1.0, "scale of the particles' light (auto: 1 = the footage's contrast; "
                              "manual: 1 = lit by the IBL)", lo=0.0, hi=100.0)
    color: list = param([1.0, 1.0, 1.0], "tint of the particles' light, linear RGB (manual mode, and auto "
                        "when the footage shows none)", lo=0.0, hi=10.0, length=3)
    current: list = param([0.0, 0.0, 0.0], "a common drift [x, y, z] added to every particle's own "
                          "(manual mode, and auto when the footage shows none; auto: the footage's)",
                          unit="m/s", lo=-10.0, hi=10.0, length=3)


@dataclass
class OutputParams:
    width: int = param(1280, "output width", unit="px", lo=16, hi=8192)
    height: int = param(720, "output height", unit="px", lo=16, hi=8192)
    fps: float = param(30.0, "frames per second of a render", lo=1.0, hi=240.0)
    exposure: float = param(1.0, "linear scale before encoding", lo=0.0, hi=100.0)
    tonemap: str = param("none", "none clips; aces and reinhard are filmic curves for HDR sources",
                         choices=("none", "reinhard", "aces"))
    seed: int = param(0, "seed of everything random in a render (swim paths, particles)", lo=0,
                      hi=2**31 - 1)
    quality: str = param("auto", "auto: full on a GPU, the software-renderer budget on a CPU renderer "
                         "(llvmpipe); full: the scene's values; fast: the budget everywhere",
                         choices=("auto", "full", "fast"))
    # The encoder settings of a render (one process or each chunk of a split one): libx264.
    crf: int = param(18, "H.264 constant rate factor: 0 is lossless, 51 the smallest file", lo=0, hi=51)
    preset: str = param("veryfast", "x264 speed preset (slower: smaller files at the same crf)",
                        choices=X264_PRESETS)
    # Which encoder (uwmr.video.codecs): crf and preset are given in x264's terms and mapped.
    codec: str = param("auto", "auto: h264 up to 4096 px wide (and within H.264 level 5.2), hevc above "
                       "it or at 10 bits; h264; hevc (tagged hvc1, what headsets play at 5.7K-8K)",
                       choices=("auto", "h264", "hevc"))
    bit_depth: int = param(8, "bits per colour sample of a video export: 10 (HEVC only) avoids banding "
                           "in god-ray and fog gradients", lo=8, hi=10, choices=(8, 10))
    encoder: str = param("auto", "auto: NVENC when FFmpeg opens it (a working NVIDIA GPU), else "
                         "software (libx264/libx265); software; nvenc (one line where there is none)",
                         choices=("auto", "software", "nvenc"))


@dataclass
class CameraMatchParams:
    # Issue 19 (uwmr.analysis.camera_match): the objects get the footage's blur and grain.
    mode: str = param("auto", "match the objects to the camera: auto estimates the footage's blur and "
                      "noise from the video, manual uses blur and noise below, off draws them clean",
                      choices=("auto", "manual", "off"))
    noise: float = param(1.5, "manual mode: the grain's standard deviation at every brightness "
                         "(auto: the estimate at mid grey is shown)", unit="8-bit levels", lo=0.0, hi=64.0,
                         when=(MATCH_MANUAL,))
    blur: float = param(1.0, "manual mode: the footage's blur as a Gaussian sigma (auto: the estimate)",
                        unit="source px", lo=0.0, hi=16.0, when=(MATCH_MANUAL,))
    strength: float = param(1.0, "scale of the blur and the grain applied (1 = as estimated, 0 = none)",
                            lo=0.0, hi=2.0)
    refresh: float = param(3.0, "auto mode: seconds of video between two estimates", unit="s",
                           lo=0.1, hi=86400.0, when=(MATCH_AUTO,))


@dataclass
class ObjectParams:
    model: str = param("", "glTF/GLB/OBJ file", rebuild=True)
    position: list = param([0.0, 0.0, -2.0], "position (swim: centre of the swim volume)", unit="m",
                           lo=-1000.0, hi=1000.0, length=3)
    rotation: list = param([0.0, 0.0, 0.0], "XYZ Euler rotation", unit="deg", lo=-360.0, hi=360.0,
                           length=3)
    scale: float = param(1.0, "uniform scale", lo=0.0001, hi=1000.0)
    animation: str = param("none", "none | swim (a smooth seeded path with body undulation)",
                           choices=("none", "swim"))
    swim_extent: list = param([1.0, 0.4, 0.6], "half-size of the swim volume around position", unit="m",
                              lo=0.0, hi=100.0, length=3, when=(SWIMS,))
    swim_speed: float = param(0.3, "typical swim speed", unit="m/s", lo=0.0, hi=10.0, when=(SWIMS,))
    undulation: float = param(0.06, "body undulation amplitude relative to body length (off while a "
                              "clip plays)", lo=0.0, hi=0.5)
    clip: str = param("", 'animation clip of a rigged glTF: "" auto (a clip named *swim*, else the first), '
                      '"none" the rest pose, a clip name or its index')
    clip_speed: float = param(1.0, "playback speed of the clip", lo=0.0, hi=100.0, when=(CLIP_PLAYS,))
    clip_offset: float = param(0.0, "the clip plays at t * clip_speed + clip_offset, looping", unit="s",
                               lo=-86400.0, hi=86400.0, when=(CLIP_PLAYS,))
    fit: float = param(0.0, "> 0: scaled so the longest side of the rest pose is fit m, centred on "
                       "position (scale multiplies on top); 0: the model's own units", unit="m",
                       lo=0.0, hi=1000.0)
    seed: int = param(0, "seed of this object's swim path", lo=0, hi=2**31 - 1, when=(SWIMS,))
    visible: bool = param(True, "draw this object")


SECTIONS = {
    "video": VideoParams,
    "camera": CameraParams,
    "lighting": LightingParams,
    "fog": FogParams,
    "water": WaterParams,
    "caustics": CausticsParams,
    "godrays": GodraysParams,
    "particles": ParticlesParams,
    "output": OutputParams,
    "camera_match": CameraMatchParams,
}


@dataclass
class Scene:
    """A whole scene: one instance of every section plus the list of objects."""

    video: VideoParams = field(default_factory=VideoParams)
    camera: CameraParams = field(default_factory=CameraParams)
    lighting: LightingParams = field(default_factory=LightingParams)
    fog: FogParams = field(default_factory=FogParams)
    water: WaterParams = field(default_factory=WaterParams)
    caustics: CausticsParams = field(default_factory=CausticsParams)
    godrays: GodraysParams = field(default_factory=GodraysParams)
    particles: ParticlesParams = field(default_factory=ParticlesParams)
    output: OutputParams = field(default_factory=OutputParams)
    camera_match: CameraMatchParams = field(default_factory=CameraMatchParams)
    objects: list = field(default_factory=list)
    base_dir: Path = field(default_factory=Path.cwd, repr=False, compare=False)
    #: The TOML file this scene was read from (for error messages), or None.
    source_file: Path | None = field(default=None, repr=False, compare=False)
    #: Parameters given explicitly, ``{"section.key" or "objects.N.key": "file" | "command line"}``:
    #: a scene file's values that differ from the default (a preset saved from the window lists
    #: every parameter), and every ``--set`` or flag. :func:`~uwmr.scene.catalog.overridden` warns about these.
    given: dict = field(default_factory=dict, repr=False, compare=False)

    def where(self, key: str) -> str:
        """``FILE: key`` for a message about parameter ``key`` (just ``key`` for a built scene)."""
        return f"{self.source_file}: {key}" if self.source_file is not None else key

    def copy(self) -> "Scene":
        return copy.deepcopy(self)

    def resolve(self, p: str) -> Path:
        """A path from the scene, relative to the scene file's folder."""
        path = Path(p)
        try:
            path = path.expanduser()
        except RuntimeError:  # "~name" of a user that does not exist: a plain relative name then
            pass
        return path if path.is_absolute() else (self.base_dir / path)

    def to_dict(self) -> dict:
        d = {name: dataclasses.asdict(getattr(self, name)) for name in SECTIONS}
        d["objects"] = [dataclasses.asdict(o) for o in self.objects]
        return d


#: Sections that only the underwater mode draws (paper §3.2).
UNDERWATER_SECTIONS = ("fog", "water", "caustics", "godrays", "particles")
#: The conditions of a section's parameters that name none of their own (``when=None``); a
#: section's ``enabled`` switch names its own (it does not need itself).
SECTION_WHEN = {
    "lighting": (NOT_NAIVE,),
    "fog": UNDERWATER + (FOG_ON,),
    "water": UNDERWATER + (WATER_USED,),
    "caustics": UNDERWATER + (WATER_USED,),
    "godrays": UNDERWATER + (GODRAYS_ON,),
    "particles": UNDERWATER + (PARTICLES_ON,),
}


def meta(key: str) -> dict:
    """The metadata (doc, unit, lo, hi, choices, rebuild, length, when) of parameter ``key``
    (``section.name`` or ``objects.N.name``), e.g. for a command-line option's choices or range."""
    return dict(_meta(key.split(".")[0], key.split(".")[-1]))


@functools.cache
def _meta(section: str, name: str):
    cls = ObjectParams if section == "objects" else SECTIONS[section]
    return {f.name: f.metadata for f in dataclasses.fields(cls)}[name]


def conditions(key: str) -> tuple:
    """The conditions (:class:`When`) under which parameter ``key`` (``section.name`` or
    ``objects.N.name``) takes effect."""
    when = _meta(key.split(".")[0], key.split(".")[-1])["when"]
    return when if when is not None else SECTION_WHEN.get(key.split(".")[0], ())


def failing(scene: Scene, key: str):  # public for the catalog's warnings (scene/catalog.py)
    """The first condition of ``key`` that ``scene`` does not meet, with the object's index; None."""
    parts = key.split(".")
    i = int(parts[1]) if parts[0] == "objects" else None
    obj = scene.objects[i] if i is not None else None
    for when in conditions(key):
        if not when.holds(scene, obj):
            return when, i
    return None


def why_inactive(scene: Scene, key: str) -> str | None:
    """What overrides parameter ``key`` in ``scene`` (e.g. ``'lighting.mode = "naive"'``), or None
    when it has an effect."""
    hit = failing(scene, key)
    return None if hit is None else hit[0].cause.format(scene=scene, i=hit[1])


def is_active(scene: Scene, key: str) -> bool:
    """Whether parameter ``key`` (``"godrays.intensity"``, ``"objects.0.swim_speed"``) has an effect
    in ``scene``: every condition of its ``when`` (or its section's) holds."""
    return failing(scene, key) is None


def effect_on(scene: Scene, section: str) -> bool:
    """Whether the underwater effect ``section`` (fog, caustics, godrays, particles) is switched on
    and takes effect: its ``enabled`` switch is active and true."""
    return is_active(scene, f"{section}.enabled") and getattr(scene, section).enabled

