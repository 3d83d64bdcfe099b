"""The one parameter schema: typed sections, TOML scene files and ``--set section.key=value``.

Every parameter is a dataclass field whose metadata carries a one-line doc, its unit, its range or
choices and whether changing it rebuilds GPU resources (``rebuild=True``) or is a cheap uniform.
The same schema drives the scene file, the command line, the toolkit panel and the tests.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, get_type_hints

from .errors import InputError, ParameterError

MODES = ("naive", "mr360", "underwater")
#: Stereo layouts of an equirect output: width : height of the whole frame, and the code the
#: shaders use (lib/equirect.glsl ``u_stereo``).
EQUIRECT_ASPECT = {"mono": 2, "top-bottom": 1, "left-right": 4}
STEREO_CODES = {"mono": 0, "top-bottom": 1, "left-right": 2}
X264_PRESETS = ("ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower",
                "veryslow", "placebo")


def eye_width(stereo: str, width: int) -> int:
    """Width (px) of one eye's image in a frame ``width`` px wide packed as ``stereo``."""
    return width // 2 if stereo == "left-right" else width


def param(default, doc, *, unit="", lo=None, hi=None, choices=None, rebuild=False, length=None):
    """A schema field: ``default`` plus its doc, unit, range (``lo``..``hi``) or ``choices``."""
    meta = dict(doc=doc, unit=unit, lo=lo, hi=hi, choices=choices, rebuild=rebuild, length=length)
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class VideoParams:
    path: str = param("", "video file or still image (jpg/png: sRGB LDR; hdr/exr: linear HDR)", rebuild=True)
    layout: str = param("mono", "stereo packing of the source; one eye is used",
                        choices=("mono", "top-bottom", "left-right"), rebuild=True)
    eye: str = param("left", "which eye of a stereo source (left = top for top-bottom)",
                     choices=("left", "right"), rebuild=True)
    loop: bool = param(True, "loop the video when a render is longer than it")
    # hi: one day; render times are float32 on the GPU and particle cycles (t / lifetime) int32
    start: float = param(0.0, "time in the video where a render starts", unit="s", lo=0.0, hi=86400.0)


@dataclass
class CameraParams:
    yaw: float = param(0.0, "0 looks at the frame centre (-Z), positive turns right", unit="deg",
                       lo=-360.0, hi=360.0)
    pitch: float = param(0.0, "positive looks up", unit="deg", lo=-90.0, hi=90.0)
    fov: float = param(90.0, "vertical field of view", unit="deg", lo=10.0, hi=150.0)
    projection: str = param("perspective", "perspective: the view of a headset; equirect: the full "
                            "360° frame (output 2:1, or 1:1 top-bottom / 4:1 left-right stereo)",
                            choices=("perspective", "equirect"))
    stereo: str = param("mono", "stereo output: equirect top-bottom/left-right (omni-directional), or "
                        "a perspective view per eye, packed the same way",
                        choices=("mono", "top-bottom", "left-right"))
    ipd: float = param(0.064, "distance between the eyes for stereo output", unit="m", lo=0.0, hi=1.0)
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
                      "underwater: mr360 plus the underwater effects", choices=MODES)
    ambient_intensity: float = param(1.0, "scale of the image-based (IBL) ambient light", lo=0.0, hi=10.0)
    detect_sun: bool = param(True, "detect the sun in every frame; false uses sun_direction")
    sun_intensity: float = param(1.0, "scale of the sun's direct light", lo=0.0, hi=20.0)
    sun_color: list = param([1.0, 1.0, 1.0], "tint of the sun's light (linear RGB)", lo=0.0, hi=10.0,
                            length=3)
    sun_direction: list = param([0.0, 1.0, 0.0], "used when detect_sun = false (points towards the light)",
                                lo=-1.0, hi=1.0, length=3)
    manual_sun_irradiance: float = param(3.0, "sun irradiance when detect_sun = false", lo=0.0, hi=100.0)
    sun_threshold_sigma: float = param(2.0, "sun detection threshold k in mu + k*sigma", lo=0.5, hi=6.0)
    sun_smoothing: float = param(0.8, "temporal smoothing of the detected sun (0 = none)", lo=0.0, hi=0.99)
    shadows: bool = param(True, "cast shadows from the sun onto the ground plane and the objects")
    shadow_strength: float = param(1.0, "how dark the shadows on the ground plane are (1 = physical)",
                                   lo=0.0, hi=1.0)
    soft_shadows: bool = param(True, "filter shadow edges over 3x3 shadow-map texels (false: 2x2, cheaper)")
    shadow_map_size: int = param(2048, "shadow map resolution", unit="px", lo=256, hi=8192, rebuild=True)
    ground_height: float = param(-1.5, "the shadow-catcher plane y", unit="m", lo=-100.0, hi=0.0)
    itm: bool = param(True, "inverse tone mapping; never applied to linear HDR input")
    itm_max_luminance: float = param(8.0, "inverse tone mapping: gain inside a large clipped region",
                                     lo=1.01, hi=1000.0)  # the expansion's g_max (analysis.itm)
    naive_ambient: float = param(0.8, "constant ambient light of the naive mode", lo=0.0, hi=10.0)


