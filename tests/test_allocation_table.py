"""A scenario's ``[allocation]`` table (casadi_am/sim/allocation_table.py): its keys read and
checked, and what they set reaching the allocator and the run."""

from dataclasses import replace

import numpy as np
import pytest

from casadi_am.allocation.weights import AllocationWeights
from casadi_am.exceptions import ConfigurationError
from casadi_am.model._cache import value_key
from casadi_am.sim.allocation_table import AllocationTable, parse_allocation
from casadi_am.sim.runner import run_scenario

from .factories import static_point_with


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"rotation_compensation": "false"}, "rotation_compensation = 'false': expected true"),
        ({"tilt_gian": 0.5}, "unknown key 'tilt_gian'; known keys: rotation_compensation"),
        ({"effector_centric": 1}, "effector_centric = 1: expected true or false"),
        ({"base_band": True}, "base_band = True: expected a positive number"),
        ({"tilt_lead": 2.0}, "tilt_lead"),
        ({"arm_approach_time": -1.0}, "arm_approach_time"),
        ({"center_weight": -1e-3}, r"center_weight = -0.001: expected a number >= 0"),
        ({"center_gain": float("nan")}, r"center_gain = nan: expected a number >= 0 \[1/s\]"),
        ({"center_gain": True}, "center_gain = True: expected a number"),
    ],
)
def test_a_bad_table_is_named_with_what_it_accepts(table, match):
    with pytest.raises(ConfigurationError, match=match) as info:
        static_point_with(allocation=table)
    assert "mine.toml [allocation]" in str(info.value)


def test_the_table_sets_the_update_and_the_centring():
    sc = static_point_with(
        allocation={
            "effector_centric": False,
            "base_band": [0.1, 0.1, 0.05],
            "arm_approach_time": 0.5,
            "center_weight": 5e-3,
            "center_gain": 2,
        }
    )
    assert sc.centric.enabled is False and sc.centric.base_band == (0.1, 0.1, 0.05)
    assert sc.arm_approach_time == 0.5
    assert (sc.weights.center, sc.weights.center_gain) == (5e-3, 2.0)
    # the effort weights are not the table's: the library's
    np.testing.assert_array_equal(sc.weights.W, AllocationWeights().W)
    assert sc.with_allocation({"tilt_gain": 0.25}).centric.tilt_gain == 0.25
    assert sc.with_allocation({"center_gain": 1.0}).weights.center_gain == 1.0


def test_overriding_the_table_keeps_the_scenarios_own_effort_weights():
    sc = replace(static_point_with(), weights=AllocationWeights(base=[3e-3, 3e-3, 4e-3]))
    faster = sc.with_allocation({"center_gain": 2.0})
    np.testing.assert_array_equal(faster.weights.base, [3e-3, 3e-3, 4e-3])
    assert faster.weights.center_gain == 2.0 and faster.weights.center == sc.weights.center


def test_an_empty_table_keeps_the_library_defaults():
    assert value_key(parse_allocation({}, "x.toml")) == value_key(AllocationTable())


def test_a_key_the_table_does_not_name_keeps_what_it_started_from():
    sc = static_point_with(allocation={"tilt_gain": 0.5, "center_weight": 1e-2})
    now = AllocationTable(sc.rotation_compensation, sc.centric, sc.arm_approach_time, sc.weights)
    assert value_key(parse_allocation({}, "again.toml", now)) == value_key(now)
    moved = parse_allocation({"base_gain": 0.8}, "again.toml", now)
    assert moved.centric == replace(sc.centric, base_gain=0.8)
    assert value_key(moved.weights) == value_key(sc.weights)


def test_the_centring_reaches_the_run_on_both_paths():
    """A scenario's centring is the one its allocator solves with, in Python and in the
    compiled loop alike: the same run with the arm pulled back to its box's centre four
    times faster ends with the arm elsewhere."""
    sc = replace(static_point_with(), duration=3.0)
    faster = sc.with_allocation({"center_gain": 2.0})
    q = [run_scenario(s, "preset", seed=0).series["q"] for s in (sc, faster)]
    assert not np.allclose(q[0][-1], q[1][-1], atol=1e-6)
    compiled = run_scenario(faster, "preset", seed=0, compiled=True).series["q"]
    np.testing.assert_allclose(compiled, q[1], rtol=0, atol=1e-9)
