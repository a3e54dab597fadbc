"""The designer knows the vehicle: a promise is judged against what base and arm deliver
(casadi_am.tracking.feasibility), and the verdict agrees with the closed loop."""

import json
import re
from dataclasses import replace

import numpy as np
import pytest

from casadi_am import InfeasibleTaskError, design_from_metrics
from casadi_am.allocation.limits import Limits, capacity
from casadi_am.cli import main
from casadi_am.cli.common import vehicle_verdict_of
from casadi_am.exceptions import UnknownPlantError
from casadi_am.model.platform import FLIGHT_CONTROLLER_TILT_DEG
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.runner import default_robot, run_scenario
from casadi_am.sim.scenario import BUILT_IN
from casadi_am.studies.parallel import RunSpec, run_one
from casadi_am.tracking.feasibility import (
    STEADY_ERROR,
    SUGGESTION_FACTOR,
    TILT_COUPLING,
    Capacity,
    effector_lag,
    tilt_coupling,
)
from casadi_am.tracking.gains import TrackingGains

from .factories import move_task, static_point_with


@pytest.mark.parametrize("name", BUILT_IN)
def test_every_shipped_scenario_is_feasible(name):
    verdict = load_scenario(name).feasibility()
    assert verdict.feasible, verdict.reason
    assert np.all(verdict.margin > 0) and verdict.min_feasible_t_p == load_scenario(name).t_p


def test_a_preset_time_too_short_is_infeasible_with_the_shortest_one():
    """Static point at t_p = 3 s asks 1.2 m/s and 11 m/s^2 on x against the base's 1.3 m/s
    and 2.1 m/s^2 (after the margin): refused, with a shortest feasible t_p between 3 and 5 s
    (the shipped one), at which it is feasible."""
    sc = load_scenario("static-point")
    verdict = sc.feasibility(t_p=3.0)
    assert not verdict.feasible and verdict.axis == 0 and "on x" in verdict.reason
    assert verdict.peak_acceleration[0] > 10 > verdict.capacity.base_acceleration[0]
    shortest = verdict.min_feasible_t_p
    assert shortest is not None and 3.0 < shortest < 5.0
    assert sc.feasibility(t_p=shortest).feasible


@pytest.fixture(scope="module")
def compiled_sim():
    return Simulator(default_robot(), compiled=True)


def test_the_verdict_agrees_with_the_closed_loop(compiled_sim):
    """Refused tasks break their envelope in closed loop; a 2.5 m move refused at 5 s keeps
    it at the suggested preset time (one seed each, the compiled loop)."""

    def worst(sc):
        res = run_scenario(sc, "preset", 0, simulator=compiled_sim, compiled=True)
        return res.metrics.worst_envelope_ratio

    sc = load_scenario("static-point")
    assert not sc.feasibility(t_p=3.0).feasible
    assert worst(replace(sc, t_p=3.0, duration=10.0)) > 1
    refused = move_task(2.5, 5.0).feasibility()
    assert not refused.feasible and worst(move_task(2.5, 5.0)) > 1
    t_p, suggested = refused.min_feasible_t_p, refused.suggested_t_p
    assert t_p is not None and 5.0 < t_p < 10.0 and suggested == SUGGESTION_FACTOR * t_p
    assert move_task(2.5, suggested).feasibility().feasible
    assert worst(move_task(2.5, suggested)) < 1


def test_a_diagonal_start_reserves_z_for_the_base_altitude_error():
    """Only when x and y are driven at once past the base's per-axis acceleration, only on
    z, and on the law's second lobe: zero before the start, largest ln(K^2/Lambda^2)/(K -
    Lambda) later, TILT_COUPLING times the excess there."""
    cap, gains = replace(capacity(), tilt_coupling=0.004), TrackingGains()
    t = np.arange(0.0, 20.0, 0.01)
    a = np.zeros((t.size, 3))
    a[:100, 0] = 6.0  # along x alone: no reserve
    assert not tilt_coupling(t, a, cap, gains).any()
    a[50:100, 1] = 5.0  # now both at once from t = 0.5 s, 5 m/s^2 on the smaller
    out = tilt_coupling(t, a, cap, gains)
    assert not out[:, :2].any() and not out[:50, 2].any()
    excess = 5.0 - cap.base_acceleration[0]
    assert out[:, 2].max() == pytest.approx(0.004 * excess)
    k, lam = 1.2, 0.2
    peak = 0.5 + np.log(k**2 / lam**2) / (k - lam)
    assert t[np.argmax(out[:, 2])] == pytest.approx(peak, abs=0.01)


def _at_the_old_horizontal_limit(sc):
    """``sc`` flown by a vehicle whose base may accelerate at 2.5 m/s^2 on x and y too (the
    default before 2.0), as a scenario file's ``[limits]`` sets it."""
    return replace(sc, vehicle=static_point_with(limits={"base_acceleration": 2.5}).vehicle)