@dataclass
class FogParams:
    enabled: bool = param(True, "image-based fog (underwater mode)")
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
    enabled: bool = param(True, "caustics on the objects (underwater mode)")
    intensity: float = param(1.0, "caustic strength", lo=0.0, hi=10.0)
    resolution: int = param(512, "caustic map size", unit="px", lo=64, hi=4096, rebuild=True)
    grid: int = param(256, "ray grid size of the caustic mesh", lo=16, hi=1024, rebuild=True)
    update_every: int = param(1, "render the water and caustic map every N frames (the caustics "
                              "still move; a software renderer's budget uses 2)", lo=1, hi=30)
    focus_depth: float = param(6.0, "depth below the water surface of the plane the caustic map is "
                               "projected to (where the pattern is sharpest)", unit="m", lo=0.1, hi=1000.0)


@dataclass
class GodraysParams:
    enabled: bool = param(True, "god rays (underwater mode)")
    intensity: float = param(1.0, "god-ray strength", lo=0.0, hi=10.0)
    phase_g: float = param(0.6, "Henyey-Greenstein g: how close to the light the rays scatter",
                           lo=-0.99, hi=0.99)
    steps: int = param(32, "ray-march steps", lo=1, hi=256)
    distance: float = param(10.0, "ray-march distance from the camera", unit="m", lo=0.1, hi=1000.0)
    scale: float = param(0.25, "god-ray buffer size relative to the output", lo=0.05, hi=1.0, rebuild=True)
    bilateral: bool = param(True, "upsample the god rays depth-aware, so they end sharply at objects "
                            "(false: bilinear, cheaper on a CPU)")


@dataclass
class ParticlesParams:
    enabled: bool = param(True, "floating particles (underwater mode)")
    count: int = param(300, "number of particles", lo=0, hi=100000, rebuild=True)
    size: float = param(0.02, "particle size", unit="m", lo=0.0001, hi=1.0)
    speed: float = param(0.05, "drift speed", unit="m/s", lo=0.0, hi=10.0)
    lifetime: float = param(6.0, "seconds from fade-in to fade-out", unit="s", lo=0.1, hi=600.0)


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
                              lo=0.0, hi=100.0, length=3)
    swim_speed: float = param(0.3, "typical swim speed", unit="m/s", lo=0.0, hi=10.0)
    undulation: float = param(0.06, "body undulation amplitude relative to body length (off while a "
                              "clip plays)", lo=0.0, hi=0.5)
    clip: str = param("", 'animation clip of a rigged glTF: "" auto (a clip named *swim*, else the first), '
                      '"none" the rest pose, a clip name or its index')
    clip_speed: float = param(1.0, "playback speed of the clip", lo=0.0, hi=100.0)
    clip_offset: float = param(0.0, "the clip plays at t * clip_speed + clip_offset, looping", unit="s",
                               lo=-86400.0, hi=86400.0)
    fit: float = param(0.0, "> 0: scaled so the longest side of the rest pose is fit m, centred on "
                       "position (scale multiplies on top); 0: the model's own units", unit="m",
                       lo=0.0, hi=1000.0)
    seed: int = param(0, "seed of this object's swim path", lo=0, hi=2**31 - 1)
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
    objects: list = field(default_factory=list)
    base_dir: Path = field(default_factory=Path.cwd, repr=False, compare=False)
    #: The TOML file this scene was read from (for error messages), or None.
    source_file: Path | None = field(default=None, repr=False, compare=False)
    #: Parameters given explicitly, ``{"section.key" or "objects.N.key": "file" | "command line"}``:
    #: a scene file's values that differ from the default (a preset saved from the window lists
    #: every parameter), and every ``--set`` or flag. :func:`overridden` warns about these.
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


