"""Ray for a split render: the local runtime, a cluster connection, the chunk tasks and their faults.

The only module of uwmr that imports Ray (the optional extra ``uwmr[cluster]``).

Local runtime (``--workers N``): started for the render and stopped after it, with no dashboard
(Ray still runs its small head process, with no web frontend and no modules but usage stats,
which are switched off), no Ray Client server (only ``ray start`` has one) and token
authentication on, with a random token made for this runtime: Ray binds to the machine's address,
not to loopback, so the token is what keeps other users of the network out. Its processes get
their own temporary folder, removed with them.

Cluster (``--cluster ADDRESS``): Ray's own settings apply; with ``RAY_AUTH_MODE=token`` the token
comes from ``RAY_AUTH_TOKEN``, ``RAY_AUTH_TOKEN_PATH`` or ``~/.ray/auth_token``, and a missing or
wrong one is one line.
"""

from __future__ import annotations

import logging
import os
import secrets
import shutil
import signal
import tempfile
from contextlib import contextmanager

from ..errors import ParameterError, UwmrError

INSTALL_HINT = "pip install 'uwmr[cluster]'"
#: A lost worker (process or node) is retried this many times before the render fails.
MAX_RETRIES = 3
#: Environment variable every process of a local runtime carries (tests find leftovers by it).
RUNTIME_MARK = "UWMR_RAY_RUNTIME"
_AUTH_VARS = ("RAY_AUTH_MODE", "RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")


class ClusterError(UwmrError):
    """The Ray cluster cannot be reached, refuses us, or lost the render."""


def require_ray():
    """The ``ray`` module, or one line naming the install command."""
    try:
        import ray
    except ImportError:
        raise ParameterError(f"--workers/--cluster need Ray, which is not installed; run: {INSTALL_HINT}") from None
    return ray


@contextmanager
def _environ(values: dict):
    """Set environment variables (``None`` removes one) for the block, then put them back."""
    old = {k: os.environ.get(k) for k in values}
    try:
        for k, v in values.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _reset_auth_cache() -> None:
    """Ray caches the auth mode and token per process; a new runtime with a new token needs a fresh read."""
    try:
        from ray._private.authentication_test_utils import reset_auth_token_state
        reset_auth_token_state()
    except Exception:  # an older or newer Ray without it: nothing cached to reset
        pass


def _quiet_ray() -> None:
    for name in ("ray", "ray._private", "ray.worker"):
        logging.getLogger(name).setLevel(logging.ERROR)


@contextmanager
def _keep_signal_handlers():
    """ray.init installs its own SIGTERM handler in the driver; the CLI's (exit 143, clean up) stays."""
    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            saved[sig] = signal.getsignal(sig)
        except ValueError:
            pass
    try:
        yield
    finally:
        for sig, handler in saved.items():
            try:
                if handler is not None:
                    signal.signal(sig, handler)
            except ValueError:  # not the main thread
                pass


_LOCAL_ROOT = None  # the folder of the local runtime this process started, while it runs


@contextmanager
def local_runtime(workers: int):
    """A local Ray runtime for one render: ``workers`` CPU slots (and the machine's GPUs, as Ray
    detects them), token auth, stopped afterwards.

    Yields the runtime's temporary folder. A program that already called ``ray.init`` keeps its
    own runtime: it is used as it is and left running.
    """
    global _LOCAL_ROOT
    ray = require_ray()
    if ray.is_initialized():
        yield _LOCAL_ROOT if _LOCAL_ROOT and os.path.isdir(_LOCAL_ROOT) else None
        return
    _quiet_ray()
    # A short path: Ray's sockets live under it and a Unix socket path has at most 107 bytes.
    root = tempfile.mkdtemp(prefix="uwmr-ray-", dir="/tmp" if os.path.isdir("/tmp") else None)
    env = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_AUTH_TOKEN_PATH": None,
           "RAY_USAGE_STATS_ENABLED": "0", RUNTIME_MARK: os.path.basename(root)}
    try:
        with _environ(env):
            _reset_auth_cache()
            try:
                with _keep_signal_handlers():
                    ray.init(num_cpus=workers, include_dashboard=False,
                             log_to_driver=False, logging_level=logging.ERROR, _temp_dir=root)
                _LOCAL_ROOT = root
                yield root
            finally:
                _LOCAL_ROOT = None
                _shutdown(ray)
    finally:
        _reset_auth_cache()
        shutil.rmtree(root, ignore_errors=True)


def _shutdown(ray) -> None:
    """Stop the runtime even when a second Ctrl-C arrives while it stops."""
    for _ in range(3):
        try:
            ray.shutdown()
            return
        except KeyboardInterrupt:
            continue