def _diagonal_task(sc):
    """The reserve's deciding task at 2.5 m/s^2 (docs/feasibility.md): 1.13 m along the
    diagonal with static point's 0.6 m climb, ``t_p`` = 4 s, ``rho_inf`` = 1 cm."""
    u = np.array([1.0, -1.0]) / np.sqrt(2.0)
    return replace(
        sc,
        target=sc.start + np.array([1.13 * u[0], 1.13 * u[1], 0.6]),
        t_p=4.0,
        rho_inf=np.full(3, 0.01),
        duration=14.0,
    )


NOMINAL_STEADY_ERROR = np.array([0.60e-3, 0.54e-3, 0.22e-3])
"""[m] the steady error the tilt reserve was calibrated with (the nominal vehicle's, the
shipped value until 2026-12-24): the reserve's tests judge with it, as its calibration did."""


def _accepted_with(task, coupling=None, plant="casadi"):
    """The designer's verdict on ``task`` with the nominal steady error, on ``plant``, with
    ``coupling`` [s^2] as its tilt reserve (``None``: the plant's)."""
    cap = replace(task.vehicle.capacity(plant), steady_error=NOMINAL_STEADY_ERROR)
    if coupling is not None:
        cap = replace(cap, tilt_coupling=coupling)
    return task.feasibility(capacity=cap).feasible


def test_the_diagonal_task_keeps_its_envelope_without_a_tilt_reserve():
    """The tilt reserve's deciding task: a reserve of 0.004 s^2 refuses it at 2.5 m/s^2 on x
    and y, 0.003 does not. On the plant before its two-body coupling the diagonal start at 2.5
    m/s^2 sagged the base and the task, accepted without the reserve, left its envelope. With
    the coupling, accepted without one (judged with the nominal vehicle's steady error, as the
    reserve was calibrated), it keeps its envelope flown on the nominal vehicle at both
    limits (docs/feasibility.md). A drawn flight is judged with the drawn flights' steady
    error: drawn flight 2, whose position sensor reads 3.0 mm off on z, breaks the task on z
    at t_p (1.15 at 2.0 m/s^2), for which the nominal steady error (0.2 mm on z) leaves no
    room, and with the drawn flights' steady error the designer refuses the task."""
    task = _diagonal_task(load_scenario("static-point"))
    old = _at_the_old_horizontal_limit(task)
    assert _accepted_with(old, 0.003) and not _accepted_with(old, 0.004)
    assert TILT_COUPLING == 0.0
    nominal = {"dispersion": 0.0}
    for sc in (old, task):
        assert _accepted_with(sc, TILT_COUPLING)
        out = run_one(RunSpec(sc, "preset", 0, compiled=True, disturbances=nominal))
        assert out["worst_envelope_ratio"] < 0.95, out["worst_envelope_ratio"]
    # With the drawn flights' steady error (the sensors' biases, 6.3-7.1 mm) the designer keeps
    # more of a 1 cm rho_inf free and refuses it: the flight that breaks it is refused.
    assert not task.feasibility().feasible
    drawn = {"dispersion": 1.0}
    out = run_one(RunSpec(task, "preset", 2, compiled=True, disturbances=drawn))
    assert out["worst_envelope_ratio"] > 1.0


def test_a_tight_rho_inf_is_accepted_at_the_default_limit_and_holds(compiled_sim):
    """Static point with rho_inf = 1 cm: at 2.5 m/s^2 on x and y the base sagged in the diagonal
    start and the designer, with its reserve, refused it on z with a suggested preset time. At
    the default limit, judged with the nominal vehicle's steady error, it is accepted on both
    plants, and it holds on each in the nominal flight. With the drawn flights' bound (7.2 mm
    on x) too little of the 1 cm is left on x: refused, with a longer preset time named."""
    sc = load_scenario("static-point")
    tight = replace(sc, rho_inf=np.full(3, 0.01))
    old = _at_the_old_horizontal_limit(tight)
    assert not _accepted_with(old, 0.004)
    for plant in ("casadi", "mujoco"):
        assert _accepted_with(tight, plant=plant)
    drawn = tight.feasibility()
    assert not drawn.feasible and drawn.axis == 0 and drawn.suggested_t_p > tight.t_p
    res = run_scenario(tight, "preset", 0, simulator=compiled_sim, compiled=True)
    assert res.metrics.worst_envelope_ratio < 1
    res = run_scenario(tight, "preset", 0, plant="mujoco")
    assert res.metrics.worst_envelope_ratio < 1
    with pytest.raises(UnknownPlantError):
        tight.feasibility(plant="gazebo")


