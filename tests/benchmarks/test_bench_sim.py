"""pytest-benchmark timing of a closed-loop run (``--benchmark-enable`` to measure)."""

from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.runner import default_robot, run_scenario


def test_static_point_run(benchmark):
    sim = Simulator(default_robot())
    sc = load_scenario("static-point")
    res = benchmark.pedantic(run_scenario, args=(sc,), kwargs={"simulator": sim}, rounds=1)
    assert res.metrics.convergence_time_s is not None