def _type_of(cls, name):
    return get_type_hints(cls)[name]


def coerce(cls, name: str, value: Any, where: str):
    """Check ``value`` against field ``name`` of section ``cls``; return it in the field's type."""
    fields = {f.name: f for f in dataclasses.fields(cls)}
    if name not in fields:
        raise ParameterError(f"{where}: unknown parameter; known ones: {', '.join(sorted(fields))}")
    meta = fields[name].metadata
    typ = _type_of(cls, name)

    def number(v, kind):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ParameterError(f"{where}: expected a number, got {v!r}")
        if kind is int:
            if isinstance(v, float) and not v.is_integer():
                raise ParameterError(f"{where}: expected an integer, got {v!r}")
            v = int(v)
        if kind is float:
            try:
                v = float(v)
            except OverflowError:  # an integer beyond the float range (TOML integers are unbounded)
                raise ParameterError(f"{where}: expected a finite number, got {v!r}") from None
        if isinstance(v, float) and not math.isfinite(v):
            raise ParameterError(f"{where}: expected a finite number, got {v!r}")
        lo, hi = meta["lo"], meta["hi"]
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ParameterError(f"{where}: {v!r} is out of range [{lo}, {hi}]")
        return v

    if typ is bool:
        if not isinstance(value, bool):
            raise ParameterError(f"{where}: expected true or false, got {value!r}")
        return value
    if typ in (int, float):
        return number(value, typ)
    if typ is str:
        if cls is ObjectParams and name == "clip" and isinstance(value, int) and not isinstance(value, bool):
            value = str(value)  # a clip by its index: clip = 2 or --set objects.0.clip=2
        if not isinstance(value, str):
            raise ParameterError(f"{where}: expected a string, got {value!r}")
        if meta["choices"] and value not in meta["choices"]:
            raise ParameterError(f"{where}: {value!r} is not one of {', '.join(meta['choices'])}")
        if not meta["choices"] and "\0" in value:  # a file name; no system has NUL in one
            what = "a clip name" if name == "clip" else "a file name"
            raise ParameterError(f"{where}: expected {what}, got {value!r} (with a NUL character)")
        if cls is ObjectParams and name == "model" and not value.strip():
            raise ParameterError(f"{where}: every object needs a model file")
        return value
    if typ is list:
        n = meta["length"]
        if not isinstance(value, (list, tuple)) or (n and len(value) != n):
            raise ParameterError(f"{where}: expected a list of {n} numbers, got {value!r}")
        return [number(v, float) for v in value]
    raise AssertionError(f"unhandled type {typ} for {where}")  # a schema bug, not a user mistake


def _fill(cls, table: dict, where: str, given: dict | None = None, prefix: str = ""):
    if not isinstance(table, dict):
        raise ParameterError(f"{where}: expected a table of parameters, got {table!r}")
    obj, default = cls(), cls()
    for key, value in table.items():
        setattr(obj, key, coerce(cls, key, value, f"{where}.{key}"))
        if given is not None and getattr(obj, key) != getattr(default, key):
            given[f"{prefix}{key}"] = "file"
    return obj