@contextmanager
def cluster_runtime(address: str):
    """Connect to an existing Ray cluster at ``address`` for one render, and disconnect after."""
    ray = require_ray()
    if not address or not isinstance(address, str):
        raise ParameterError(f"--cluster {address!r}: expected a Ray address, e.g. 10.0.0.5:6379 or auto")
    _quiet_ray()
    try:
        with _keep_signal_handlers(), _no_native_stderr():
            ray.init(address=address, log_to_driver=False, logging_level=logging.ERROR)
    except Exception as exc:  # Ray raises ConnectionError, AuthenticationError, RuntimeError, ...
        _shutdown(ray)
        raise ClusterError(f"--cluster {address}: {_connect_reason(exc)}") from None
    try:
        yield None
    finally:
        _shutdown(ray)


@contextmanager
def _no_native_stderr():
    """Drop what Ray's C++ core writes to stderr while connecting (a refused token is logged there
    as a warning too): the failure is reported as one line of ours."""
    import sys
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _connect_reason(exc: BaseException) -> str:
    """One line for a failed connection, naming the token when authentication refused us."""
    text = " ".join(str(exc).split())
    low = text.lower()
    where = ("RAY_AUTH_TOKEN" if os.environ.get("RAY_AUTH_TOKEN")
             else os.environ.get("RAY_AUTH_TOKEN_PATH") or "~/.ray/auth_token")
    if "has no token" in low:  # Ray's client-side check, before it reaches the cluster
        return ("no Ray authentication token (RAY_AUTH_TOKEN, RAY_AUTH_TOKEN_PATH or ~/.ray/auth_token); "
                "copy the one `ray get-auth-token` prints on the head node, or set "
                "RAY_AUTH_MODE=disabled for a cluster without token authentication")
    if "auth" in type(exc).__name__.lower() or "token" in low or "unauthenticated" in low:
        return (f"the cluster refused the authentication token from {where} (wrong token); "
                "copy the one `ray get-auth-token` prints on the head node")
    return f"cannot connect to the Ray cluster ({text[:300] or type(exc).__name__})"


# --------------------------------------------------------------------------------------- tasks
def _remote_functions(ray):
    """The chunk task and the progress board, defined once Ray is imported."""
    global _REMOTE
    if _REMOTE is not None:
        return _REMOTE

    @ray.remote(num_cpus=0)
    class ProgressBoard:
        """Frames done per chunk, reported by the tasks and read by the driver's progress bar."""

        def __init__(self):
            self.done = {}

        def set(self, chunk: int, done: int) -> None:
            self.done[chunk] = done

        def get(self) -> dict:
            return dict(self.done)

    # max_retries: a worker process or node that dies is retried; an exception (a user error,
    # a bug) is not (retry_exceptions=False), it ends the render at once.
    @ray.remote(max_retries=MAX_RETRIES, retry_exceptions=False)
    def render_chunk_task(scene, times, first, last, chunk, board, shipped, scratch, footage=None):
        import pathlib

        from .chunk import render_chunk
        from .inputs import materialise
        if shipped is not None:
            scene = materialise(scene, shipped, _session_dir())
        gpu_ids = ray.get_gpu_ids()
        device = int(gpu_ids[0]) if gpu_ids else None
        # In the local runtime's folder (removed with it, also after a killed worker), else in the
        # node's Ray session folder (where Ray keeps its own files), else the temp folder; removed
        # when the task ends or is cancelled.
        scratch = scratch if scratch and os.path.isdir(scratch) else _session_dir()
        folder = tempfile.mkdtemp(prefix="uwmr-chunk-", dir=scratch)
        try:
            path = pathlib.Path(folder) / f"chunk-{chunk:05d}.mp4"
            stats = render_chunk(scene, times, first, last, path, report=lambda done: board.set.remote(chunk, done),
                                 device_index=device, footage=footage)
            return path.read_bytes(), stats
        finally:
            shutil.rmtree(folder, ignore_errors=True)

    _REMOTE = (ProgressBoard, render_chunk_task)
    return _REMOTE


_REMOTE = None


def _session_dir():
    """This node's Ray session folder, or None (Ray keeps it in a private attribute)."""
    try:
        import ray
        path = ray._private.worker.global_worker.node.get_session_dir_path()
        return str(path) if path and os.path.isdir(path) else None
    except Exception:
        return None


