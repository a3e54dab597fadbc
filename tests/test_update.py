"""The end-effector-centric reference update (casadi_am/allocation/update.py)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from casadi_am import ConfigurationError
from casadi_am.allocation import Limits, ReferenceAllocator
from casadi_am.allocation.update import (
    UPDATE_INPUTS,
    UPDATE_OUTPUTS,
    EffectorCentric,
    reference_update_function,
)
from casadi_am.fastfn import FastFunction
from casadi_am.sim import load_scenario
from casadi_am.sim.runner import default_robot
from casadi_am.studies.parallel import RunSpec, run_one

from .factories import random_rotation

ROBOT = default_robot()
LIM = Limits()
DT = 0.01
CENTRE = 0.5 * (LIM.arm_lower + LIM.arm_upper)


def _update(centric: EffectorCentric) -> FastFunction:
    return FastFunction(reference_update_function(ROBOT, LIM, centric, DT))


def test_function_is_named_with_named_ports():
    fn = reference_update_function(ROBOT, LIM, EffectorCentric(), DT)
    assert fn.name() == "reference_update"
    assert fn.name_in() == UPDATE_INPUTS
    assert fn.name_out() == UPDATE_OUTPUTS


def test_no_correction_when_the_base_is_where_it_should_be():
    """Base at its reference, level, not rotating: the arm gets the plan, the base its
    integrated reference."""
    s = np.concatenate([[0.3, -0.2, -2.0], CENTRE])
    sdot = np.array([0.1, 0.0, -0.05, 0.02, 0.0, 0.01])
    s_next, _, plan, unclipped, arm, q_d = _update(EffectorCentric())(
        s, sdot, s[:3] + DT * sdot[:3], np.eye(3), np.zeros(3)
    )
    np.testing.assert_allclose(s_next, s + DT * sdot, atol=1e-15)
    np.testing.assert_allclose(unclipped, plan, atol=1e-15)
    np.testing.assert_allclose(arm, plan, atol=1e-15)
    np.testing.assert_allclose(ROBOT.arm.fk(q_d), arm, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    err=st.floats(0.0, 0.3),
)
def test_base_reference_stays_within_its_band(seed, err):
    rng = np.random.default_rng(seed)
    centric = EffectorCentric()
    s = np.concatenate([rng.uniform(-2, 2, 3) * [1, 1, 0] + [0, 0, -2.5], CENTRE])
    sdot = rng.uniform(-1, 1, 6) * 0.5
    p_B = s[:3] + rng.normal(size=3) * err
    _, p_B_d, *_ = _update(centric)(s, sdot, p_B, random_rotation(rng, 0.2), np.zeros(3))
    assert np.all(np.abs(p_B_d - p_B) <= np.asarray(centric.base_band) + 1e-12)


def test_arm_puts_the_effector_where_the_plan_wants_it():
    """With both gains 1 and no lead: from the measured base (off its reference, tilted),
    the corrected arm puts the effector at ``p_B,d + R_psi r(plan)``, the plan with the body
    level (checked through the chain's own forward kinematics)."""
    from scipy.spatial.transform import Rotation

    centric = EffectorCentric(tilt_gain=1.0, tilt_lead=0.0)
    s = np.concatenate([[0.0, 0.0, -2.0], CENTRE + np.array([0.01, -0.01, 0.0])])
    p_B = s[:3] + np.array([0.01, -0.008, 0.005])
    yaw = 0.4
    R_psi = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    R_B = R_psi @ Rotation.from_euler("YX", [0.06, -0.05]).as_matrix()  # pitch, roll
    _, p_B_d, plan, unclipped, arm, q_d = _update(centric)(s, np.zeros(6), p_B, R_B, np.zeros(3))
    np.testing.assert_allclose(arm, unclipped)  # not clipped here
    want = p_B_d + R_psi @ (ROBOT.R_D_B @ plan + ROBOT.p_C_B)
    np.testing.assert_allclose(ROBOT.end_effector(p_B, R_B, q_d), want, atol=1e-9)


def test_tilt_lead_uses_the_attitude_ahead():
    """A lead looks at ``R_B + lead [omega]_x R_B``: with the body level and rolling, the
    correction is the one for the attitude ``lead`` seconds later."""
    s = np.concatenate([[0.0, 0.0, -2.0], CENTRE])
    omega = np.array([0.5, 0.0, 0.0])
    lead = EffectorCentric(tilt_lead=0.1)
    none = EffectorCentric(tilt_lead=0.0)
    _, _, _, with_lead, *_ = _update(lead)(s, np.zeros(6), s[:3], np.eye(3), omega)
    _, _, _, without, *_ = _update(none)(s, np.zeros(6), s[:3], np.eye(3), omega)
    np.testing.assert_allclose(without, CENTRE, atol=1e-15)  # level now: nothing to do
    assert abs(with_lead[1] - CENTRE[1]) > 1e-3  # leans against the coming roll


def test_clip_is_reported():
    """The arm at the edge of its box, the base behind its reference: the correction would
    push the arm out of its box; it is clipped, and the step says so."""
    al = ReferenceAllocator(ROBOT, LIM, dt=DT)
    edge = np.array([LIM.arm_upper[0], 0.0, CENTRE[2]])
    al.reset(np.array([0.0, 0.0, -2.0]), edge)
    behind = np.array([-0.5, 0.0, -2.0])  # the reference is anchored 2 cm ahead of it
    step = al.step(np.eye(3), np.zeros(3), ROBOT.arm.ik(edge), np.zeros(3), p_B=behind)
    assert step.clamped and al.clamps == 1
    assert step.p_E_D_unclipped[0] > LIM.arm_upper[0]
    assert np.all(step.p_E_D_d <= LIM.arm_upper + 1e-15)
    assert np.all(step.p_E_D_d >= LIM.arm_lower - 1e-15)


def test_disabled_is_the_papers_integration():
    s = np.concatenate([[0.0, 0.0, -2.0], CENTRE])
    sdot = np.array([0.2, 0.1, 0.0, 0.0, 0.0, 0.0])
    p_B = s[:3] + np.array([0.3, 0.0, 0.0])
    s_next, p_B_d, plan, _, arm, _ = _update(EffectorCentric(enabled=False))(
        s, sdot, p_B, random_rotation(np.random.default_rng(2), 0.2), np.ones(3)
    )
    np.testing.assert_allclose(s_next, s + DT * sdot)
    np.testing.assert_allclose(p_B_d, s_next[:3])
    np.testing.assert_allclose(arm, plan)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"base_band": -0.1}, "base_band"),
        ({"base_band": [0.1, 0.1]}, "base_band"),
        ({"tilt_gain": 2.0}, "tilt_gain"),
        ({"base_gain": float("nan")}, "base_gain"),
        ({"tilt_lead": 1.0}, "tilt_lead"),
        ({"enabled": "false"}, "enabled"),
    ],
)
def test_bad_settings_are_refused(kwargs, match):
    with pytest.raises(ConfigurationError, match=match):
        EffectorCentric(**kwargs)


