"""pytest-benchmark timing of a closed-loop run on each plant and on the compiled path
(``--benchmark-enable`` to measure; ``casadi-am bench-plant`` and ``casadi-am bench-sim``
measure them side by side in one run)."""

import pytest

from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.plants import PLANTS
from casadi_am.sim.runner import default_robot, run_grasp_and_carry, run_scenario


@pytest.mark.parametrize("plant", PLANTS)
def test_static_point_run(benchmark, plant):
    sim = Simulator(default_robot(), plant=plant)
    sc = load_scenario("static-point")
    res = benchmark.pedantic(run_scenario, args=(sc,), kwargs={"simulator": sim}, rounds=1)
    assert res.metrics.convergence_time_s is not None


@pytest.mark.parametrize("method", ["preset", "clik", "mpc"])
def test_static_point_run_compiled(benchmark, method):
    """The compiled path's run (the MPC's: its generated step, its periods in C)."""
    sim = Simulator(default_robot(), compiled=True)
    sc = load_scenario("static-point")
    run_scenario(sc, method, simulator=sim, compiled=True)  # build (and compile) once
    res = benchmark.pedantic(
        run_scenario,
        args=(sc, method),
        kwargs={"simulator": sim, "compiled": True},
        rounds=3,
    )
    assert res.metrics.convergence_time_s is not None  # a run, not a failure
    if method == "preset":  # the baselines' static-point gains do not keep it (docs/results.md)
        assert res.metrics.envelope_violation_steps == 0


@pytest.mark.parametrize("method", ["preset", "clik", "mpc"])
def test_grasp_and_carry_mission_compiled(benchmark, method):
    """A grasp-and-carry mission (two 20 s legs) on the compiled path."""
    sim = Simulator(default_robot(), compiled=True)
    run_grasp_and_carry("aerial-grasping", method, simulator=sim, compiled=True)  # build once
    mission = benchmark.pedantic(
        run_grasp_and_carry,
        args=("aerial-grasping", method),
        kwargs={"simulator": sim, "compiled": True},
        rounds=3,
    )
    assert mission.grasp.metrics.envelope_violation_steps == 0


@pytest.mark.parametrize("payload", [0.0, 0.4])
def test_mpc_run_compiled_by_payload(benchmark, payload):
    """The MPC's compiled run with an unmodelled payload [kg] at the effector: the robustness
    study's heavy cells, where its arm sits at its box and most of its QPs are constrained
    (docs/robustness.md, the speed section)."""
    from casadi_am.sim.disturbances import disturbed_settings

    base = Simulator(default_robot(), compiled=True)
    sim = base.with_settings(disturbed_settings(base.settings, {"payload": payload}))
    sc = load_scenario("static-point")
    run_scenario(sc, "mpc", simulator=sim, compiled=True)  # build (and compile) once
    res = benchmark.pedantic(
        run_scenario, args=(sc, "mpc"), kwargs={"simulator": sim, "compiled": True}, rounds=3
    )
    assert not res.crashed  # a run, not a failure
    assert int(res.series["fallback"].sum()) == 0  # every period the QP's own answer
