"""The command line ends quietly when the reader of its output goes away
(``gritpy info RUN | head -1``): no traceback, no 'Broken pipe' message."""

import io
import os
import subprocess
import sys

import pytest

from gritpy.cli import EXIT_BROKEN_PIPE, main

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    from gritpy.synthetic import write_run
    import numpy as np

    d = tmp_path_factory.mktemp("run")
    write_run(str(d), lambda p0, tt: np.repeat(p0[None], len(tt), axis=0), np.linspace(0.0, 0.01, 3),
              cell_width=0.005, cell_height=0.008, diameter=140e-6, seed=0, bottom=0.004, with_fields=True)
    return d


def _env(unbuffered):
    env = dict(os.environ, PYTHONPATH=PYDIR)
    env.pop("PYTHONUNBUFFERED", None)
    if unbuffered:
        env["PYTHONUNBUFFERED"] = "1"
    return env


def _run_into_closed_pipe(args, unbuffered):
    """Run gritpy with stdout on a pipe whose read end is already closed: every write fails
    with EPIPE (Python ignores SIGPIPE), whatever the timing."""
    r, w = os.pipe()
    os.close(r)
    try:
        return subprocess.run([sys.executable, "-m", "gritpy", *map(str, args)], stdout=w,
                              stderr=subprocess.PIPE, text=True, env=_env(unbuffered), cwd=PYDIR, timeout=120)
    finally:
        os.close(w)


@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "unbuffered"])
def test_closed_pipe_exits_quietly(run_dir, unbuffered):
    r = _run_into_closed_pipe(["info", run_dir], unbuffered)
    assert r.stderr == "", r.stderr
    assert r.returncode == EXIT_BROKEN_PIPE == 141


@pytest.mark.parametrize("unbuffered", [False, True], ids=["buffered", "unbuffered"])
@pytest.mark.parametrize("args", [["--help"], ["--version"], ["info", "--help"]], ids=" ".join)
def test_closed_pipe_help_is_quiet(args, unbuffered):
    # argparse prints and exits itself (it swallows a failed write but the buffered text is
    # only flushed afterwards): either way nothing on stderr
    r = _run_into_closed_pipe(args, unbuffered)
    assert r.stderr == "", r.stderr
    assert r.returncode in (0, EXIT_BROKEN_PIPE)


def test_head_closes_early(run_dir):
    """The reported case, through a shell: only the first line, nothing on stderr."""
    cmd = '"$0" -m gritpy info "$1" | head -1'
    r = subprocess.run(["sh", "-c", cmd, sys.executable, str(run_dir)], capture_output=True, text=True,
                       env=_env(True), cwd=PYDIR, timeout=120)
    assert r.returncode == 0
    assert r.stderr == "", r.stderr
    assert r.stdout.count("\n") == 1 and r.stdout.startswith(f"{run_dir}: 3 snapshots")


class _ClosedPipe(io.StringIO):
    def write(self, s):
        raise BrokenPipeError(32, "Broken pipe")


def test_main_in_process_returns_141(run_dir, monkeypatch, capsys):
    # a stdout that is not a real file (no fileno to point at /dev/null) must not break it
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert main(["info", str(run_dir)]) == EXIT_BROKEN_PIPE
    monkeypatch.undo()
    assert capsys.readouterr().err == ""


def test_other_os_errors_still_reported(tmp_path):
    # BrokenPipeError is an OSError; a missing file must still give 'gritpy: error:' and 2
    r = subprocess.run([sys.executable, "-m", "gritpy", "info", str(tmp_path / "missing.h5")],
                       capture_output=True, text=True, env=_env(False), cwd=PYDIR, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("gritpy: error: ")
