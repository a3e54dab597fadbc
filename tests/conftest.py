"""Fixtures shared by the test suite (factories live in ``factories.py``)."""

from __future__ import annotations

import pytest

from casadi_am import AerialManipulator, DeltaArm


@pytest.fixture(scope="session")
def arm() -> DeltaArm:
    return DeltaArm()


@pytest.fixture(scope="session")
def robot() -> AerialManipulator:
    return AerialManipulator()


@pytest.fixture
def busy_cores():
    """Processes that keep both of CI's cores busy while a test runs: what a study under
    ordinary machine load sees (a solve is descheduled, a pool worker waits). Two spinning
    processes; one when the suite runs on two pytest-xdist workers, whose other worker keeps
    the second core busy."""
    import os
    import subprocess
    import sys

    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    procs = [
        subprocess.Popen([sys.executable, "-c", "while True: pass"], stdin=subprocess.DEVNULL)
        for _ in range(max(1, 2 - (workers - 1)))
    ]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait()
