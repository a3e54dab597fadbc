"""A moving object: ``target_velocity`` in a scenario file, ``Task.target_at``, and the
error to the object where it is."""

from pathlib import Path

import numpy as np
import pytest

from casadi_am import ConfigurationError, Simulator, Task, UnreachableError, run_scenario
from casadi_am.sim.scenario import load_scenario, parse_scenario

EXAMPLE = Path(__file__).parents[1] / "examples" / "moving-object.toml"


def test_the_target_moves_at_its_velocity():
    task = Task(np.array([1.0, 0.0, -2.0]), 5.0, np.ones(3), np.full(3, 0.02))
    assert not task.moving
    np.testing.assert_array_equal(task.target_at(3.0), task.target)
    moving = Task(task.target, 5.0, task.rho0, task.rho_inf, target_velocity=np.array([0.2, 0, 0]))
    assert moving.moving
    np.testing.assert_allclose(moving.target_at(2.5), [1.5, 0.0, -2.0])


@pytest.mark.parametrize("method", ["preset", "clik"])
def test_the_preset_method_and_clik_meet_a_moving_object(method):
    sc = load_scenario(EXAMPLE)
    assert sc.task().moving and sc.target_velocity[0] == 0.2
    res = run_scenario(sc, method, seed=0)
    assert not res.crashed and res.metrics.envelope_violation_steps == 0
    # The error is to the object where it is: at the end the effector is with it, 3 m on.
    t_end = res.series["t"][-1]
    p_O = sc.task().target_at(t_end)
    assert np.linalg.norm(res.series["p_E"][-1] - p_O) < np.linalg.norm(sc.rho_inf)
    np.testing.assert_allclose(res.series["e"][-1], res.series["p_E"][-1] - p_O, atol=1e-12)
    assert p_O[0] - sc.target[0] > 2.5


def test_a_moving_target_runs_on_the_python_path_when_compiled_is_asked():
    sc = load_scenario(EXAMPLE)
    a = run_scenario(sc, "preset", seed=1, compiled=True)
    b = run_scenario(sc, "preset", seed=1)
    np.testing.assert_array_equal(a.series["e"], b.series["e"])


def test_an_object_that_leaves_the_flight_volume_is_refused_before_the_run():
    sc = load_scenario(EXAMPLE)
    fast = Task(sc.target, sc.t_p, sc.rho0, sc.rho_inf, target_velocity=np.array([1.0, 0, 0]))
    with pytest.raises(UnreachableError, match="target at the end of the run"):
        Simulator().run(None, fast, sc.start, sc.duration)  # type: ignore[arg-type]


def test_a_bad_target_velocity_names_the_file():
    import tomllib

    data = tomllib.loads(EXAMPLE.read_text())
    data["target_velocity"] = [0.2, 0.0]
    with pytest.raises(ConfigurationError, match=r"mine\.toml: target_velocity must be 3 finite"):
        parse_scenario(data, "mine.toml")
