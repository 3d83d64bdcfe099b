"""The ``uwmr`` command line's options: every subcommand's arguments, with the choices and ranges the
parameter schema gives (:func:`uwmr.scene.meta`). The commands themselves are in :mod:`uwmr.cli`."""

from __future__ import annotations

import argparse
from pathlib import Path

from . import __version__
from .scene import meta

DESCRIPTION = """\
uwmr blends virtual 3D objects into underwater 360° video: it lights them from the video (image-based
lighting and a detected sun), shadows them onto a ground plane by differential rendering, and adds
the light of the water. With no scene file and no --video, every command uses the built-in demo.
"""

SCENE_HELP = """\
Scene options: a TOML scene file (see README "Scene files"), then --video/--model, then --set
section.key=value overrides (values are TOML: numbers, true/false, "strings", [lists]); e.g.
  --set lighting.ambient_intensity=1.5 --set "lighting.sun_direction=[0,1,0]" --set lighting.detect_sun=false
"""

#: The parameters ``uwmr camera`` reads.
CAMERA_KEYS = ("video.layout", "video.eye", "video.start")
DETECT_SUN_KEYS = ("video.layout", "video.eye", "video.start", "video.orientation", "lighting.itm",
                   "lighting.itm_max_luminance", "lighting.sun_threshold_sigma")


