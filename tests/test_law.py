import numpy as np
import pytest

from casadi_am import (
    Envelope,
    MeasurementError,
    PresetTrackingLaw,
    PresetTrajectory,
    TrackingGains,
    design_from_metrics,
    preset_law_function,
)


def test_function_is_named():
    fn = preset_law_function()
    assert fn.name() == "preset_law"
    assert fn.name_out() == [
        "pdot_Ed", "z_int_next", "z", "sigma", "alpha", "eso_next", "delta_hat"
    ]  # fmt: skip
    assert "Lambda" in fn.name_in() and fn.name_in()[-3:] == ["v_sat", "eso", "l"]


def test_law_formula_and_zero_start():
    p_O = np.array([1.0, -1.0, -1.5])
    p_E0 = np.array([0.0, 0.0, -2.1])
    tr = PresetTrajectory(Envelope.design([2, 2, 1.2], 0.02, 5.0), p_E0 - p_O)
    law = PresetTrackingLaw(TrackingGains(), dt=0.01)
    law.reset(tr)
    st = law.step(0.0, p_E0, p_O)
    np.testing.assert_allclose(st.z, 0.0, atol=1e-15)
    np.testing.assert_allclose(st.sigma, 0.0, atol=1e-15)
    np.testing.assert_allclose(st.pdot_Ed, tr.alpha_dot(0.0), atol=1e-15)
    # A later step with an off-trajectory error, checked against the formula.
    p_E = p_E0 + np.array([0.01, -0.02, 0.03])
    z_int = law.z_int.copy()
    st = law.step(0.5, p_E, p_O, pdot_O=np.array([0.1, 0, 0]))
    z = (p_E - p_O) - tr.alpha(0.5)
    sigma = z + 0.2 * z_int
    expected = np.array([0.1, 0, 0]) + tr.alpha_dot(0.5) - 0.2 * z - 1.2 * sigma
    np.testing.assert_allclose(st.pdot_Ed, expected, atol=1e-13)
    np.testing.assert_allclose(law.z_int, z_int + 0.01 * z, atol=1e-15)


def test_theorem_1_on_ideal_plant_with_bounded_delta():
    """pdot_E = pdot_E,d + Delta with ||Delta|| <= delta_E keeps |e| < rho at every step."""
    gains = TrackingGains(Lambda=0.2, K=1.2, delta_E=0.01)
    p_O = np.array([1.0, -1.0, -1.5])
    p_E = np.array([0.0, 0.0, -2.1])
    rep = design_from_metrics(p_E - p_O, 0.02, 5.0, gains=gains)
    assert rep.theorem_holds
    dt = 0.002
    law = PresetTrackingLaw(gains, dt=dt)
    law.reset(rep.trajectory)
    rng = np.random.default_rng(0)
    worst = 0.0
    for k in range(int(15.0 / dt)):
        t = k * dt
        cmd = law.step(t, p_E, p_O).pdot_Ed
        delta = rng.normal(size=3)
        delta *= gains.delta_E * rng.uniform() / np.linalg.norm(delta)
        p_E = p_E + dt * (cmd + delta)
        ratio = np.max(np.abs(p_E - p_O) / rep.envelope.rho(t + dt))
        worst = max(worst, ratio)
    assert worst < 1.0
    assert np.linalg.norm(p_E - p_O) < np.linalg.norm(rep.envelope.rho_inf)


def test_requires_reset():
    law = PresetTrackingLaw()
    with pytest.raises(Exception, match="reset"):
        law.step(0.0, np.zeros(3), np.ones(3))


def test_nan_measurement():
    tr = PresetTrajectory(Envelope.design([2, 2, 1.2], 0.02, 5.0), [-1.0, 1.0, -0.6])
    law = PresetTrackingLaw()
    law.reset(tr)
    with pytest.raises(MeasurementError, match="p_E"):
        law.step(0.1, np.array([np.nan, 0, 0]), np.zeros(3))


def test_time_before_the_start_is_refused():
    """``law.step(-1.0, ...)`` returned about 25 m/s; a time before the task is an error."""
    import numpy as np
    import pytest

    from casadi_am import MeasurementError, PresetTrackingLaw, TrackingGains, design_from_metrics

    report = design_from_metrics(np.array([-1.0, 1.0, -0.6]), rho_inf=0.02, t_p=5.0)
    law = PresetTrackingLaw(TrackingGains(), dt=0.01)
    law.reset(report.trajectory)
    with pytest.raises(MeasurementError, match="before the task started"):
        law.step(-1.0, np.zeros(3), np.ones(3))


