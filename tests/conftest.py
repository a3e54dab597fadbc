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
