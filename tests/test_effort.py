"""The effort and safety figures of a run (casadi_am.sim.effort), on series whose figures are
known in closed form, and in a run's summary."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from casadi_am.sim.effort import TrueStates, effort_metrics

DT = 0.01


def _series(n=1000, tilt_deg=30.0, accel=2.0):
    t = np.arange(n) * DT
    steps = np.arange(n + 1) * DT
    p_B = np.zeros((n + 1, 3))
    p_B[:, 0] = 0.5 * accel * steps**2  # constant acceleration along x
    R = np.repeat(Rotation.from_euler("x", tilt_deg, degrees=True).as_matrix()[None], n + 1, 0)
    R[0] = np.eye(3)
    p_E = p_B + np.array([0.0, 0.0, 0.3])
    alpha = np.zeros((n, 3))
    alpha[:, 1] = 0.02 * np.exp(-t)  # the preset trajectory's tail
    e = alpha + np.array([0.0, 0.0, 0.004])  # and a constant residual
    pdot_Ed = np.tile([0.3, 0.4, 0.0], (n, 1))  # 0.5 m/s
    p_B_d = p_B[:n] + 0.01
    delta = np.tile([0.0, 0.06, 0.08], (n, 1))  # 0.1 m/s
    return t, TrueStates(p_B, R, p_E), e, alpha, pdot_Ed, p_B_d, delta


def test_figures_of_known_series():
    t, truth, e, alpha, pdot_Ed, p_B_d, delta = _series()
    m = effort_metrics(t, truth, e, alpha, pdot_Ed, p_B_d, delta, t_p=2.0, first_entry_s=1.0)
    assert m.peak_tilt_deg == pytest.approx(30.0)
    assert m.peak_base_acceleration_m_s2 == pytest.approx(2.0)
    speed_end = 2.0 * (t[-1] + DT / 2)  # the last period's mean speed
    assert m.peak_effector_speed_m_s == pytest.approx(speed_end, rel=1e-9)
    assert m.peak_base_reference_speed_m_s == pytest.approx(2.0 * (t[-1] - DT / 2), rel=1e-9)
    assert m.peak_command_speed_m_s == pytest.approx(0.5)
    assert m.command_effort_m2_s == pytest.approx(0.25 * len(t) * DT)
    assert m.mean_delta_norm == pytest.approx(0.1)
    window = (t >= 1.0) & (t <= 6.0)
    assert m.terminal_alpha_tail_m == pytest.approx(np.mean(0.02 * np.exp(-t[window])))
    assert m.terminal_residual_m == pytest.approx(0.004)
    after = (t >= 2.0) & (t <= 7.0)
    assert m.post_tp_error_m == pytest.approx(np.mean(np.linalg.norm(e[after], axis=1)))


def test_undefined_figures_are_none():
    t, truth, e, alpha, pdot_Ed, p_B_d, delta = _series()
    no_alpha = np.full_like(alpha, np.nan)
    m = effort_metrics(t, truth, e, no_alpha, pdot_Ed, p_B_d, delta, 2.0, first_entry_s=1.0)
    assert m.terminal_alpha_tail_m is None and m.terminal_residual_m is None  # no alpha
    m = effort_metrics(t, truth, e, alpha, pdot_Ed, p_B_d, delta, 2.0, first_entry_s=None)
    assert m.terminal_alpha_tail_m is None  # never entered ||rho_inf||
    m = effort_metrics(t, truth, e, alpha, pdot_Ed, p_B_d, delta, 50.0, first_entry_s=1.0)
    assert m.post_tp_error_m is None  # t_p after the run


def test_a_runs_summary_carries_them():
    """On the preset method's static-point run: the tilt within the flight controller's limit,
    and the terminal error is the tail of alpha and the loop's residual, each at most their
    sum (the triangle inequality on every sample)."""
    from dataclasses import replace

    from casadi_am.model.platform import FLIGHT_CONTROLLER_TILT
    from casadi_am.sim import load_scenario
    from casadi_am.sim.runner import run_scenario

    sc = replace(load_scenario("static-point"), duration=9.0)
    s = run_scenario(sc, "preset").summary()
    assert 0.0 < s["peak_tilt_deg"] <= np.degrees(FLIGHT_CONTROLLER_TILT) + 1e-9
    assert s["peak_base_acceleration_m_s2"] > 1.0 and s["peak_effector_speed_m_s"] > 0.5
    tail, residual = s["terminal_alpha_tail_m"], s["terminal_residual_m"]
    assert s["terminal_error_m"] <= tail + residual + 1e-12
    assert tail > 0.0 and residual > 0.0