def scene_args(p: argparse.ArgumentParser) -> None:
    """The scene options every rendering command takes (choices from the schema)."""
    p.add_argument("scene", nargs="?", type=Path, help="TOML scene file (default: the built-in demo)")
    p.add_argument("--video", type=Path, help="360° video or image to use instead of the scene's "
                   "(packed as the scene file's video.layout says; without one as the file's "
                   "metadata or aspect says; --set video.layout=top-bottom to say so yourself)")
    p.add_argument("--model", action="append", default=[], type=Path, metavar="PATH",
                   help="add a glTF/GLB/OBJ model in front of the camera (repeatable)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="override a scene parameter, e.g. --set fog.end=20 (repeatable)")
    p.add_argument("--mode", choices=meta("lighting.mode")["choices"], help="lighting mode")
    p.add_argument("--yaw", type=float, help="view yaw in degrees (0 = frame centre, + right)")
    p.add_argument("--pitch", type=float, help="view pitch in degrees (+ up)")
    p.add_argument("--fov", type=float, help="vertical field of view in degrees")
    p.add_argument("--projection", choices=meta("camera.projection")["choices"],
                   help="perspective view, or the full 360° equirect frame (default size: the source's)")
    p.add_argument("--stereo", choices=meta("camera.stereo")["choices"],
                   help="stereo output: equirect top-bottom/left-right (omni-directional), or a "
                        "perspective view per eye, packed the same way (left eye on top / on the left)")
    p.add_argument("--size", metavar="WxH", help="output size, e.g. 1280x720")


def build_parser(commands: dict) -> argparse.ArgumentParser:
    """The ``uwmr`` parser; ``commands`` maps each subcommand (``"detect_sun"`` for detect-sun) to
    the function that runs it."""
    parser = argparse.ArgumentParser(prog="uwmr", description=DESCRIPTION,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"uwmr {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    fmt = argparse.RawDescriptionHelpFormatter
    p = sub.add_parser("render", help="render the scene to an H.264 or HEVC MP4 video", epilog=SCENE_HELP,
                       formatter_class=fmt,
                       description="Render the composited view to an MP4 (H.264 or HEVC: output.codec), with a "
                                   "progress bar. The file appears at OUT only when it is complete.")
    scene_args(p)
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.mp4", help="output video")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--frames", type=int, help="number of frames to render")
    length.add_argument("--duration", type=float, help="seconds to render (default: the video's length, "
                                                        "5 s for a still image)")
    p.add_argument("--fps", type=float, help="output frame rate (default: output.fps)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--progress-lines", action="store_true", help=argparse.SUPPRESS)
    split = p.add_argument_group("more machines (Ray; pip install 'uwmr[cluster]')")
    split.add_argument("--workers", type=int, metavar="N",
                       help="split the render into time chunks over N local Ray workers (the frames "
                            "are those of one process)")
    split.add_argument("--cluster", metavar="ADDRESS",
                       help="use the existing Ray cluster at ADDRESS (ray start --head prints it)")
    split.add_argument("--chunk-frames", type=int, metavar="K",
                       help="frames a chunk (default: two chunks a worker, at least 30 frames each)")
    split.add_argument("--ship-inputs", action="store_true",
                       help="send the video and models to the workers through Ray (no shared storage)")
    split.add_argument("--gpus-per-worker", type=float, metavar="G",
                       help="GPUs Ray reserves for each chunk; it renders on the one it is given")
    p.set_defaults(func=commands["render"], parser=p)

    p = sub.add_parser("still", help="render one frame to a PNG", epilog=SCENE_HELP, formatter_class=fmt,
                       description="Render one composited frame at --time to a PNG.")
    scene_args(p)
    p.add_argument("-o", "--output", required=True, type=Path, metavar="OUT.png", help="output image")
    p.add_argument("--time", type=float, default=0.0, help="time in the video, seconds (default 0)")
    p.set_defaults(func=commands["still"], parser=p)

    p = sub.add_parser("view", help="open the Underwater Toolkit window", epilog=SCENE_HELP,
                       formatter_class=fmt,
                       description="Open the toolkit window: the video plays with the composited view; "
                                   "every parameter is tunable live (grouped as the paper's Figure 7), "
                                   "with modes, effect toggles, debug views, objects, presets (the same "
                                   "TOML as render/still) and export. Drop a video, image, model or "
                                   ".toml on the window to load it; drag to look, wheel to zoom, click to "
                                   "drop food, drag a fish to move it.")
    scene_args(p)
    p.add_argument("--screenshot", type=Path, metavar="OUT.png", help="save the whole window at the end")
    p.add_argument("--frames", type=int, help="run this many frames, then exit (and print frame times)")
    p.add_argument("--preview-scale", type=float, metavar="S",
                   help="preview resolution relative to output.width/height (default 1, or 0.5 on a "
                        "software renderer)")
    p.add_argument("--drop", action="append", default=[], type=Path, metavar="PATH",
                   help=argparse.SUPPRESS)
    p.add_argument("--export", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--seconds", type=float, help=argparse.SUPPRESS)     # soak runs
    p.add_argument("--stats-json", type=Path, help=argparse.SUPPRESS)  # soak runs
    p.set_defaults(func=commands["view"], parser=p)

    p = sub.add_parser("textures", help="write the textures generated for one frame (.npy + PNG)",
                       epilog=SCENE_HELP, formatter_class=fmt,
                       description="Write the per-frame textures at --time as float32 .npy with PNG "
                                   "previews: ibl_radiance (32x64x3, the IBL that lights the objects, sun "
                                   "removed), fog (8x16x3, paper eq. 2), water_height and water_normal "
                                   "(water.resolution²), caustics (caustics.resolution², 1 = flat water), "
                                   "and sun.json (the detected sun and the light used).")
    scene_args(p)
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="output folder")
    p.add_argument("--time", type=float, default=0.0, help="time in the video, seconds (default 0)")
    p.set_defaults(func=commands["textures"], parser=p)

    p = sub.add_parser("detect-sun", help="detect the sun in a 360° image or video frame",
                       description="Find the main light in an equirectangular image: the brightest distinct "
                                   "region (threshold mu + 2 sigma of luminance), its direction, colour and "
                                   "intensity; 'no sun' when nothing stands out.")
    p.add_argument("input", type=Path, metavar="IMAGE_OR_VIDEO")
    p.add_argument("--time", type=float, default=0.0, help="frame time for a video, seconds (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="as for still: " + ", ".join(DETECT_SUN_KEYS) + ", e.g. --set video.layout=top-bottom")
    p.add_argument("--layout", choices=meta("video.layout")["choices"],
                   help="the same as --set video.layout=... (default auto: the file's metadata, else its aspect)")
    p.add_argument("--no-itm", action="store_true", help="skip inverse tone mapping of 8-bit input")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=commands["detect_sun"], parser=p)

    p = sub.add_parser("camera", help="estimate the footage's grain and blur (camera matching)",
                       description="The noise of the footage (standard deviation in 8-bit levels at three "
                                   "brightness levels, from its flat regions) and its blur (a Gaussian sigma "
                                   "in source pixels, from its edges; top and bottom half), as "
                                   "camera_match.mode = auto applies them to the objects.")
    p.add_argument("input", type=Path, metavar="VIDEO")
    p.add_argument("--time", type=float, default=0.0, help="frame time for a video, seconds (default 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="as for still: " + ", ".join(CAMERA_KEYS))
    p.add_argument("--layout", choices=meta("video.layout")["choices"],
                   help="the same as --set video.layout=... (default auto: the file's metadata, else its aspect)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=commands["camera"], parser=p)

    p = sub.add_parser("particles", help="estimate the footage's suspended particles (particles.mode = auto)",
                       description="The footage's particles (marine snow, plankton, bubbles) from a few "
                                   "consecutive frames of one eye: blobs that stand out of the background "
                                   "and move together; their density (per steradian), diameter (FWHM, "
                                   "degrees), contrast and colour (8-bit levels above the background) and "
                                   "drift ([right, up] degrees per second, relative to the camera), as "
                                   "particles.mode = auto makes the virtual ones. A still: none.")
    p.add_argument("input", type=Path, metavar="VIDEO")
    p.add_argument("--time", type=float, default=0.0, help="first frame's time, seconds (default 0)")
    p.add_argument("--duration", type=float, default=None,
                   help="seconds of video read (default: the 6 frames of an estimate)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", dest="overrides",
                   help="as for still: " + ", ".join(CAMERA_KEYS))
    p.add_argument("--layout", choices=meta("video.layout")["choices"],
                   help="the same as --set video.layout=... (default mono)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=commands["particles"], parser=p)

    p = sub.add_parser("demo", help="render the built-in demo scene to a video",
                       description="Render the built-in demo (a real underwater 360° photo of a reef cave, "
                                   "four red-finned fish) to an MP4 and print where it is.")
    p.add_argument("-o", "--output", type=Path, default=Path("uwmr-demo.mp4"), metavar="OUT.mp4",
                   help="output video (default: uwmr-demo.mp4)")
    p.add_argument("--duration", type=float, default=6.0, help="seconds (default 6)")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=commands["demo"], parser=p)

    p = sub.add_parser("bench", help="time each pass of the pipeline on the demo scene",
                       description="Per-pass milliseconds (GPU finished after each pass, and GL timer "
                                   "queries where the driver has them), the paper's Table 1 rows (IBL "
                                   "textures, caustic map = water + caustics, god rays, fog texture, "
                                   "total) beside its GTX 1070 figures, and the unprofiled frame rate: the "
                                   "demo's look over a 3840x1920 frame with 4 and 20 models of about 14k "
                                   "triangles, once per caustic grid; --export adds export throughput.")
    p.add_argument("--size", metavar="WxH", help="output size (default 1280x720; 3840x1920 with --skinning)")
    p.add_argument("--frames", type=int, default=10, help="frames to time in each run (default 10)")
    p.add_argument("--grids", default="256,128", metavar="G[,G...]",
                   help="caustic ray grids to time, one run each (default 256,128)")
    p.add_argument("--models", type=int, help="models in the scene (default: a run with 4 and one with 20)")
    p.add_argument("--triangles", type=int, default=14000, help="triangles a model (default 14000)")
    p.add_argument("--export", action="store_true",
                   help="also time a real export of a 3840x1920 H.264 video to 1280x720, against "
                        "decoding and encoding it alone")
    p.add_argument("--export-frames", type=int, default=90, help="frames of the export run (default 90)")
    p.add_argument("--skinning", action="store_true",
                   help="instead, time the object and shadow passes with 20 fish (--models) skinned to "
                        "24 joints against the same mesh static, at 3840x1920 unless --size is given")
    p.add_argument("--workers", metavar="N[,N...]",
                   help="with --export: also split the export over N local Ray workers, one run each, "
                        "and report a chunk's overheads (needs uwmr[cluster])")
    p.add_argument("--xr", action="store_true",
                   help="instead, time a headset session on the simulated runtime (make xr-runtime): "
                        "ms per stereo frame, per-frame and per-eye parts, frames missed, at the "
                        "runtime's eye size and at 1832x1920 (Quest 3), and the real-time figures of "
                        "the loop as a headset runs it")
    p.add_argument("--eye-size", action="append", metavar="WxH|runtime", dest="eye_sizes",
                   help="with --xr: the eye sizes to time, one session each (repeat the flag; default "
                        "the runtime's recommended size and 1832x1920)")
    p.add_argument("--live", action="store_true",
                   help="instead, play a video through the live pipeline (headset and window) on a "
                        "fake 90 Hz display clock, headless: frame time median/p99/max, the render "
                        "thread's CPU time, late video frames, uploads and analyses per video frame, "
                        "the workers' time per video frame")
    p.add_argument("--video", type=Path, metavar="PATH",
                   help="with --live or --xr: the video to play (default: the bench's 3840x1920 "
                        "video for --live, the demo photo for --xr)")
    p.add_argument("--projection", choices=meta("camera.projection")["choices"],
                   help="time this projection (default perspective); equirect needs a 2:1 --size, or "
                        "1:1 / 4:1 with --stereo")
    p.add_argument("--stereo", choices=meta("camera.stereo")["choices"],
                   help="time stereo output packed this way (equirect: omni-directional stereo)")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=commands["bench"], parser=p)

    from .xr.cli import add_parser as add_xr
    add_xr(sub, scene_args, SCENE_HELP, fmt, commands["xr"])
    return parser
