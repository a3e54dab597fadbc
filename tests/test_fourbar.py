import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from casadi_am import AssemblyError, FourBar, GeometryError


@pytest.mark.parametrize("branch", ["open", "crossed"])
@given(theta=st.floats(-1.2, 1.2))
def test_round_trip_on_both_branches(branch, theta):
    fb = FourBar(branch=branch)
    q = fb.joint_from_crank(theta)
    assert fb.crank_from_joint(q) == pytest.approx(theta, abs=1e-10)


@pytest.mark.parametrize("branch", ["open", "crossed"])
def test_loop_closure(branch):
    """The coupler length is kept: |B - A| = b for the computed angles."""
    fb = FourBar(branch=branch)
    for theta in np.linspace(-1, 1, 9):
        t2 = theta + fb.crank_offset
        t4 = fb.joint_from_crank(theta) + fb.joint_offset
        A = fb.crank * np.array([np.cos(t2), np.sin(t2)])
        B = np.array([fb.ground, 0]) + fb.rocker * np.array([np.cos(t4), np.sin(t4)])
        assert np.linalg.norm(B - A) == pytest.approx(fb.coupler, abs=1e-12)


def test_branches_differ():
    a = FourBar(branch="open").joint_from_crank(0.3)
    b = FourBar(branch="crossed").joint_from_crank(0.3)
    assert abs(a - b) > 0.5


def test_parallelogram_is_one_to_one():
    fb = FourBar(crank=0.03, coupler=0.06, rocker=0.03, ground=0.06)
    for theta in (-0.5, 0.2, 0.7):
        assert fb.joint_from_crank(theta) == pytest.approx(theta, abs=1e-9)


def test_open_branch_turns_the_same_way():
    fb = FourBar()
    qs = [fb.joint_from_crank(t) for t in np.linspace(-0.8, 0.8, 17)]
    assert np.all(np.diff(qs) > 0)


def test_unassemblable():
    fb = FourBar(crank=0.05, coupler=0.02, rocker=0.05, ground=0.06)
    with pytest.raises(AssemblyError):
        fb.joint_from_crank(np.pi)


def test_bad_lengths():
    with pytest.raises(GeometryError, match="close a loop"):
        FourBar(crank=0.01, coupler=0.01, rocker=0.01, ground=0.5)
    with pytest.raises(GeometryError, match="branch"):
        FourBar(branch="sideways")


def test_named_functions():
    fb = FourBar()
    assert fb.joint_function.name() == "fourbar_joint"
    assert fb.crank_function.name() == "fourbar_crank"
