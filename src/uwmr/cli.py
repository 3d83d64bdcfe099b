"""The ``uwmr`` command line: one thin function per subcommand over :mod:`uwmr.api`."""

from __future__ import annotations

import argparse
import json
import logging
import sys
import warnings
from pathlib import Path

from .cli_parser import CAMERA_KEYS, DETECT_SUN_KEYS, build_parser
from .errors import ParameterError, UwmrError
from .scene import meta

EXIT_ERROR = 2
EXIT_INTERRUPTED = 130   # 128 + SIGINT, as a shell reports Ctrl-C
EXIT_TERMINATED = 143    # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like Ctrl-C so every writer cleans up the same way."""


def _on_sigterm(signum, frame):
    raise Terminated()

MAX_TIME = meta("video.start")["hi"]  # s: a day of video, as video.start allows


def _check_time(flag: str, value, positive: bool = False) -> None:
    import math
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or value > MAX_TIME or (positive and value <= 0):
        want = "greater than 0" if positive else "from 0"
        raise ParameterError(f"{flag} {value!r}: expected a number of seconds {want} up to {MAX_TIME:g}")


def _scene(args):
    from .api import build_scene
    _check_time("--time", getattr(args, "time", None))
    _check_time("--duration", getattr(args, "duration", None), positive=True)
    fps, fps_meta = getattr(args, "fps", None), meta("output.fps")
    if fps is not None and not (fps_meta["lo"] <= fps <= fps_meta["hi"]):
        raise ParameterError(f"--fps {fps!r}: expected {fps_meta['lo']:g} to {fps_meta['hi']:g} frames per second")
    from .scene import overridden
    scene = build_scene(args.scene, args.video, args.model, args.overrides,
                        camera=dict(yaw=args.yaw, pitch=args.pitch, fov=args.fov, projection=args.projection,
                                    stereo=args.stereo), size=args.size,
                        mode=args.mode, fps=getattr(args, "fps", None))
    for message in overridden(scene):
        print(f"uwmr: warning: {message}", file=sys.stderr)
    return scene


