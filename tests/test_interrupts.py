"""An export stopped by Ctrl-C or SIGTERM leaves the output path untouched and nothing partial;
a full disk or an unwritable folder is a clear error before rendering, with no half file."""

import os
import signal
import subprocess
import sys
import time

import pytest

from uwmr.cli import main


def start_render(out):
    cmd = [sys.executable, "-m", "uwmr", "render", "--frames", "2000", "--size", "320x180", "-q", "-o", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_for_part(folder, proc, timeout=60.0):
    end = time.time() + timeout
    while time.time() < end:
        if list(folder.glob(".*part*")):
            time.sleep(1.0)  # a few frames into the export
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.1)
    return False


@pytest.mark.parametrize("sig, code, word", [(signal.SIGTERM, 143, "terminated"), (signal.SIGINT, 130, "interrupted")])
def test_interrupted_export_leaves_the_output_untouched(tmp_path, sig, code, word):
    out = tmp_path / "film.mp4"
    out.write_bytes(b"the user's earlier export")
    proc = start_render(out)
    assert wait_for_part(tmp_path, proc), proc.stderr.read() if proc.poll() is not None else "no .part file"
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code
    assert err.strip().splitlines() == [f"uwmr: {word}; the partial output was removed and nothing was written"]
    assert out.read_bytes() == b"the user's earlier export"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["film.mp4"]
    # A rerun succeeds.
    assert main(["render", "--frames", "3", "--size", "160x90", "-q", "-o", str(out)]) == 0
    assert out.stat().st_size > 1000


def test_full_disk_is_refused_before_rendering(tmp_path, monkeypatch, capsys):
    import shutil
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=1_000_000))
    assert main(["still", "--size", "160x90", "-o", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "MB free" in err[0] and "s.png" in err[0]
    assert not list(tmp_path.iterdir())


def test_disk_filling_up_during_an_export_leaves_no_half_file(tmp_path, monkeypatch, capsys):
    from uwmr.video import writer as writer_module
    real_write = writer_module.VideoWriter.write
    calls = []

    def failing_write(self, rgba):
        calls.append(1)
        if len(calls) == 3:
            raise OSError(28, "No space left on device")
        return real_write(self, rgba)

    monkeypatch.setattr(writer_module.VideoWriter, "write", failing_write)
    out = tmp_path / "full.mp4"
    assert main(["render", "--frames", "6", "--size", "160x90", "-q", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"uwmr: error: {out}: could not be written (No space left on device); nothing was written"]
    assert not list(tmp_path.iterdir())


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders; the check cannot fail")
def test_read_only_folder_is_refused_before_rendering(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    try:
        assert main(["still", "--size", "160x90", "-o", str(folder / "s.png")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "not writable" in err[0]
    finally:
        folder.chmod(0o755)


def test_read_only_folder_check_names_the_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(os, "access", lambda p, mode: False)
    assert main(["still", "--size", "160x90", "-o", str(tmp_path / "s.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not writable" in err[0] and str(tmp_path) in err[0]


def test_lost_gl_context_mid_render_is_one_clear_line(tmp_path, monkeypatch, capsys):
    import moderngl
    from uwmr.render import pipeline

    def broken(self, *a, **k):
        raise moderngl.Error("GL_CONTEXT_LOST")

    monkeypatch.setattr(pipeline.Renderer, "draw", broken)
    out = tmp_path / "x.mp4"
    assert main(["render", "--frames", "3", "--size", "160x90", "-q", "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "OpenGL failed while rendering" in err[0] and "GL_CONTEXT_LOST" in err[0]
    assert not list(tmp_path.iterdir())
