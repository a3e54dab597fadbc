"""pytest-benchmark timing of a closed-loop run on each plant (``--benchmark-enable`` to
measure; ``casadi-am bench-plant`` measures the plants side by side in one run)."""

import pytest

from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.plants import PLANTS
from casadi_am.sim.runner import default_robot, run_scenario


@pytest.mark.parametrize("plant", PLANTS)
def test_static_point_run(benchmark, plant):
    sim = Simulator(default_robot(), plant=plant)
    sc = load_scenario("static-point")
    res = benchmark.pedantic(run_scenario, args=(sc,), kwargs={"simulator": sim}, rounds=1)
    assert res.metrics.convergence_time_s is not None