class _Progress:
    """A tqdm bar on stderr, opened at the first frame so that an error before it prints alone.

    With ``lines``, ``progress DONE TOTAL`` lines on stdout instead (for the viewer's export).
    ``note`` (which encoder and decoder) is printed with the first frame, above the bar."""

    def __init__(self, desc: str, quiet: bool, lines: bool = False, note: str = ""):
        self.desc, self.quiet, self.bar, self.lines, self.note = desc, quiet, None, lines, note

    def __call__(self, done: int, total: int) -> None:
        if self.note:
            if self.lines:
                print(f"codecs {self.note}", flush=True)
            elif not self.quiet:
                print(f"uwmr: {self.note}", file=sys.stderr, flush=True)
            self.note = ""
        if self.lines:
            print(f"progress {done} {total}", flush=True)
            return
        if self.quiet:
            return
        if self.bar is None:
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit="frame", desc=self.desc, file=sys.stderr)
        self.bar.update(done - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _render(scene, output, quiet, desc, frames=None, duration=None, lines=False, **split) -> Path:
    from .api import render_video
    progress = _Progress(desc, quiet, lines, note=_codec_note(scene))
    if lines and split:
        split["chunk_progress"] = lambda k, done, n: print(f"chunk {k} {done} {n}", flush=True)
    try:
        return render_video(scene, output, frames=frames, duration=duration, progress=progress, **split)
    finally:
        progress.close()


def _codec_note(scene) -> str:
    """Which encoder (and, for a video source, decoder) a render uses and why, for the progress
    output: ``encode: HEVC 8-bit, libx265 (software): no working NVENC (...)``."""
    from .export import decoder_for, encoding_for
    from .video.file_kinds import STILL_EXTENSIONS
    text = f"encode: {encoding_for(scene).describe()}"
    if scene.video.path and Path(scene.video.path).suffix.lower() not in STILL_EXTENSIONS:
        decoder, why = decoder_for(scene)
        text += f"; decode: {decoder}" + (f": {why}" if why else "")
    return text


def _split_args(args) -> dict:
    """The chunked-render options given (none: a one-process render)."""
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers {args.workers}: expected at least 1")
    if args.chunk_frames is not None and args.chunk_frames < 1:
        raise ParameterError(f"--chunk-frames {args.chunk_frames}: expected at least 1")
    if args.gpus_per_worker is not None and not args.gpus_per_worker >= 0:
        raise ParameterError(f"--gpus-per-worker {args.gpus_per_worker}: expected a number >= 0")
    if args.workers is None and args.cluster is None:
        extra = [f for f, v in (("--chunk-frames", args.chunk_frames), ("--ship-inputs", args.ship_inputs),
                                ("--gpus-per-worker", args.gpus_per_worker)) if v]
        if extra:
            raise ParameterError(f"{extra[0]}: only with --workers N or --cluster ADDRESS")
        return {}
    split = dict(workers=args.workers, cluster=args.cluster, chunk_frames=args.chunk_frames,
                 ship_inputs=args.ship_inputs)
    if args.gpus_per_worker:
        split["gpus_per_worker"] = args.gpus_per_worker
    return split


def cmd_render(args) -> int:
    split = _split_args(args)
    out = _render(_scene(args), args.output, args.quiet, "render", args.frames, args.duration,
                  args.progress_lines, **split)
    print(f"wrote {out}")
    return 0


def cmd_still(args) -> int:
    from .api import render_still
    scene = _scene(args)
    render_still(scene, args.output, t=args.time)
    print(f"wrote {args.output}")
    return 0


def cmd_textures(args) -> int:
    from .api import write_textures
    written = write_textures(_scene(args), args.output, t=args.time)
    print(f"wrote {len(written)} files to {args.output}: "
          + ", ".join(sorted(written)))
    return 0


def cmd_view(args) -> int:
    from .viewer.window import run
    if args.frames is not None and args.frames < 1:
        raise ParameterError(f"--frames {args.frames}: expected at least 1")
    if args.screenshot is not None:
        from .api import check_output
        check_output(args.screenshot, (".png",))
    if args.preview_scale is not None and not 0.1 <= args.preview_scale <= 1.0:
        raise ParameterError(f"--preview-scale {args.preview_scale}: expected a number in [0.1, 1]")
    stats = run(_scene(args), args.scene, screenshot=args.screenshot, frames=args.frames,
                drop=args.drop, export=args.export, preview_scale=args.preview_scale,
                seconds=args.seconds)
    if args.stats_json is not None:
        args.stats_json.write_text(json.dumps(stats, indent=2) + "\n")
    if args.screenshot is not None:
        print(f"wrote {args.screenshot}")
    if args.frames is not None:
        print(f"{stats['frames']} frames: {stats['mean_frame_ms']:.1f} ms a frame on average "
              f"(median {stats['median_frame_ms']:.1f}), preview render {stats['mean_render_ms']:.1f} ms")
        if args.export is not None:
            print(f"frames drawn during the export: {stats['export_frames']}")
        for e in stats["errors"]:
            print(f"shown in the window: {e}")
    return 0


def cmd_demo(args) -> int:
    from .api import demo_scene
    _check_time("--duration", args.duration, positive=True)  # the same rule as render's
    out = _render(demo_scene(), args.output, args.quiet, "demo", duration=args.duration)
    print(f"wrote {Path(out).resolve()}")
    return 0


def _frame_of(args, command: str, keys: tuple):
    """(scene, RGB frame at --time) of a one-frame command on a video (detect-sun, camera): only
    the ``keys`` may be --set; --layout is an alias of --set video.layout=... (as for still)."""
    from .api import build_scene, check_time, open_video
    _check_time("--time", args.time)
    for text in args.overrides:
        if text.split("=", 1)[0].strip() not in keys:
            raise ParameterError(f"--set {text.split('=', 1)[0].strip()}: {command} reads only "
                                 f"{', '.join(keys)}")
    layout = [f"video.layout={args.layout}"] if args.layout else []
    scene = build_scene(None, video=args.input, overrides=layout + args.overrides)
    with open_video(scene) as source:
        check_time(scene, source, args.time)
        return scene, source.frame_at(scene.video.start + args.time)[..., :3]


def cmd_detect_sun(args) -> int:
    from .analysis import detect_sun
    from .export import levelled_frame
    scene, image = _frame_of(args, "detect-sun", DETECT_SUN_KEYS)
    image = levelled_frame(scene, image)  # level and 2:1, as the renderer's analysis sees it
    L = scene.lighting
    sun = detect_sun(image, itm=L.itm and not args.no_itm, max_luminance=L.itm_max_luminance,
                     sigma_k=L.sun_threshold_sigma)
    from .analysis.shadows import sun_energy
    _, shadows, source = sun_energy(image, itm=L.itm and not args.no_itm,
                                    max_luminance=L.itm_max_luminance, sigma_k=L.sun_threshold_sigma)
    energy = {**shadows.to_dict(), "source": source}
    if args.json:
        print(json.dumps({**sun.to_dict(), "energy": energy}, indent=2))
    elif sun.found:
        print(f"sun: elevation {sun.elevation_deg:+.1f}°, azimuth {sun.azimuth_deg:+.1f}°, "
              f"direction ({sun.direction[0]:+.3f}, {sun.direction[1]:+.3f}, {sun.direction[2]:+.3f}), "
              f"colour ({sun.color[0]:.2f}, {sun.color[1]:.2f}, {sun.color[2]:.2f}), "
              f"intensity {sun.intensity:.3g}")
        if source == "shadows":
            print(f"sun from shadows: intensity {energy['intensity']:.3g} ({shadows.pairs} lit/shadow pairs)")
        else:
            print(f"sun's energy from: {source} (shadows: {shadows.reason})")
    else:
        print("no sun: nothing in the frame stands out as a light source")
    return 0


def cmd_camera(args) -> int:
    """The footage's grain and blur (issue 19), as camera matching estimates them."""
    from .analysis.camera_match import estimate_camera
    _, image = _frame_of(args, "camera", CAMERA_KEYS)
    est = estimate_camera(image)
    levels = (64.0, 128.0, 192.0)
    if args.json:
        d = est.to_dict()
        d["noise_at"] = {str(int(v)): {"luma": round(float(est.noise_at(v)), 3),
                                        "rgb": [round(float(est.noise_at(v, c)), 3) for c in range(3)]}
                         for v in levels}
        print(json.dumps(d, indent=2))
    else:
        noise = ", ".join(f"{est.noise_at(v):.2f} at {int(v)}" for v in levels)
        print(f"noise (luma σ, 8-bit levels): {noise}")
        print(f"blur (Gaussian σ, source px): {est.blur:.2f} (top half {est.blur_top:.2f}, bottom half "
              f"{est.blur_bottom:.2f}; {est.edges[0]} + {est.edges[1]} edges)"
              + (" along x {:.2f}, along y {:.2f}".format(*est.blur_xy) if est.blur_xy[0] != est.blur_xy[1] else ""))
        print(f"blur from: {est.blur_from} ({est.blur_why})")
    return 0


def cmd_particles(args) -> int:
    """The footage's suspended particles (issue 26), as particles.mode = auto estimates them."""
    from .analysis.particles import estimate_particles
    from .api import build_scene, check_time, open_video
    from .render.particle_match import FRAMES
    _check_time("--time", args.time)
    _check_time("--duration", args.duration, positive=True)
    for text in args.overrides:
        if text.split("=", 1)[0].strip() not in CAMERA_KEYS:
            raise ParameterError(f"--set {text.split('=', 1)[0].strip()}: particles reads only "
                                 f"{', '.join(CAMERA_KEYS)}")
    layout = [f"video.layout={args.layout}"] if args.layout else []
    scene = build_scene(None, video=args.input, overrides=layout + args.overrides)
    with open_video(scene) as source:
        check_time(scene, source, args.time)
        t0 = scene.video.start + args.time
        n = FRAMES if args.duration is None else max(FRAMES, int(round(args.duration * source.fps)))
        end = source.duration if source.duration > 0 and not source.is_still else float("inf")
        times = [t0 + k / source.fps for k in range(n) if t0 + k / source.fps < end - 1e-6]
        frames = [source.frame_at(t)[..., :3] for t in times]
    if source.is_still:  # one image, whatever the times: nothing moves
        times = [t0] * len(frames)
    est = estimate_particles(frames, times)
    if args.json:
        print(json.dumps(est.to_dict(), indent=2))
    else:
        print(est.summary())
        if est.found:
            c = est.color
            print(f"colour above the background (8-bit levels): ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}); "
                  f"estimate took {est.seconds * 1000:.0f} ms on a {est.size[0]}x{est.size[1]} eye")
    return 0


def _int_list(text: str, flag: str) -> list:
    try:
        values = [int(g) for g in text.split(",")]
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: expected comma-separated integers, e.g. 256,128") from None
    if not values or min(values) < 1:
        raise ParameterError(f"{flag} {text!r}: expected positive integers")
    return values


def cmd_bench(args) -> int:
    from .api import parse_size
    from .bench import run_bench
    grids = _int_list(args.grids, "--grids")
    if args.size is None:
        args.size = "3840x1920" if args.skinning else "1280x720"
    models = [args.models] if args.models is not None else [4, 20]
    if args.frames < 1:
        raise ParameterError(f"--frames {args.frames}: expected at least 1")
    if args.models is not None and not 0 <= args.models <= 200:
        raise ParameterError(f"--models {args.models}: expected 0 to 200")
    if not 100 <= args.triangles <= 2_000_000:
        raise ParameterError(f"--triangles {args.triangles}: expected 100 to 2000000")
    parse_size(args.size)
    if args.xr:
        from .xr.bench import QUEST3_EYE, bench_xr, print_bench
        sizes = [None if e == "runtime" else parse_size(e, "--eye-size") for e in args.eye_sizes or ()]
        result = bench_xr(sizes=tuple(sizes) or (None, QUEST3_EYE), frames=args.frames, video=args.video)
        print(json.dumps(result, indent=2)) if args.json else print_bench(result)
        return 0
    if args.live:
        from .bench import run_live_bench
        from .render.playback import print_live
        result = run_live_bench(video=args.video, frames=max(9, 9 * args.frames))
        if args.json:
            print(json.dumps(result, indent=2))
        else:
            print(f"renderer: {result['renderer']}; {result['video']}, two {result['eye_size']} eyes, "
                  f"a fake {result['display_hz']:.0f} Hz display clock")
            print_live(result["figures"])
        return 0
    if args.skinning:
        return _bench_skinning(args)
    if args.workers is not None:
        return _bench_workers(args, _int_list(args.workers, "--workers"))
    view = [f"camera.{k}={v}" for k, v in (("projection", args.projection), ("stereo", args.stereo)) if v]
    result = run_bench(size=args.size, frames=args.frames, grids=grids, models=models,
                       triangles=args.triangles, export=args.export, export_frames=args.export_frames,
                       overrides=view)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"renderer: {result['renderer']}")
    print(f"video {result['video']}, output {result['width']}x{result['height']}, "
          f"{result['triangles_per_model']} triangles a model, {result['frames']} frames a run")
    runs = result["runs"]
    head = "".join(f"  {r['models']:>2}m g{r['caustic_grid']:<4}" for r in runs)
    print(f"  {'pass (ms)':<14}{head}")
    for name in runs[0]["passes_ms"]:
        print(f"  {name:<14}" + "".join(f"{r['passes_ms'].get(name, 0.0):11.2f}" for r in runs))
    print(f"  {'Table 1 (ms)':<14}{head}    paper (GTX 1070)")
    for row, paper in result["paper_table1_ms"].items():
        print(f"  {row:<14}" + "".join(f"{r['table1_ms'][row]:11.2f}" for r in runs) + f"{paper:14.3f}")
    print(f"  {'rows (ms)':<14}{head}")
    for row in runs[0]["rows_ms"]:
        print(f"  {row:<14}" + "".join(f"{r['rows_ms'][row]:11.2f}" for r in runs))
    print(f"  {'frame':<14}" + "".join(f"{r['frame_ms']:11.2f}" for r in runs) + "    (unprofiled)")
    print(f"  {'fps':<14}" + "".join(f"{r['fps']:11.1f}" for r in runs))
    if runs[0]["gpu_timer_ms"]:
        print("  GL timer query (ms):")
        for name in runs[0]["gpu_timer_ms"]:
            print(f"  {name:<14}" + "".join(f"{r['gpu_timer_ms'].get(name, 0.0):11.2f}" for r in runs))
    if "export" in result:
        e = result["export"]
        print(f"export: {e['source']} -> {e['output']}")
        print(f"  export {e['export_fps']:.1f} fps, decode + encode alone {e['decode_encode_only_fps']:.1f} fps, "
              f"ratio {e['ratio']:.2f}")
        print("  per frame: " + ", ".join(f"{k} {v:.1f} ms" for k, v in e["split_ms_per_frame"].items()))
    return 0