def test_static_point_at_four_seconds_is_refused_at_the_default_limit():
    """At 2.0 m/s^2 on x and y the base cannot follow static point's start at ``t_p`` = 4 s
    (the tuning seeds agree: 3 of 10 leave the envelope, docs/robustness.md); the designer
    refuses it and suggests a longer preset time, which it accepts."""
    sc = load_scenario("static-point")
    verdict = replace(sc, t_p=4.0).feasibility()
    assert not verdict.feasible and verdict.suggested_t_p is not None
    assert verdict.suggested_t_p > 4.0
    assert replace(sc, t_p=verdict.suggested_t_p).feasibility().feasible


def test_rho_inf_below_the_steady_error_is_refused_saying_what_would_do():
    sc = load_scenario("static-point")
    verdict = replace(sc, rho_inf=np.array([0.02, 0.02, 0.5 * STEADY_ERROR[2]])).feasibility()
    assert not verdict.feasible and verdict.axis == 2
    assert "steady error" in verdict.reason and f"{1000 * STEADY_ERROR[2]:.2f} mm" in verdict.reason


def test_a_tight_rho0_gets_the_smallest_wider_one_at_the_same_t_p():
    """rho0 = |e0| + 0.1 m makes Lemma 1's c large and the start too hard for the base: the
    designer names both ways out, a longer preset time and a wider rho0, and each works."""
    sc = load_scenario("static-point")
    tight = replace(sc, rho0=np.abs(sc.start - sc.target) + 0.1)
    verdict = tight.feasibility()
    assert not verdict.feasible and verdict.rho0_factor is not None
    assert 1.0 < verdict.rho0_factor < 4.0 and "widen rho0" in verdict.advice
    assert verdict.as_dict()["rho0_factor"] == verdict.rho0_factor
    assert replace(tight, rho0=verdict.rho0_factor * tight.rho0).feasibility().feasible
    assert not replace(tight, rho0=0.95 * verdict.rho0_factor * tight.rho0).feasibility().feasible


def test_capacity_reads_the_limits_and_the_tilt():
    """The horizontal acceleration is the smaller of the allocation's limit and g tan(tilt)."""
    cap = capacity(Limits(base_acceleration=20.0))
    np.testing.assert_allclose(cap.base_acceleration[:2], 0.85 * 9.81 * np.tan(np.deg2rad(35)))
    assert cap.base_acceleration[2] == pytest.approx(0.85 * 20.0)
    assert np.all(cap.arm_stroke == pytest.approx(0.5 * 0.5 * np.array([0.16, 0.16, 0.08])))


def test_the_arm_takes_up_what_its_stroke_allows():
    """A demand faster than the base for a short while: the arm's stroke takes up the lag
    (no effector lag); for longer, the effector falls behind."""
    cap = Capacity(np.full(3, 1.0), np.full(3, 100.0), np.full(3, 1.0), np.full(3, 0.05))
    dt = 0.01
    for seconds, lags in ((0.05, False), (0.5, True)):
        n = int(seconds / dt)
        v = np.zeros((200, 3))
        v[:n, 0] = 1.5  # 0.5 m/s above the base's limit
        alpha = np.cumsum(v, axis=0) * dt
        lag = effector_lag(alpha, v, cap, dt)
        assert (lag[:, 0].max() > 1e-3) == lags
        assert lag[:, 1:].max() == 0.0


def test_the_design_api_gives_the_verdict():
    e0 = np.array([-1.0, 1.0, -0.6])
    report = design_from_metrics(e0, 0.02, 3.0, rho0=[2.0, 2.0, 1.2], capacity=capacity())
    assert report.feasibility is not None and not report.feasibility.feasible
    assert any("NOT feasible for the vehicle" in m for m in report.messages)
    assert report.feasibility.min_feasible_t_p is not None
    assert design_from_metrics(e0, 0.02, 5.0, rho0=[2.0, 2.0, 1.2]).feasibility is None