def run_chunks(scene, times, ranges, folder, progress=None, chunk_progress=None, gpus_per_worker=0.0,
               shipped=None, scratch=None, footage=None) -> tuple:
    """Render ``ranges`` as Ray tasks on the connected runtime; write each chunk into ``folder``.

    Returns ``(paths in frame order, per-chunk stats)``. A user error in any chunk cancels the
    others and is raised as its one line; so is a chunk whose workers died ``MAX_RETRIES + 1``
    times. Ctrl-C (KeyboardInterrupt) cancels every task before it propagates.
    """
    import ray
    from ray.exceptions import TaskCancelledError

    Board, task = _remote_functions(ray)
    board = _progress_board(ray, Board)
    options = {"num_gpus": gpus_per_worker} if gpus_per_worker else {}
    total = sum(b - a for a, b in ranges)
    pending = {}
    for k, (a, b) in enumerate(ranges):
        ref = task.options(**options).remote(scene, times, a, b, k, board, shipped, scratch, footage)
        pending[ref] = k
    paths, stats = [None] * len(ranges), [None] * len(ranges)
    shown = {}
    try:
        with _signal_exceptions() as raised:
            try:
                _wait_loop(ray, ranges, pending, folder, paths, stats, shown, board, progress,
                           chunk_progress, total)
            except KeyboardInterrupt as exc:
                # Ray's wait turns whatever the signal handler raised into a plain
                # KeyboardInterrupt; the handler's own exception (the CLI's SIGTERM) goes on.
                if raised and raised[-1] is not exc:
                    raise raised[-1] from None
                raise
    except TaskCancelledError:
        raise KeyboardInterrupt from None
    finally:
        _cancel(ray, list(pending))
        try:
            ray.kill(board)
        except Exception:
            pass
    return paths, stats


def _progress_board(ray, Board):
    """The progress actor, on the driver's node where it can be (a lost worker node must not take
    the render's progress with it), restarted if its node goes all the same."""
    options = {"max_restarts": -1}
    try:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy
        node = ray.get_runtime_context().get_node_id()
        options["scheduling_strategy"] = NodeAffinitySchedulingStrategy(node_id=node, soft=True)
    except Exception:  # an older Ray, or a driver outside the cluster: anywhere will do
        pass
    return Board.options(**options).remote()


def _cancel(ray, refs, grace: float = 3.0) -> None:
    """Cancel tasks: first as Ctrl-C inside them (their chunk files are removed), then by killing
    the workers of those still running after ``grace`` seconds."""
    if not refs:
        return
    for ref in refs:
        try:
            ray.cancel(ref, force=False)
        except Exception:
            pass
    try:
        _, running = ray.wait(refs, num_returns=len(refs), timeout=grace)
    except BaseException:  # a second Ctrl-C: go straight to killing
        running = refs
    for ref in running:
        try:
            ray.cancel(ref, force=True)
        except Exception:
            pass


@contextmanager
def _signal_exceptions():
    """Record the exceptions the SIGINT/SIGTERM handlers raise during the block (a list)."""
    raised, saved = [], {}

    def wrap(previous):
        def handler(signum, frame):
            try:
                if callable(previous):
                    previous(signum, frame)
                elif signum == signal.SIGINT:
                    raise KeyboardInterrupt
            except BaseException as exc:
                raised.append(exc)
                raise
        return handler

    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous = signal.getsignal(sig)
            if callable(previous) or sig == signal.SIGINT:
                signal.signal(sig, wrap(previous))
                saved[sig] = previous
        except ValueError:  # not the main thread: signals are the main thread's business
            pass
    try:
        yield raised
    finally:
        for sig, previous in saved.items():
            signal.signal(sig, previous)


def _wait_loop(ray, ranges, pending, folder, paths, stats, shown, board, progress, chunk_progress, total):
    """Collect the chunks as they finish, and report progress, until none is pending."""
    reported = 0
    from ray.exceptions import GetTimeoutError, RayActorError, RayTaskError, WorkerCrashedError
    try:
        from ray.exceptions import NodeDiedError
    except ImportError:  # pragma: no cover - older Ray
        NodeDiedError = WorkerCrashedError
    while pending:
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.25)
        for ref in ready:
            k = pending.pop(ref)
            try:
                data, stats[k] = ray.get(ref)
            except RayTaskError as exc:
                cause = exc.cause if getattr(exc, "cause", None) is not None else exc
                if isinstance(cause, UwmrError):
                    raise type(cause)(str(cause)) from None
                if isinstance(cause, (WorkerCrashedError, NodeDiedError)):
                    raise _lost(ranges[k]) from None
                raise
            except (WorkerCrashedError, NodeDiedError):
                raise _lost(ranges[k]) from None
            path = folder / f"chunk-{k:05d}.mp4"
            path.write_bytes(data)
            paths[k] = path
            shown[k] = ranges[k][1] - ranges[k][0]
            if chunk_progress:
                chunk_progress(k, shown[k], shown[k])
        try:
            counts = ray.get(board.get.remote(), timeout=5.0)
        except (GetTimeoutError, RayActorError):  # lost with its node: restarted, counts from 0
            counts = {}
        for k, done in counts.items():
            if k in pending.values() and shown.get(k) != done:
                shown[k] = done
                if chunk_progress:
                    chunk_progress(k, done, ranges[k][1] - ranges[k][0])
        done = min(sum(shown.values()), total)
        # From the first frame on, as a one-process render: an error before it prints alone.
        if progress and done and done != reported:
            progress(done, total)
            reported = done


def _lost(frames) -> ClusterError:
    a, b = frames
    return ClusterError(f"the Ray workers rendering frames {a}-{b - 1} died {MAX_RETRIES + 1} times "
                        "(out of memory, or nodes lost); nothing was written")