def _bench_skinning(args) -> int:
    from .bench import run_skinning_bench
    result = run_skinning_bench(size=args.size, models=args.models if args.models is not None else 20,
                                frames=args.frames, triangles=args.triangles)
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    print(f"renderer: {result['renderer']}")
    print(f"{result['models']} fish of {result['triangles_per_model']} triangles at {result['size']}, "
          f"skinned to {result['joints']} joints vs static, {args.frames} frames")
    print(f"  {'pass (ms)':<12}{'static':>10}{'skinned':>10}{'ratio':>8}")
    for p in ("objects", "shadow"):
        st, sk = result["runs"]["static"][f"{p}_ms"], result["runs"]["skinned"][f"{p}_ms"]
        print(f"  {p:<12}{st:10.2f}{sk:10.2f}{result['ratio'][p]:8.2f}")
    print(f"  {'frame':<12}{result['runs']['static']['frame_ms']:10.2f}"
          f"{result['runs']['skinned']['frame_ms']:10.2f}")
    return 0


def _bench_workers(args, workers) -> int:
    """``bench --export --workers 1,2``: one-process and split exports, and a chunk's overheads."""
    from .api import parse_size
    from .bench import run_workers_bench
    from .distributed.runtime import require_ray
    if not args.export:
        raise ParameterError("--workers: only with --export (it times split exports)")
    require_ray()
    r = run_workers_bench(workers, frames=args.export_frames, size=parse_size(args.size))
    if args.json:
        print(json.dumps(r, indent=2))
        return 0
    print(f"export: {r['source']} -> {r['output']}")
    print(f"  one process: {r['one_process_s']:.1f} s, {r['one_process_fps']:.2f} fps")
    for run in r["runs"]:
        print(f"  {run['workers']} workers, {run['chunks']} chunks: {run['wall_s']:.1f} s, {run['fps']:.2f} fps "
              f"(x{run['speedup']:.2f}); Ray start {run['runtime_start_s']:.1f} s, a chunk's start-up "
              f"{run['chunk_startup_s']:.2f} s and seek + warm-up {run['chunk_warmup_s']:.2f} s, "
              f"{run['chunk_render_fps']:.2f} fps inside a chunk, join {run['join_s']:.2f} s")
    return 0