def test_the_cli_refuses_an_infeasible_preset_task_in_one_line(capsys, tmp_path):
    assert main(["simulate", "--t-p", "3", "--json", str(tmp_path / "s.json")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    shortest = float(re.search(r"smallest feasible preset time .* is ([0-9.]+) s", err).group(1))
    suggested = float(re.search(r"use --t-p ([0-9.]+)", err).group(1))
    assert 3.0 < shortest < 5.0 and "--allow-infeasible" in err
    assert suggested == pytest.approx(SUGGESTION_FACTOR * shortest, abs=0.01)
    assert not (tmp_path / "s.json").exists()
    argv = ["simulate", "--t-p", "3", "--compiled", "--allow-infeasible", "--json", "-"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["vehicle_verdict"]["feasible"] is False
    assert data["envelope_violation_steps"] > 0  # the verdict was right
    sc = load_scenario("static-point")
    with pytest.raises(InfeasibleTaskError):
        vehicle_verdict_of(sc, 3.0, ["clik", "preset"], False)
    # CLIK alone is run against the same envelope: not refused, its verdict reported.
    assert vehicle_verdict_of(sc, 3.0, ["clik"], False)["feasible"] is False
    assert main(["envelope", "--scenario", "static-point", "--t-p", "3"]) == 4


def test_envelope_of_a_scenario_prints_the_verdict(capsys):
    assert main(["envelope", "--scenario", "peg-in-hole", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["feasible"] is True and data["min_feasible_t_p_s"] == 5.0
    assert data["suggested_t_p_s"] == 5.0  # a feasible task keeps its own
    assert len(data["margin_m"]) == 3 and data["capacity"]["arm_stroke_m"]
    assert main(["envelope", "--e0", "1", "1", "1"]) == 2
    assert "--scenario" in capsys.readouterr().err


def test_drawn_tasks_are_reachable_and_the_same_for_a_seed():
    from casadi_am.studies.soundness import DISTANCE, draw_tasks

    a, b = draw_tasks(12, seed=3), draw_tasks(12, seed=3)
    assert [t.target.tolist() for t in a] == [t.target.tolist() for t in b]
    for t in a:
        d = np.linalg.norm(t.target - t.start)
        assert DISTANCE[0] <= d <= DISTANCE[1] and -3.5 < t.target[2] < -0.7
        assert np.all(t.rho0 > np.abs(t.start - t.target)) and t.duration > t.t_p


def test_soundness_counts_each_verdict_against_its_outcome():
    from casadi_am.studies.soundness import summarise

    def row(kind, feasible, kept, within_tilt=True):
        return {"kind": kind, "feasible": feasible, "kept": kept, "within_tilt": within_tilt}

    rows = [
        row("asked", True, True),
        row("asked", True, False),
        row("asked", False, False),
        row("suggested", False, True, within_tilt=False),
        row("asked", False, True),
        row("asked", True, True, within_tilt=False),  # kept its envelope past the tilt limit
    ]
    s = summarise(rows)
    assert s["accepted"] == 3 and s["refused"] == 2
    assert s["soundness"] == pytest.approx(2 / 3) and s["precision_of_refusal"] == 0.5
    assert s["soundness_at_suggested_t_p"] == 1.0 and s["accepted_fraction"] == 0.6
    # Judged with the vehicle, a task counts only where it also kept the tilt limit.
    assert s["soundness_within_tilt"] == pytest.approx(1 / 3)
    assert s["soundness_at_suggested_t_p_within_tilt"] == 0.0
    assert summarise([])["soundness"] is None


def test_the_soundness_command_runs_and_writes_its_files(tmp_path, capsys):
    argv = ["soundness", "--tasks", "3", "--seeds", "1", "--compiled", "--jobs", "1"]
    assert main([*argv, "--out", str(tmp_path), "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["tasks"] == 3 and data["accepted"] + data["refused"] + data["no_design"] == 3
    for r in data["rows"]:  # each task's largest peak tilt, judged against the vehicle's limit
        assert r["within_tilt"] == (r["peak_tilt_max_deg"] <= FLIGHT_CONTROLLER_TILT_DEG)
    assert {p.name for p in tmp_path.iterdir()} >= {
        "soundness.json",
        "soundness.csv",
        "soundness.png",
    }


def test_the_steady_error_keeps_room_for_the_sensors_biases():
    """Static point at ``t_p`` = 8 s with ``rho_inf`` = 3 mm: with the nominal vehicle's steady
    error (0.2-0.6 mm) the designer accepted it, and the drawn flight of seed 0 leaves the
    envelope (4 of the evaluation seeds 0-19 keep it): the sensors' biases, which the loop
    cannot remove, put the true effector 2-6 mm off. With the drawn flights' steady error it
    is refused, saying so and naming the ``rho_inf`` that would do; at 8 mm it is accepted and
    the same flight keeps it (20 of 20)."""
    sc = replace(load_scenario("static-point"), t_p=8.0, duration=15.0)
    tight = replace(sc, rho_inf=np.full(3, 0.003))
    assert _accepted_with(tight, TILT_COUPLING)  # with the nominal steady error
    drawn = {"dispersion": 1.0}
    out = run_one(RunSpec(tight, "preset", 0, compiled=True, disturbances=drawn))
    assert out["worst_envelope_ratio"] > 1.0
    verdict = tight.feasibility()
    assert not verdict.feasible and "steady error holding a point" in verdict.reason
    assert f"at least {1000 * STEADY_ERROR[2]:.2f} mm would be accepted on z" in verdict.reason
    wider = replace(sc, rho_inf=np.full(3, 0.008))
    assert wider.feasibility().feasible
    out = run_one(RunSpec(wider, "preset", 0, compiled=True, disturbances=drawn))
    assert out["worst_envelope_ratio"] < 1.0
