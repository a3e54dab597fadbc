"""Ctrl-C (SIGINT) and SIGTERM stop a study within about a second: queued runs cancelled,
worker processes ended (no orphans), one line, exit 128 + signal, and no output folder
half-written."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from casadi_am.io import staged_folder, umask

_SCRIPT = Path(sys.executable).parent / "casadi-am"
CLI = [str(_SCRIPT)] if _SCRIPT.exists() else [sys.executable, "-m", "casadi_am.cli"]

STOP_BOUND_S = 5.0
"""Seconds from the signal to the command's exit that count as "at once" [s]. The bound
separates a command that stops at once from one that runs its queue (100 runs: 15-25 s left
when the signal comes), and is not a speed measurement. Measured here, idle: 0.4-0.6 s, of which
the command's own stop (cancel, end the workers, close the cluster, print) is 0.04-0.06 s and
the rest is Python's own teardown of the imported modules after the exit hooks (0.3-0.45 s;
skipped with ``os._exit`` it drops to 0.07-0.12 s). Under the test suite's load on two cores
that teardown once took 2.2 s."""


def _children(pid: int) -> set[int]:
    kids: set[int] = set()
    for task in Path(f"/proc/{pid}/task").glob("*"):
        text = (task / "children").read_text() if (task / "children").exists() else ""
        kids |= {int(k) for k in text.split()}
    return kids


def _alive(pid: int) -> bool:
    """Running (a zombie, already dead and waiting to be reaped, does not count)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except FileNotFoundError:
        return False
    return "State:\tZ" not in status


def _interrupt(argv: list[str], sig: int, tmp_path: Path, workers: int) -> tuple[int, float, str]:
    """Start ``casadi-am argv``, wait for its ``workers`` pool processes to be busy, send
    ``sig``: its exit code, the seconds it took to exit, its stderr; its children must be
    gone."""
    err = tmp_path / "stderr.txt"
    # faulthandler: a command that does not stop is sent SIGABRT below and prints where each
    # of its threads was.
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    with err.open("w") as f:
        proc = subprocess.Popen(
            [*CLI, *argv], stdout=subprocess.DEVNULL, stderr=f, cwd=tmp_path, env=env
        )
    deadline = time.monotonic() + 120
    kids: set[int] = set()
    while time.monotonic() < deadline and proc.poll() is None:
        kids = _children(proc.pid)
        if len(kids) >= workers:
            break
        time.sleep(0.2)
    time.sleep(3.0)  # the workers are simulating now
    kids |= _children(proc.pid)
    assert proc.poll() is None, err.read_text()
    t0 = time.monotonic()
    proc.send_signal(sig)
    try:
        code = proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGABRT)
        proc.wait(timeout=30)
        pytest.fail(f"not stopped 60 s after {signal.Signals(sig).name}:\n{err.read_text()}")
    took = time.monotonic() - t0
    time.sleep(0.5)
    assert not [k for k in kids if _alive(k)], f"orphans left: {kids}"
    return code, took, err.read_text()


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_stops_a_study_on_the_pool_at_once(tmp_path, sig, code):
    # Enough runs to outlast the wait for busy workers and 3 s more (the compiled path does
    # 6 seeds of the three methods in about 2 s).
    argv = ["compare", "--runs", "100", "--jobs", "2", "--out", "figures"]
    got, took, err = _interrupt(argv, sig, tmp_path, workers=2)
    assert got == code, err
    assert took < STOP_BOUND_S, f"{took:.1f} s to stop"
    last = err.strip().splitlines()[-1]
    assert last.startswith(f"stopped by {signal.Signals(sig).name}"), err
    assert "Traceback" not in err
    assert not (tmp_path / "figures").exists()
    assert not list(tmp_path.glob(".figures*"))  # no staging folder left either


def test_sigterm_stops_a_study_on_a_local_dask_cluster(tmp_path):
    argv = ["compare", "--runs", "100", "--jobs", "2", "--dask", "local"]
    got, took, err = _interrupt(argv, signal.SIGTERM, tmp_path, workers=2)
    assert got == 143, err
    assert took < STOP_BOUND_S, f"{took:.1f} s to stop"


def test_an_interrupted_reproduce_leaves_the_previous_report(tmp_path):
    """``reproduce`` writes into a staging folder: interrupted, the folder it was given keeps
    its previous complete contents, and nothing of the new run."""
    out = tmp_path / "report"
    out.mkdir()
    (out / "report.md").write_text("the previous report\n")
    argv = ["reproduce", "--runs", "2", "--peg-trials", "2", "--jobs", "2", "--out", "report"]
    got, _, err = _interrupt(argv, signal.SIGTERM, tmp_path, workers=2)
    assert got == 143, err
    assert [p.name for p in out.iterdir()] == ["report.md"]
    assert (out / "report.md").read_text() == "the previous report\n"
    assert not list(tmp_path.glob(".report*"))


def test_a_staged_folder_is_published_whole_or_not_at_all(tmp_path):
    out = tmp_path / "out"

    def interrupted() -> None:
        with staged_folder(out) as stage:
            (stage / "a.txt").write_text("a")
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        interrupted()
    assert not out.exists() and not list(tmp_path.iterdir())
    with staged_folder(out) as stage:
        (stage / "sub").mkdir()
        (stage / "sub" / "b.txt").write_text("b")
        (stage / "a.txt").write_text("a")
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == ["a.txt", "sub", "sub/b.txt"]
    assert oct(out.stat().st_mode & 0o777) == oct(0o777 & ~umask())
    (out / "mine.txt").write_text("the user's")
    with staged_folder(out) as stage:
        (stage / "a.txt").write_text("a2")
    assert (out / "a.txt").read_text() == "a2" and (out / "mine.txt").read_text() == "the user's"
    assert [p.name for p in tmp_path.iterdir()] == ["out"]
