"""``uwmr orientation VIDEO``: the filming camera's orientation per video frame, as the renderer
takes it (:func:`uwmr.estimators.motion.scene_track`), printed or written as a track file that
``video.track`` reads back."""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from ..scene import meta
from .estimates import source_options, source_scene

#: The parameters ``uwmr orientation`` reads.
ORIENTATION_KEYS = ("video.motion", "video.track", "video.orientation", "video.layout", "video.eye", "video.start")
SUFFIXES = {".json": "to_json", ".csv": "to_csv"}

DESCRIPTION = """\
The 360° camera's orientation at each frame of VIDEO, as [yaw, pitch, roll] in degrees in the senses
of video.orientation (yaw turned right, pitch looking up, roll clockwise seen from behind: the file's
pixel in camera direction f shows world direction R f, R = Ry(-yaw) Rx(pitch) Rz(-roll)).

Where it comes from ('source'), in this order: a track given with --set video.track=FILE or a fixed
--set video.orientation=[y,p,r] ('given'); the file's motion metadata ('camm': Google's CAMM track,
'gpmf': a GoPro's CORI/GRAV/GYRO, 'insv': an Insta360 trailer's gyro and accelerometer), a gyro
integrated with its tilt held by gravity; else, by default (--motion auto), estimated from the
frames ('footage': video.eye's sphere from video.start on, its up from Snell's window where it is
seen; a bar on stderr for a long clip; a camera whose turns the frames do not show, moving light
or drifting particles, is still: its first frame's orientation at every frame, level where the
window shows it within 0.3°). --motion footage estimates it even where the file has metadata,
--motion file takes the metadata or nothing ('static': the file's pose or level), --motion off
the fixed orientation. 'up' says what fixed the absolute up: 'gravity' (the
metadata's accelerometer or gravity vector), 'none' (the first frame taken as level), 'given',
'file-pose', 'snell-window'. The heading of a metadata track is counted from the first frame (yaw 0 there).

-o TRACK writes the track (CSV or JSON, by its suffix) whole or not at all; a render reads it back
with --set video.track=TRACK instead of estimating again.
"""


def register(sub) -> None:
    """Add ``orientation`` to the subparsers ``sub``."""
    p = sub.add_parser("orientation", help="the camera's orientation per frame (metadata, footage or given)",
                       description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("input", type=Path, metavar="VIDEO")
    form = p.add_mutually_exclusive_group()
    form.add_argument("--json", action="store_true",
                      help='print JSON: {"source": ..., "up": ..., "track": [[t, yaw, pitch, roll], ...]}')
    form.add_argument("--csv", action="store_true", help="print CSV: time,yaw,pitch,roll (seconds, degrees)")
    p.add_argument("-o", "--output", type=Path, metavar="TRACK",
                   help="write the track to TRACK (.csv or .json), readable back as video.track")
    p.add_argument("--motion", choices=meta("video.motion")["choices"],
                   help="the same as --set video.motion=... (default auto: the file's metadata, else "
                        "estimated from the frames; footage: estimated from the frames)")
    source_options(p, ORIENTATION_KEYS)
    p.set_defaults(func=cmd_orientation, parser=p)


def frame_times(scene) -> np.ndarray:
    """The times (seconds from the file's first frame) of every frame of the scene's video."""
    from ..video.reader import VideoSource
    # Any projection: a metadata track is read whatever the pixels are (a VR180 mesh, a flat clip).
    with VideoSource(scene.resolve(scene.video.path), layout=scene.video.layout, require_equirect=False,
                     whole=True, say=False) as source:
        if source.is_still:
            return np.zeros(1)
        n = max(1, int(source.frame_count))
        return np.arange(n) / source.fps


def cmd_orientation(args) -> int:
    from ..atomic import write_atomically
    from ..estimators.motion import scene_track
    if args.output is not None and args.output.suffix.lower() not in SUFFIXES:
        raise ParameterError(f"-o {args.output}: expected a .csv or .json track file")
    if args.motion:
        args.overrides = [f"video.motion={args.motion}", *args.overrides]
    scene = source_scene(args, "orientation", ORIENTATION_KEYS)
    times = frame_times(scene)
    track = scene_track(scene).sampled(times)
    if args.output is not None:
        text = getattr(track, SUFFIXES[args.output.suffix.lower()])()
        write_atomically(args.output, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
    if args.json:
        print(track.to_json())
    elif args.csv:
        print(track.to_csv(), end="")
    elif args.output is not None:
        print(f"{args.output}: {len(track)} frames, source {track.source}, up {track.up}")
    else:
        print(f"{args.input}: source {track.source}, up {track.up}, {len(track)} frames")
        print(f"{'time s':>9} {'yaw':>9} {'pitch':>9} {'roll':>9}")
        for t, (y, p, r) in zip(track.times, np.round(track.angles, 3) + 0.0):
            print(f"{t:9.3f} {y:+9.3f} {p:+9.3f} {r:+9.3f}")
    return 0
