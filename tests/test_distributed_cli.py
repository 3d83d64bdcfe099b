"""``uwmr render --workers`` / ``--cluster`` from the command line: Ctrl-C and SIGTERM leave nothing
behind (no output, no chunk files, no Ray processes), a user error is one line, and a two-node
cluster started with ``ray start`` on this machine, with token authentication, renders the frames
of one process for the right token, refuses a wrong one in one line, and survives losing a node.

Every Ray process here runs on this machine; each test stops what it started.
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .distributed_util import audio_seconds, max_difference, runtime_processes, sun_video

pytest.importorskip("ray", reason="Ray is not installed (pip install 'uwmr[cluster]')")
pytestmark = [pytest.mark.ray, pytest.mark.slow]

UWMR = [sys.executable, "-m", "uwmr", "render"]
SMALL = ["--size", "160x90", "--set", "output.crf=0", "--set", "output.quality=fast", "--fps", "10"]


def run(args, env=None, timeout=240):
    return subprocess.run(UWMR + args, capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return sun_video(tmp_path_factory.mktemp("video") / "sun.mp4")


@pytest.mark.parametrize("sig, code, word", [(signal.SIGINT, 130, "interrupted"), (signal.SIGTERM, 143, "terminated")])
def test_interrupted_distributed_render_leaves_nothing_behind(tmp_path, video, sig, code, word):
    before = set(runtime_processes())
    ray_tmp = set(Path("/tmp").glob("uwmr-ray-*"))
    out = tmp_path / "film.mp4"
    proc = subprocess.Popen(UWMR + ["--video", str(video), *SMALL, "--frames", "400", "--workers", "2",
                                    "--chunk-frames", "100", "--progress-lines", "-o", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    # Wait until a chunk has rendered frames: the runtime, its workers and the chunk files are up.
    for line in proc.stdout:
        parts = line.split()
        if parts[:1] == ["chunk"] and int(parts[2]) >= 3:
            break
    else:
        pytest.fail(f"no chunk progress: {proc.stderr.read()}")
    assert runtime_processes(), "the render's Ray runtime was not found"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == code, err
    assert err.strip().splitlines() == [f"uwmr: {word}; the partial output was removed and nothing was written"]
    assert not list(tmp_path.iterdir())  # no output, no chunk folder
    deadline = time.time() + 20  # the raylet's workers exit once it is gone
    while set(runtime_processes()) - before and time.time() < deadline:
        time.sleep(0.2)
    assert not set(runtime_processes()) - before
    assert set(Path("/tmp").glob("uwmr-ray-*")) <= ray_tmp


def test_a_bad_model_with_workers_is_one_line(tmp_path, video):
    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"glTF this is not a model")
    out = tmp_path / "out.mp4"
    r = run(["--video", str(video), "--model", str(bad), *SMALL, "--frames", "6", "--workers", "2",
             "--chunk-frames", "3", "-q", "-o", str(out)])
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("uwmr: error: ") and "broken.glb" in lines[0], r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["broken.glb"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RayCluster:
    """A head and a worker node from ``ray start --block`` on this machine, token auth on."""

    def __init__(self, tmp: Path, token: str):
        self.env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": token,
                    "RAY_USAGE_STATS_ENABLED": "0"}
        self.env.pop("RAY_AUTH_TOKEN_PATH", None)
        self.port = _free_port()
        self.address = f"127.0.0.1:{self.port}"
        ray_bin = str(Path(sys.executable).with_name("ray"))
        common = ["--num-cpus=1", "--disable-usage-stats", "--block"]
        self.procs = []
        self.procs.append(subprocess.Popen(
            [ray_bin, "start", "--head", f"--port={self.port}", "--include-dashboard=false",
             f"--temp-dir={tmp}", *common],
            env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        self._wait_nodes(1)
        self.procs.append(subprocess.Popen(
            [ray_bin, "start", f"--address={self.address}", *common],
            env=self.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True))
        self._wait_nodes(2)

    def _wait_nodes(self, n: int, timeout: float = 120.0) -> None:
        deadline = time.time() + timeout
        while True:  # the head's GCS listens first; a driver that connects before it hangs
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1.0).close()
                break
            except OSError:
                if time.time() > deadline or self.procs[0].poll() is not None:
                    self.stop()
                    pytest.fail("the Ray head node did not start")
                time.sleep(0.3)
        code = ("import ray, time\n"
                f"ray.init(address='{self.address}', log_to_driver=False)\n"
                f"end = time.time() + {timeout}\n"
                f"while sum(x['Alive'] for x in ray.nodes()) < {n} and time.time() < end: time.sleep(0.3)\n"
                f"print(sum(x['Alive'] for x in ray.nodes()))\n")
        while time.time() < deadline:
            r = subprocess.run([sys.executable, "-c", code], env=self.env, capture_output=True, text=True,
                               timeout=timeout)
            if r.returncode == 0 and r.stdout.strip().splitlines()[-1:] == [str(n)]:
                return
            time.sleep(1.0)
        self.stop()
        pytest.fail(f"the {n}-node Ray cluster did not come up: {r.stderr[-500:]}")

    def stop(self) -> None:
        for p in reversed(self.procs):  # `ray start --block` stops its node's processes on SIGTERM
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:  # measured: `ray start --block` may take 30 s and more to go; its group is killed
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=30)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    import shutil
    token = secrets.token_hex(32)
    folder = tempfile_dir()
    c = RayCluster(Path(folder), token)
    try:
        yield c, token
    finally:
        c.stop()
        shutil.rmtree(folder, ignore_errors=True)


def tempfile_dir() -> str:
    import tempfile
    return tempfile.mkdtemp(prefix="uwmr-cl-", dir="/tmp")  # short: Ray's socket paths live under it


def test_two_node_cluster_with_the_right_token_gives_the_frames_of_one_process(cluster, tmp_path, video):
    c, token = cluster
    from uwmr.cli import main
    for name, extra in (("flat", ["--size", "160x90"]),
                        ("360", ["--projection", "equirect", "--stereo", "top-bottom", "--size", "128x128"])):
        args = ["--video", str(video), *SMALL, *extra, "--frames", "12", "-q"]
        one = tmp_path / f"{name}-one.mp4"
        assert main(["render", *args, "-o", str(one)]) == 0
        split = tmp_path / f"{name}-cluster.mp4"
        r = run([*args, "--cluster", c.address, "--chunk-frames", "4", "-o", str(split)],
                env={"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": token})
        assert r.returncode == 0, r.stderr
        assert max_difference(one, split) <= 1
        assert abs(audio_seconds(split) - audio_seconds(one)) <= 0.03
    leftovers = sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("."))
    assert not leftovers


@pytest.mark.parametrize("token", ["0" * 64, None])
def test_a_wrong_or_missing_token_is_one_line(cluster, tmp_path, video, token):
    c, _ = cluster
    env = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": token or "",
           "HOME": str(tmp_path)}  # no ~/.ray/auth_token to fall back on
    if token is None:
        env["RAY_AUTH_TOKEN_PATH"] = str(tmp_path / "no-token")
    out = tmp_path / "x.mp4"
    r = run(["--video", str(video), *SMALL, "--frames", "3", "--cluster", c.address, "-q", "-o", str(out)],
            env=env, timeout=120)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0].startswith(f"uwmr: error: --cluster {c.address}: ") and "token" in lines[0]
    assert not out.exists()


def test_a_node_lost_mid_render_is_retried_on_the_others(cluster, tmp_path, video):
    """A third node joins, takes chunks and is killed (its raylet and workers) in the middle of
    one: Ray reruns its chunks on the two nodes left, and the frames are those of one process."""
    import psutil
    c, token = cluster
    from uwmr.cli import main
    args = ["--video", str(video), *SMALL, "--frames", "16", "-q"]
    one = tmp_path / "one.mp4"
    assert main(["render", *args, "-o", str(one)]) == 0
    ray_bin = str(Path(sys.executable).with_name("ray"))
    node = subprocess.Popen([ray_bin, "start", f"--address={c.address}", "--num-cpus=1", "--disable-usage-stats",
                             "--block"], env=c.env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        c._wait_nodes(3)
        split = tmp_path / "split.mp4"
        render = subprocess.Popen(UWMR + [*args, "--cluster", c.address, "--chunk-frames", "2", "-o", str(split)],
                                  env={**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": token},
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        killed, end = False, time.time() + 120
        while not killed and render.poll() is None and time.time() < end:
            tree = psutil.Process(node.pid).children(recursive=True)
            if any(_is_chunk_task(p) for p in tree):
                time.sleep(0.3)
                for p in [psutil.Process(node.pid), *tree]:
                    try:
                        p.kill()
                    except psutil.NoSuchProcess:
                        pass
                killed = True
            time.sleep(0.05)
        _, err = render.communicate(timeout=240)
        assert killed, "no chunk ran on the third node"
        assert render.returncode == 0, err
        assert max_difference(one, split) <= 1
    finally:
        if node.poll() is None:
            os.killpg(node.pid, signal.SIGKILL)
        node.wait(timeout=30)


def _is_chunk_task(process) -> bool:
    """Whether a process is a Ray worker running a chunk (False for one that has just gone)."""
    import psutil
    try:
        cmd = process.cmdline()
    except psutil.Error:
        return False
    return bool(cmd) and cmd[0].startswith("ray::render_chunk_task")


def test_bench_export_with_workers_reports_a_chunks_overheads():
    """``uwmr bench --export --workers 1`` (the README's bench line): one-process and split export
    times and the terms of the time model in docs/SCALING.md."""
    import json
    r = subprocess.run([sys.executable, "-m", "uwmr", "bench", "--export", "--workers", "1", "--export-frames", "3",
                        "--size", "64x36", "--json"], capture_output=True, text=True, timeout=400)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["one_process_s"] > 0 and [run["workers"] for run in result["runs"]] == [1]
    run_ = result["runs"][0]
    assert run_["chunks"] >= 1 and sum(run_["chunk_frames"]) == 3 and run_["wall_s"] > 0
    assert run_["runtime_start_s"] > 0 and run_["chunk_startup_s"] > 0
    assert not runtime_processes()
