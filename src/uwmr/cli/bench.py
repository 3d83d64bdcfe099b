"""``uwmr bench``: the pipeline's timings (per pass, the paper's Table 1, an export, skinning,
split exports, the live pipeline and the headset)."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ParameterError
from ..scene import meta


def register(sub) -> None:
    """Add ``bench`` to the subparsers ``sub``."""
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
    p.set_defaults(func=cmd_bench, parser=p)


def _int_list(text: str, flag: str) -> list:
    try:
        values = [int(g) for g in text.split(",")]
    except ValueError:
        raise ParameterError(f"{flag} {text!r}: expected comma-separated integers, e.g. 256,128") from None
    if not values or min(values) < 1:
        raise ParameterError(f"{flag} {text!r}: expected positive integers")
    return values


def cmd_bench(args) -> int:
    from ..api import parse_size
    from ..bench import run_bench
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
        from ..xr.bench import QUEST3_EYE, bench_xr, print_bench
        sizes = [None if e == "runtime" else parse_size(e, "--eye-size") for e in args.eye_sizes or ()]
        result = bench_xr(sizes=tuple(sizes) or (None, QUEST3_EYE), frames=args.frames, video=args.video)
        print(json.dumps(result, indent=2)) if args.json else print_bench(result)
        return 0
    if args.live:
        from ..bench import run_live_bench
        from ..render.live_figures import print_live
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
    from ..bench import run_skinning_bench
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
    from ..api import parse_size
    from ..bench import run_workers_bench
    from ..distributed.runtime import require_ray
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