def _check_fov_angles(c) -> None:
    """camera.fov_angles, when given: left < right and down < up. No aspect check: the field of
    view fills the output whatever its shape, as it fills a headset's image rectangle (Monado's
    simulated HMD: 320x240 for a 0.93:1 field of view)."""
    left, right, up, down = c.fov_angles
    if not (left < right and down < up):
        raise ParameterError(f"camera.fov_angles: {c.fov_angles!r} needs left < right and down < up "
                             "(radians, left and down negative), or all 0 for yaw/pitch/fov")


def _check(scene: Scene) -> Scene:
    """Checks across fields, which one field's range cannot express."""
    for i, obj in enumerate(scene.objects):
        if not obj.model.strip():
            raise ParameterError(f"objects[{i}].model: every object needs a model file")
    if scene.fog.end <= scene.fog.start:
        raise ParameterError(f"fog.end: {scene.fog.end} must be greater than fog.start ({scene.fog.start})")
    c, o = scene.camera, scene.output
    if any(c.fov_angles):
        _check_fov_angles(c)
    if c.projection == "equirect":
        want = EQUIRECT_ASPECT[c.stereo]
        if o.width != want * o.height:
            raise ParameterError(f"output.width/height: {o.width}x{o.height} is not {want}:1, as an equirect "
                                 f"{c.stereo} frame must be (e.g. {want * 960}x960)")
    if scene.output.width % 2 or scene.output.height % 2:
        raise ParameterError(f"output.width/height: {scene.output.width}x{scene.output.height} must be even "
                             "(H.264 yuv420p)")
    return scene


def scene_from_dict(data: dict, base_dir: Path | None = None, where: str = "scene",
                    check: bool = True) -> Scene:
    """Build a :class:`Scene` from a TOML-like dict (``check=False``: without the checks across
    fields, for a caller that changes the scene further and checks it after)."""
    scene = Scene(base_dir=Path(base_dir) if base_dir else Path.cwd())
    for key, table in data.items():
        if key == "objects":
            if not isinstance(table, list):
                raise ParameterError(f"{where}: objects must be an array of tables ([[objects]])")
            scene.objects = [_fill(ObjectParams, t, f"objects[{i}]", scene.given, f"objects.{i}.")
                             for i, t in enumerate(table)]
        elif key in SECTIONS:
            setattr(scene, key, _fill(SECTIONS[key], table, key, scene.given, f"{key}."))
        else:
            raise ParameterError(f"{where}: unknown section [{key}]; known: "
                                 f"{', '.join(list(SECTIONS) + ['objects'])}")
    return _check(scene) if check else scene


def load_scene(path, check: bool = True) -> Scene:
    """Read a TOML scene file; relative paths in it are relative to its folder (``check=False``:
    skip the checks across fields, see :func:`scene_from_dict`)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(f"{path}: is a folder, expected a TOML scene file")
    if not path.is_file():
        raise InputError(f"{path}: no such scene file")
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"{path}: cannot read the scene file ({exc.strerror or exc})") from None
    try:
        text = raw.decode("utf-8-sig")  # a UTF-8 byte-order mark (Windows editors) is dropped
    except UnicodeDecodeError as exc:
        utf16 = raw[:2] in (b"\xff\xfe", b"\xfe\xff")
        line = raw[:exc.start].count(b"\n") + 1
        why = "found UTF-16" if utf16 else f"byte {exc.start} (line {line}) is not UTF-8"
        raise InputError(f"{path}: not a valid TOML scene file (expected UTF-8 text, {why})") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not a valid TOML scene file ({exc})") from None
    try:
        scene = scene_from_dict(data, base_dir=path.resolve().parent, where=str(path), check=check)
        scene.source_file = path
        return scene
    except ParameterError as exc:
        msg = str(exc)  # scene-level messages already start with the file's name
        raise ParameterError(msg if msg.startswith(f"{path}: ") else f"{path}: {msg}") from None


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        # A TOML basic string: quote and backslash escaped, and every control character (a file
        # name may hold one) as \uXXXX, which TOML refuses literally.
        return '"' + "".join(
            "\\" + ch if ch in '"\\' else f"\\u{ord(ch):04x}" if ord(ch) < 0x20 or ord(ch) == 0x7F else ch
            for ch in v) + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


def dump_scene(scene: Scene) -> str:
    """The scene as TOML text that :func:`load_scene` reads back to an equal scene."""
    lines = []
    for name in SECTIONS:
        lines.append(f"[{name}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(getattr(scene, name)).items()]
        lines.append("")
    for obj in scene.objects:
        lines.append("[[objects]]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in dataclasses.asdict(obj).items()]
        lines.append("")
    return "\n".join(lines)


def relocated(scene: Scene, folder) -> Scene:
    """A copy of ``scene`` for a file in ``folder``: its video and model paths rewritten to be
    relative to ``folder`` when they lie inside it, absolute otherwise (so they still resolve)."""
    folder = Path(folder).resolve()
    out = scene.copy()

    def move(p: str) -> str:
        if not p:
            return p
        full = scene.resolve(p).resolve()
        try:
            return str(full.relative_to(folder))
        except ValueError:
            return str(full)

    out.video.path = move(scene.video.path)
    for o in out.objects:
        o.model = move(o.model)
    out.base_dir = folder
    return out


def save_scene(scene: Scene, path) -> None:
    """Write ``scene`` as a TOML scene file at ``path`` (written under a temporary name, then
    renamed); its file paths are rewritten so that they resolve from the new file's folder."""
    path = Path(path)
    text = dump_scene(relocated(scene, path.resolve().parent))
    tmp = path.with_name(f".{path.name}.part")
    try:
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
    finally:
        if tmp.exists():
            tmp.unlink()