def _print_warnings(caught) -> None:
    """Input warnings (corrupt frames replaced, NaN pixels, missing textures) and values another
    setting overrides, as one line each."""
    from .errors import InputWarning, OverrideWarning
    seen = set()
    for w in caught:
        if not isinstance(w.message, (InputWarning, OverrideWarning)):
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
        elif str(w.message) not in seen:
            seen.add(str(w.message))
            print(f"uwmr: warning: {w.message}", file=sys.stderr)


def _unrecognized(parser: argparse.ArgumentParser, unknown: list) -> None:
    import difflib
    options = [o for a in parser._actions for o in a.option_strings if a.help != argparse.SUPPRESS]
    message = f"unrecognized arguments: {' '.join(unknown)}"
    flag = next((u.split("=", 1)[0] for u in unknown if u.startswith("--")), None)
    near = difflib.get_close_matches(flag, options, n=1) if flag else []
    parser.error(message + (f" (did you mean {near[0]}?)" if near else ""))


def cmd_xr(args) -> int:
    """``uwmr xr``: the scene in an OpenXR headset (:mod:`uwmr.xr.cli`)."""
    from .xr.cli import cmd_xr as run_xr
    return run_xr(args, _scene)


class _InfoLines(logging.Handler):
    """The library's info lines (logger ``uwmr``: what a video's metadata says) as ``uwmr: ...`` on stderr."""

    def emit(self, record):
        print(f"uwmr: {record.getMessage()}", file=sys.stderr)


def main(argv=None) -> int:
    parser = build_parser({"render": cmd_render, "still": cmd_still, "view": cmd_view, "textures": cmd_textures,
                           "detect_sun": cmd_detect_sun, "camera": cmd_camera, "demo": cmd_demo,
                           "particles": cmd_particles,
                           "bench": cmd_bench, "xr": cmd_xr})
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        # The subcommand's usage, not the top level's, and the nearest option it has.
        _unrecognized(getattr(args, "parser", parser), unknown)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_ERROR
    import signal
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (an embedding program): leave its handler alone
        pass
    info = _InfoLines(logging.INFO)
    logger = logging.getLogger("uwmr")
    logger.addHandler(info)
    logger.setLevel(logging.INFO)
    try:
        with warnings.catch_warnings(record=True) as caught:
            try:
                return args.func(args)
            finally:
                _print_warnings(caught)
    except UwmrError as exc:
        print(f"uwmr: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except Terminated:
        print("uwmr: terminated; the partial output was removed and nothing was written", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("uwmr: interrupted; the partial output was removed and nothing was written", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        logger.removeHandler(info)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