def _law_after_a_step(speed_limit, anti_windup=True):
    """One step of the law 1 m behind its preset trajectory on x: the request is about 1.9 m/s
    on x, 0.5 m/s on y and 0.3 m/s on z."""
    p_O = np.array([1.0, -1.0, -1.5])
    p_E0 = np.array([0.0, 0.0, -2.1])
    tr = PresetTrajectory(Envelope.design([2, 2, 1.2], 0.02, 5.0), p_E0 - p_O)
    law = PresetTrackingLaw(TrackingGains(anti_windup=anti_windup), 0.01, speed_limit)
    law.reset(tr)
    law.z_int = np.array([0.1, 0.0, 0.0])
    st = law.step(1.0, tr.alpha(1.0) + p_O - np.array([1.0, 0.0, 0.0]), p_O)
    return law, st, tr


def test_anti_windup_takes_the_part_beyond_the_speed_limit_out_of_the_integral():
    """``z_int <- z_int + dt (z - d / K)``, ``d = clip(pdot_Ed, -v, v) - pdot_Ed``: only on the
    axis whose request passes the limit, by exactly that part."""
    free, st0, _ = _law_after_a_step(None)
    limit = np.array([0.3, 1.5, 1.0])
    law, st, _ = _law_after_a_step(limit)
    np.testing.assert_array_equal(st.pdot_Ed, st0.pdot_Ed)  # the request is the paper's
    assert st.pdot_Ed[0] > limit[0] and np.all(np.abs(st.pdot_Ed[1:]) < limit[1:])
    d = np.clip(st.pdot_Ed, -limit, limit) - st.pdot_Ed
    np.testing.assert_allclose(law.z_int, free.z_int - 0.01 * d / 1.2, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(law.z_int[1:], free.z_int[1:])  # within the limit: no change


def test_within_the_speed_limit_the_law_is_the_papers_to_the_bit():
    free, st0, _ = _law_after_a_step(None)
    law, st, _ = _law_after_a_step(np.full(3, 5.0))
    off, st_off, _ = _law_after_a_step(np.array([0.3, 1.5, 1.0]), anti_windup=False)
    for other, step in ((law, st), (off, st_off)):
        np.testing.assert_array_equal(other.z_int, free.z_int)
        np.testing.assert_array_equal(step.pdot_Ed, st0.pdot_Ed)
    assert np.all(np.isinf(off.v_sat))


def test_generated_controller_step_unwinds_as_the_python_law():
    """The generated controller step's model (what its C is checked against) gives the
    Python law's request and next integral on a saturating input."""
    from casadi_am import Limits
    from casadi_am.allocation.weights import AllocationWeights
    from casadi_am.native.steps import CONTROLLER_INPUTS, controller_step_function
    from casadi_am.sim.runner import default_robot

    limits = Limits()
    law, st, tr = _law_after_a_step(limits.base_velocity)
    paper, _, _ = _law_after_a_step(None)
    assert np.any(np.abs(st.pdot_Ed) > limits.base_velocity)  # the case under test
    assert np.any(paper.z_int != law.z_int)
    robot = default_robot()
    fn = controller_step_function(robot, limits, AllocationWeights(), TrackingGains(), 0.01)
    p_O = np.array([1.0, -1.0, -1.5])
    q = robot.arm.ik(robot.arm.centre())
    values = {
        "t": 1.0,
        "p_E": tr.alpha(1.0) + p_O - np.array([1.0, 0.0, 0.0]),
        "p_O": p_O,
        "pdot_O": np.zeros(3),
        "R_B": np.eye(3),
        "omega": np.zeros(3),
        "q": q,
        "p_B": np.array([0.0, 0.0, -1.8]),
        "z_int": np.array([0.1, 0.0, 0.0]),
        "eso": np.concatenate([tr.e0, np.zeros(3)]),  # the law's observer before its step
        "s": np.concatenate([[0.0, 0.0, -1.8], robot.arm.centre()]),
        "sdot_prev": np.zeros(6),
        "e0": tr.e0,
        "b": tr.b,
        "c": np.asarray(tr.c, dtype=float),
        "decay": tr.envelope.decay,
    }
    out = fn.model(*(values[n] for n in CONTROLLER_INPUTS))
    names = fn.model.name_out()
    pdot = np.asarray(out[names.index("pdot_Ed")]).ravel()
    z_next = np.asarray(out[names.index("z_int_next")]).ravel()
    np.testing.assert_allclose(pdot, st.pdot_Ed, rtol=0, atol=1e-13)
    np.testing.assert_allclose(z_next, law.z_int, rtol=0, atol=1e-13)


def test_the_anchors_share_is_given_up_after_the_allocation():
    """``z_int <- z_int - a (p_B,d - s_B - dt sdot_B) / K``: nothing at ``a = 0`` (the law
    bit for bit), exactly that at ``a`` > 0; shares outside [0, 1] are refused."""
    from casadi_am import ConfigurationError
    from casadi_am.tracking.law import anchor_unwind_function

    fn = anchor_unwind_function()
    assert fn.name() == "anchor_unwind" and fn.name_out() == ["z_int_next"]
    s_B, sdot_B = np.array([0.0, 0.0, -1.8]), np.array([0.4, -0.4, -0.3])
    p_B_d = np.array([0.01, -0.01, -1.79])  # anchored: the base is below its reference
    z_int = np.array([0.1, -0.2, 0.3])
    off = PresetTrackingLaw(TrackingGains(anchor_unwind=0.0), 0.01)
    off.z_int = z_int.copy()
    off.unwind_anchor(s_B, sdot_B, p_B_d)
    np.testing.assert_array_equal(off.z_int, z_int)  # share 0: the same bits
    paper = PresetTrackingLaw(TrackingGains(anti_windup=False), 0.01)
    paper.z_int = z_int.copy()
    paper.unwind_anchor(s_B, sdot_B, p_B_d)
    np.testing.assert_array_equal(paper.z_int, z_int)  # no anti-windup: the paper's law
    on = PresetTrackingLaw(TrackingGains(anchor_unwind=0.6), 0.01)
    on.z_int = z_int.copy()
    on.unwind_anchor(s_B, sdot_B, p_B_d)
    anchored = p_B_d - (s_B + 0.01 * sdot_B)
    assert np.all(np.abs(anchored) > 1e-3)
    np.testing.assert_allclose(on.z_int, z_int - 0.6 * anchored / 1.2, rtol=0, atol=1e-15)
    axes = PresetTrackingLaw(TrackingGains(anchor_unwind=[0.4, 0.4, 0.9]), 0.01)
    axes.z_int = z_int.copy()
    axes.unwind_anchor(s_B, sdot_B, p_B_d)  # one share per axis, as the band is per axis
    share = np.array([0.4, 0.4, 0.9])
    np.testing.assert_allclose(axes.z_int, z_int - share * anchored / 1.2, rtol=0, atol=1e-15)
    np.testing.assert_array_equal(TrackingGains(anchor_unwind=0.3).anchor_share, [0.3] * 3)
    np.testing.assert_array_equal(TrackingGains(anchor_unwind=np.array(share)).anchor_unwind, share)
    bad_values = (-0.1, 1.5, float("nan"), True, "half", [0.4, 1.2, 0.3], [0.1, 0.2], [True] * 3)
    for bad in bad_values:
        with pytest.raises(ConfigurationError, match="anchor_unwind"):
            TrackingGains(anchor_unwind=bad)


def test_generated_controller_step_gives_up_the_anchors_share_as_python():
    """The generated controller step's ``z_int_next`` is the Python law's after the same
    period's allocation, with the base 10 cm below its reference (the anchor at work)."""
    from casadi_am import Limits
    from casadi_am.allocation.weights import AllocationWeights
    from casadi_am.native.steps import CONTROLLER_INPUTS, controller_step_function
    from casadi_am.sim.runner import default_robot

    limits, robot = Limits(), default_robot()
    gains = TrackingGains(anchor_unwind=[0.4, 0.4, 0.9])  # per axis, through the C step
    _, _, tr = _law_after_a_step(limits.base_velocity)
    law = PresetTrackingLaw(gains, 0.01, limits.base_velocity)
    law.reset(tr)
    law.z_int = np.array([0.1, 0.0, 0.0])
    p_O = np.array([1.0, -1.0, -1.5])
    p_E = tr.alpha(1.0) + p_O - np.array([1.0, 0.0, 0.0])
    st = law.step(1.0, p_E, p_O)
    s = np.concatenate([[0.0, 0.0, -1.8], robot.arm.centre()])
    values = {
        "t": 1.0, "p_E": p_E, "p_O": p_O, "pdot_O": np.zeros(3), "R_B": np.eye(3),
        "omega": np.zeros(3), "q": robot.arm.ik(robot.arm.centre()),
        "p_B": np.array([0.0, 0.0, -1.7]), "z_int": np.array([0.1, 0.0, 0.0]),
        "eso": np.concatenate([tr.e0, np.zeros(3)]), "s": s, "sdot_prev": np.zeros(6),
        "e0": tr.e0, "b": tr.b, "c": np.asarray(tr.c, dtype=float), "decay": tr.envelope.decay,
    }  # fmt: skip
    fn = controller_step_function(robot, limits, AllocationWeights(), gains, 0.01)
    out = dict(zip(fn.model.name_out(), fn.model(*(values[n] for n in CONTROLLER_INPUTS)),
                   strict=True))  # fmt: skip
    sdot, p_B_d = (np.asarray(out[n]).ravel() for n in ("sdot", "p_B_d"))
    assert np.max(np.abs(p_B_d - (s[:3] + 0.01 * sdot[:3]))) > 0.05  # anchored
    np.testing.assert_allclose(np.asarray(out["pdot_Ed"]).ravel(), st.pdot_Ed, atol=1e-13)
    law.unwind_anchor(s[:3], sdot[:3], p_B_d)
    np.testing.assert_allclose(np.asarray(out["z_int_next"]).ravel(), law.z_int, atol=1e-13)


def test_no_integral_wind_up_in_closed_loop():
    """A 2.5 m move at t_p = 5 s asks about 2.4 m/s against the base's 1.5: without the
    anti-windup the integral winds up and the error settles after 10 s (measured: 9.96 s,
    terminal 6.5 cm); with it, by t_p (3.45 s, 1.5 cm). The compiled loop (where the law is
    part of the compiled period) gives the Python loop's run."""
    from dataclasses import replace

    from casadi_am.sim import Simulator
    from casadi_am.sim.runner import default_robot, run_scenario

    from .factories import move_task

    sc = move_task(2.5, 5.0)
    cc = Simulator(default_robot(), compiled=True)
    on = run_scenario(sc, "preset", 0, simulator=cc, compiled=True)
    paper = replace(sc, gains=replace(sc.gains, anti_windup=False))
    off = run_scenario(paper, "preset", 0).metrics  # Python: no second library to compile
    assert on.metrics.convergence_time_s is not None
    assert on.metrics.convergence_time_s <= sc.t_p < (off.convergence_time_s or np.inf)
    assert on.metrics.terminal_error_m < 0.5 * off.terminal_error_m
    py = run_scenario(sc, "preset", 0)
    np.testing.assert_allclose(on.series["e"], py.series["e"], rtol=0, atol=1e-9)


def test_bad_anti_windup_inputs_are_typed_errors():
    from casadi_am import ConfigurationError

    with pytest.raises(ConfigurationError, match="anti_windup = 1: expected True or False"):
        TrackingGains(anti_windup=1)
    with pytest.raises(ConfigurationError, match="speed_limit"):
        PresetTrackingLaw(TrackingGains(), 0.01, np.array([1.0, -1.0, 1.0]))
    with pytest.raises(ConfigurationError, match="one or 3 positive numbers"):
        PresetTrackingLaw(TrackingGains(), 0.01, np.ones(4))


def test_measurements_that_are_no_attitude_or_joint_angle_are_refused():
    """``R_B = 2 I`` and joints at 3 rad were accepted by a controller's step; they are not
    measurements of this vehicle: a MeasurementError saying what was expected."""
    from casadi_am.controllers.base import Measurement

    meas = Measurement(0.0, np.zeros(3), np.zeros(3), 2 * np.eye(3), np.zeros(3), np.zeros(3))
    with pytest.raises(MeasurementError, match=r"R_B .*not a rotation matrix"):
        meas.validated()
    mirror = np.diag([1.0, 1.0, -1.0])  # orthonormal, but a reflection
    with pytest.raises(MeasurementError, match=r"det R = -1"):
        Measurement(0.0, np.zeros(3), np.zeros(3), mirror, np.zeros(3), np.zeros(3)).validated()
    joints = Measurement(0.0, np.zeros(3), np.zeros(3), np.eye(3), np.zeros(3), np.full(3, 3.0))
    with pytest.raises(MeasurementError, match=r"q .*outside the joints' range"):
        joints.validated((-0.6, 1.5))
    joints.validated()  # without a range, only finiteness and shape


def test_gain_and_shape_errors_say_what_they_are():
    """A negative gain is a configuration error (it was an EnvelopeError), and a 2-vector
    ``e0`` is named with its value (it was "e0 = nan")."""
    from casadi_am import ConfigurationError, EnvelopeError, TrackingGains, design_from_metrics

    with pytest.raises(ConfigurationError, match=r"tracking gain K = .*positive") as info:
        TrackingGains(K=-1)
    assert not isinstance(info.value, EnvelopeError)
    with pytest.raises(EnvelopeError, match=r"e0 = \[1\., 1\.\]: has shape \(2,\)"):
        design_from_metrics(np.array([1.0, 1.0]), 0.02, 5.0)