def apply_override(scene: Scene, text: str, check: bool = True) -> None:
    """Apply one ``section.key=value`` (value parsed as TOML; ``objects.N.key`` for objects).

    ``check=False`` skips the checks across fields (for a batch of overrides checked once after)."""
    if "=" not in text:
        raise ParameterError(f"--set {text!r}: expected section.key=value")
    dotted, raw = text.split("=", 1)
    dotted = dotted.strip()
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError as exc:
        if raw[:1] in ("'", '"'):  # meant as a TOML string, so its quotes are not part of the value
            raise ParameterError(f"{dotted}: {raw} is not a valid TOML string ({exc})") from None
        value = raw  # a bare word such as mr360 is taken as a string
    parts = dotted.split(".")
    if len(parts) == 3 and parts[0] == "objects" and parts[1].isdigit():
        i = int(parts[1])
        if i >= len(scene.objects):
            raise ParameterError(f"--set {dotted}: the scene has {len(scene.objects)} objects")
        target, name = scene.objects[i], parts[2]
        new = coerce(ObjectParams, name, value, dotted)
    elif len(parts) == 2 and parts[0] in SECTIONS:
        target, name = getattr(scene, parts[0]), parts[1]
        new = coerce(SECTIONS[parts[0]], name, value, dotted)
    else:
        raise ParameterError(f"--set {dotted}: unknown parameter; expected section.key with section one of "
                             f"{', '.join(SECTIONS)} (or objects.N.key)")
    old = getattr(target, name)
    setattr(target, name, new)
    if check:
        try:
            _check(scene)
        except ParameterError:
            setattr(target, name, old)  # a refused override leaves the scene as it was
            raise
    scene.given[".".join(parts)] = "command line"


def check_scene(scene: Scene) -> Scene:
    """The checks across fields (fog range, output size for the projection); raises ParameterError
    (naming the scene file, when the scene was read from one)."""
    try:
        return _check(scene)
    except ParameterError as exc:
        if scene.source_file is None:
            raise
        raise ParameterError(f"{scene.source_file}: {exc}") from None


#: Sections that only the underwater mode draws (paper §3.2).
UNDERWATER_SECTIONS = ("fog", "water", "caustics", "godrays", "particles")


def _keys(section: str, cls=None, but=()) -> list:
    cls = cls or SECTIONS[section]
    return [f"{section}.{f.name}" for f in dataclasses.fields(cls) if f.name not in but]