def _arm_reference_swing(tilt_gain: float) -> tuple[float, float]:
    """Static point with 0.4 kg at the effector, the drawn flight of tuning seed 1008, preset
    method: the RMS of the arm's reference about its 0.25 s running mean from 4 to 12 s [rad],
    and the run's worst ``e / rho``."""
    spec = RunSpec(
        load_scenario("static-point"),
        "preset",
        1008,
        compiled=True,
        keep_result=True,
        allocation={"tilt_gain": tilt_gain},
        disturbances={"payload": 0.4, "dispersion": 1.0},
    )
    out = run_one(spec)
    series = out["result"].series
    hold = (series["t"] > 4.0) & (series["t"] < 12.0)
    q_d, n = series["q_d"][hold], 25
    mean = np.stack([np.convolve(q_d[:, j], np.ones(n) / n, mode="same") for j in range(3)], 1)
    return float(np.sqrt(np.mean((q_d - mean)[n:-n] ** 2))), out["worst_envelope_ratio"]


def test_a_tilt_gain_past_one_drives_a_limit_cycle_in_the_hold_with_a_payload():
    """The arm that absorbs the base's tilt moves the 0.4 kg payload, whose reaction tilts the
    base again: a loop. At ``k_t`` = 1.25 after ``t_p`` the arm's reference swings and the
    effector leaves the envelope; at 0.75 (the default) and at 1.0 the loop is damped and the
    run holds. (On the plant before its two-body coupling the cycle began at 1.0: why the
    allocation protocol scores the whole run; docs/plants.md, docs/robustness.md.)"""
    swing, worst = _arm_reference_swing(1.25)
    assert swing > 0.05 and worst > 1.0
    for gain in (1.0, 0.75):
        swing, worst = _arm_reference_swing(gain)
        assert swing < 0.01 and worst < 1.0
    assert EffectorCentric().tilt_gain == 0.75