def overridden(scene: Scene) -> list[str]:
    """One message for each group of given parameters (:attr:`Scene.given`) that have no effect
    because another parameter's value overrides them, e.g. ``lighting.sun_direction`` while
    ``lighting.detect_sun = true``; the CLI prints each as a ``uwmr: warning:`` line."""
    L, rules = scene.lighting, []  # (keys, the value that overrides them, what to set instead)
    if L.mode == "naive":
        rules.append((_keys("lighting", but=("mode", "naive_ambient"))
                      + [k for s in UNDERWATER_SECTIONS for k in _keys(s)], 'lighting.mode = "naive"',
                      "lighting.mode=mr360 or underwater uses {them}"))
    else:
        rules.append((["lighting.naive_ambient"], f'lighting.mode = "{L.mode}"', "it lights the naive mode"))
        if L.detect_sun:
            rules.append((["lighting.sun_direction", "lighting.manual_sun_irradiance"],
                          "lighting.detect_sun = true", "set lighting.detect_sun=false to use {them}"))
        else:
            rules.append((["lighting.sun_threshold_sigma", "lighting.sun_smoothing"],
                          "lighting.detect_sun = false", "only the sun detection uses {them}"))
        if not L.shadows:
            rules.append((["lighting.shadow_strength", "lighting.soft_shadows", "lighting.shadow_map_size",
                           "lighting.ground_height"], "lighting.shadows = false",
                          "set lighting.shadows=true to use {them}"))
        if not L.itm:
            rules.append((["lighting.itm_max_luminance"], "lighting.itm = false", "set lighting.itm=true to use {them}"))
    if L.mode == "mr360":
        rules.append(([k for s in UNDERWATER_SECTIONS for k in _keys(s)], 'lighting.mode = "mr360"',
                       "lighting.mode=underwater uses {them}"))
    if L.mode == "underwater":
        for name in ("fog", "godrays", "particles"):
            if not getattr(scene, name).enabled:
                rules.append((_keys(name, but=("enabled",)), f"{name}.enabled = false",
                              f"set {name}.enabled=true to use {{them}}"))
        c, g = scene.caustics.enabled, scene.godrays.enabled
        if not c and not g:  # the water and its caustic map light only these two
            rules.append((_keys("water") + _keys("caustics", but=("enabled",)),
                          "caustics.enabled = false and godrays.enabled = false",
                          "the water surface and caustic map serve only these"))
        elif not c:
            rules.append((["caustics.intensity"], "caustics.enabled = false", "set caustics.enabled=true to use {them}"))
    if scene.video.layout == "mono":
        rules.append((["video.eye"], 'video.layout = "mono"', "it picks the eye of a stereo source"))
    if scene.camera.stereo == "mono":
        rules.append((["camera.ipd"], 'camera.stereo = "mono"', "it separates the eyes of a stereo output"))
    if scene.camera.projection == "equirect":
        rules.append((["camera.yaw", "camera.pitch", "camera.fov"], 'camera.projection = "equirect"',
                      "the 360° frame has every direction"))
    for i, o in enumerate(scene.objects):
        if o.animation == "none":
            rules.append(([f"objects.{i}.{k}" for k in ("swim_extent", "swim_speed", "seed")],
                          f'objects.{i}.animation = "none"', f"set objects.{i}.animation=swim to use {{them}}"))
        if o.clip.strip().lower() == "none":
            rules.append(([f"objects.{i}.clip_speed", f"objects.{i}.clip_offset"], f'objects.{i}.clip = "none"',
                          "they time the clip it plays"))
    out = []
    for keys, cause, hint in rules:
        hit = [k for k in keys if k in scene.given]
        if hit:
            one = len(hit) == 1
            hint = hint.format(them="it" if one else "them")
            out.append(f"{', '.join(hit)} {'has' if one else 'have'} no effect while {cause} ({hint})")
    return out


def describe() -> list[tuple[str, str, Any, dict]]:
    """Every parameter as (section, name, default, metadata), for --help, docs and the panel."""
    rows = []
    for name, cls in list(SECTIONS.items()) + [("objects", ObjectParams)]:
        for f in dataclasses.fields(cls):
            default = f.default_factory() if f.default is dataclasses.MISSING else f.default
            rows.append((name, f.name, default, dict(f.metadata)))
    return rows
