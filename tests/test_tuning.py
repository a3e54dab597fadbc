"""The tuning protocol (casadi_am.studies.tuning): its two rules on scores of known runs, and
one small grid run end to end."""

from dataclasses import replace

import pytest

from casadi_am import ConfigurationError
from casadi_am.studies.tuning import (
    TILT_LIMIT_DEG,
    choose,
    grid_score,
    toml_tables,
    tune,
)


def _run(error, tilt=30.0, violations=0, first=2.0, converged=2.0):
    return {
        "mean_error_m": error,
        "peak_tilt_deg": tilt,
        "envelope_violation_steps": violations,
        "first_entry_s": first,
        "convergence_time_s": converged,
    }


def test_a_point_is_admissible_only_when_every_seed_keeps_every_constraint():
    assert grid_score([_run(0.1), _run(0.1)])["admissible"]
    assert grid_score([_run(0.1), _run(0.1, tilt=TILT_LIMIT_DEG)])["admissible"]  # at the limit
    assert not grid_score([_run(0.1), _run(0.1, tilt=TILT_LIMIT_DEG + 0.1)])["admissible"]
    assert not grid_score([_run(0.1), _run(0.1, violations=1)])["admissible"]
    assert not grid_score([_run(0.1, first=1.5, converged=2.2)])["admissible"]  # re-exit
    assert not grid_score([_run(0.1, first=None, converged=None)])["admissible"]
    s = grid_score([_run(0.1, tilt=31.0), _run(0.3, tilt=36.0), _run(0.2)])
    assert s["mean_error_m"] == 0.2 and s["peak_tilt_deg"] == 36.0  # median, worst


def test_the_rules_choose_differently_and_say_when_nothing_qualifies():
    fast = {"options": {"Kp": 3.0}, **grid_score([_run(0.08, tilt=38.5)])}
    safe = {"options": {"Kp": 1.5}, **grid_score([_run(0.11)])}
    slow = {"options": {"Kp": 0.5}, **grid_score([_run(0.20)])}
    entries = [fast, safe, slow]
    assert choose(entries, "unconstrained") is fast
    assert choose(entries, "constrained") is safe
    assert choose([fast], "constrained") is None
    # nothing admissible: the envelope gives way (the most seeds inside), the tilt limit not
    half = {"options": {"Kp": 1.0}, **grid_score([_run(0.12), _run(0.12, violations=3)])}
    none = {"options": {"Kp": 0.8}, **grid_score([_run(0.10, violations=2)] * 2)}
    tilted = {"options": {"Kp": 2.0}, **grid_score([_run(0.09, tilt=36.0)] * 2)}
    assert choose([none, half, tilted], "constrained") is half
    assert choose([none, tilted], "constrained") is none
    tie = {"options": {"Kp": 1.4}, **grid_score([_run(0.1105, first=1.0, converged=1.0)])}
    assert choose([safe, tie], "constrained") is tie  # within 1 %: the faster convergence
    with pytest.raises(ConfigurationError, match="'fastest': expected one of constrained"):
        choose(entries, "fastest")


def test_a_small_grid_end_to_end():
    """CLIK at two gains and the preset method at one preset time besides the task's own, on
    a short static-point, one tuning seed: the figures per point, the choice, the preset
    method at its given ``t_p``, and the TOML lines."""
    from casadi_am.sim import load_scenario

    sc = replace(load_scenario("static-point"), duration=6.0)
    grids = {"clik": {"Kp": [1.0, 3.0], "Kd": [0.0]}, "preset": {"t_p": [6.0]}}
    result = tune(sc, ("clik", "preset"), seeds=(1000,), jobs=1, grids=grids)
    assert result["rule"] == "constrained" and result["tilt_limit_deg"] == TILT_LIMIT_DEG
    clik, preset = result["methods"]["clik"], result["methods"]["preset"]
    assert [e["options"] for e in clik["grid"]] == [{"Kp": 1.0, "Kd": 0.0}, {"Kp": 3.0, "Kd": 0.0}]
    assert [e["options"]["t_p"] for e in preset["grid"]] == [5.0, 6.0]  # the task's own added
    assert preset["given"]["options"] == {"t_p": 5.0}
    for e in clik["grid"] + preset["grid"]:
        assert e["peak_tilt_deg"] > 0 and e["runs_inside_envelope"] in (0, 1)
    chosen = choose(clik["grid"], "constrained")
    assert clik["chosen"] == (None if chosen is None else chosen["options"])
    text = toml_tables(result)
    assert "rule constrained" in text.splitlines()[0]
    assert ("[methods.clik]" in text) == (clik["chosen"] is not None)
    picked = [e for e in clik["grid"] if e["options"] == clik["chosen"]]
    assert clik["relaxed"] == bool(picked and not picked[0]["admissible"])
    assert ("relaxed: within the tilt limit" in text) == clik["relaxed"]
    assert ("relaxed = ['clik']" in text) == clik["relaxed"]  # recorded in [tuning]
    # Both rules' picks from the same runs; the other rule's recorded in [tuning]
    assert set(clik["chosen_by"]) == {"constrained", "unconstrained"}
    free = clik["chosen_by"]["unconstrained"]
    assert free == choose(clik["grid"], "unconstrained")["options"]
    assert "[tuning]\nrule = 'constrained'\nt_p = " in text and "[tuning.unconstrained]" in text
    assert ("[tuning.unconstrained.clik]" in text) == (free is not None)
    assert "[tuning.unconstrained.preset]" not in text  # its knob is the task's t_p
    with pytest.raises(ConfigurationError, match="no tuning grid for lqr"):
        tune(sc, ("lqr",), grids=grids)


def test_the_allocation_stages_hold_each_choice_and_break_ties_by_the_peak(monkeypatch):
    """Two stages on known scores: the second holds the first's choice; within 1 % of the
    smallest mean ``||Delta||`` the smaller peak wins."""
    from types import SimpleNamespace

    from casadi_am.studies import tuning

    # (mean, peak) [m/s] of a point, by its tilt gain and its band's vertical value
    gain = {0.5: (0.11, 0.0), 1.0: (0.0, 0.0)}
    band = {0.02: (0.100, 3.0), 0.03: (0.0995, 4.0), 0.05: (0.110, 3.0)}
    seen = []

    def fake_run_many(specs, jobs=None, progress=None):
        seen.extend(dict(s.allocation) for s in specs)
        out = []
        for s in specs:
            (m1, p1), (m2, p2) = gain[s.allocation["tilt_gain"]], band[s.allocation["base_band"][2]]
            out.append({"mean_delta_norm": m1 + m2, "max_delta_norm": p1 + p2})
        return out

    monkeypatch.setattr(tuning, "run_many", fake_run_many)
    stages = (({"tilt_gain": [0.5, 1.0]}, ()), ({"base_band": [[0.02, 0.02, v] for v in band]}, ()))
    result = tuning.tune_allocation(
        [SimpleNamespace(name="sc")],
        methods=("preset",),
        seeds=(1,),
        stages=stages,
        start={"base_band": [0.05, 0.05, 0.05]},
        promise=(),
    )
    assert result["stages"][0] == {"base_band": [0.05, 0.05, 0.05], "tilt_gain": 1.0}
    assert len(seen) == 5 and all(p["tilt_gain"] == 1.0 for p in seen[2:])  # held
    # 0.03 has the smallest mean; 0.02 is within 1 % of it with the smaller peak
    assert result["chosen"] == {"base_band": [0.02, 0.02, 0.02], "tilt_gain": 1.0}
    assert [e["stage"] for e in result["grid"]] == [0, 0, 1, 1, 1]
    assert "base_band = [0.02, 0.02, 0.02]" in toml_tables(result)


def test_a_disturbed_stage_weighs_the_experiments_and_the_disturbed_flights_alike(monkeypatch):
    """The band's stage flies the first scenario under its disturbances too; a point's score
    is the mean of the experiments' average and the disturbed flights' average."""
    from types import SimpleNamespace

    from casadi_am.studies import tuning

    assert {"wind": 0.0, "payload": 0.0} not in tuning.ALLOCATION_DISTURBANCES
    assert all(d == tuning.ALLOCATION_DISTURBANCES for _, d in tuning.ALLOCATION_STAGES)
    flown = []

    def fake_run_many(specs, jobs=None, progress=None):
        flown.extend((s.scenario.name, dict(s.disturbances)) for s in specs)
        return [
            {
                "mean_delta_norm": 1.0 + s.disturbances.get("wind", 0.0),
                "max_delta_norm": 2.0,
                "envelope_violation_steps": int(s.disturbances.get("wind", 0.0) > 3.0),
            }
            for s in specs
        ]

    monkeypatch.setattr(tuning, "run_many", fake_run_many)
    scenarios = [SimpleNamespace(name="first"), SimpleNamespace(name="second")]
    disturbed = ({"wind": 2.0}, {"wind": 4.0})
    result = tuning.tune_allocation(
        scenarios, methods=("preset",), seeds=(1, 2), stages=(({"tilt_gain": [1.0]}, disturbed),)
    )
    assert flown[:4] == [("first", {}), ("first", {}), ("second", {}), ("second", {})]
    assert flown[4:] == [("first", {"wind": 2.0})] * 2 + [("first", {"wind": 4.0})] * 2
    # experiments: 1.0 on both; disturbed: 3.0 and 5.0, so (1.0 + 4.0) / 2
    assert result["grid"][0]["mean_delta_m_s"] == pytest.approx(2.5)
    assert result["grid"][0]["peak_delta_m_s"] == pytest.approx(2.0)
    # the preset runs inside over the disturbed flights: 2 seeds at 2 m/s, none at 4 m/s
    assert result["grid"][0]["disturbed_inside"] == 2


def test_an_allocation_tie_goes_to_the_most_disturbed_runs_inside(monkeypatch):
    """Within 1 % of the smallest whole-run ``||Delta||`` the point whose preset runs keep
    their envelope most often over the disturbed flights wins, whatever its peak; the
    experiments' own runs do not count, nor CLIK's."""
    from types import SimpleNamespace

    from casadi_am.studies import tuning

    # (mean, peak, breaks in the disturbed flights) by the arm approach time
    table = {2.0: (0.1000, 2.0, True), 4.0: (0.1005, 3.0, False), 8.0: (0.2, 1.0, False)}

    def fake_run_many(specs, jobs=None, progress=None):
        out = []
        for s in specs:
            mean, peak, breaks = table[s.allocation["arm_approach_time"]]
            broken = breaks and bool(s.disturbances) and s.method == "preset"
            out.append(
                {
                    "mean_delta_norm": mean,
                    "max_delta_norm": peak,
                    "envelope_violation_steps": 3 * broken,
                }
            )
        return out

    monkeypatch.setattr(tuning, "run_many", fake_run_many)
    result = tuning.tune_allocation(
        [SimpleNamespace(name="sc")],
        methods=("preset", "clik"),
        seeds=(1, 2),
        stages=(({"arm_approach_time": list(table)}, ({"payload": 0.4},)),),
        promise=(),
    )
    assert result["chosen"] == {"arm_approach_time": 4.0}
    assert [e["disturbed_inside"] for e in result["grid"]] == [0, 2, 2]


def test_an_allocation_tie_is_decided_on_the_promises_edge(monkeypatch):
    """A tie that the disturbed flights leave (every point keeps its runs) goes to the point
    that keeps the most runs inside on the promise's edge, then to its smallest worst
    ``|e| / rho`` there, over the promise's seeds, not to the smaller peak; points alike in
    all of it go to the lowest score. Only the tied points fly it, with the preset method,
    and the printed tables say how it was decided."""
    from types import SimpleNamespace

    from casadi_am.studies import tuning

    assert {"wind": 4.0, "payload": 0.5} in tuning.PROMISE_FLIGHTS
    # (mean, peak, worst ratio on the edge, breaks on the edge) by the approach time
    table = {
        2.0: (0.1000, 2.0, 0.93, False),
        4.0: (0.1005, 3.0, 0.86, False),
        5.0: (0.1003, 3.0, 0.86, False),  # 4.0's figures but for a lower score
        6.0: (0.1004, 1.0, 0.80, True),
        8.0: (0.2, 1.0, 0.5, False),
    }
    flown = []

    def fake_run_many(specs, jobs=None, progress=None):
        out = []
        for s in specs:
            mean, peak, worst, breaks = table[s.allocation["arm_approach_time"]]
            edge = s.disturbances.get("payload", 0.0) >= 0.5
            flown.append((s.allocation["arm_approach_time"], s.method, s.seed, edge))
            out.append(
                {
                    "mean_delta_norm": mean,
                    "max_delta_norm": peak,
                    "envelope_violation_steps": int(edge and breaks and s.seed == 7),
                    "worst_envelope_ratio": worst if edge else 0.5,
                }
            )
        return out

    monkeypatch.setattr(tuning, "run_many", fake_run_many)
    result = tuning.tune_allocation(
        [SimpleNamespace(name="sc")],
        methods=("preset", "clik"),
        seeds=(1,),
        stages=(({"arm_approach_time": list(table)}, ({"payload": 0.4},)),),
        promise=({"payload": 0.5},),
        promise_seeds=(7, 8),
    )
    assert result["chosen"] == {"arm_approach_time": 5.0}
    edge = [f for f in flown if f[3]]
    assert sorted({f[0] for f in edge}) == [2.0, 4.0, 5.0, 6.0]
    assert {f[1] for f in edge} == {"preset"}
    assert {f[2] for f in edge} == {7, 8}
    grid = {e["allocation"]["arm_approach_time"]: e for e in result["grid"]}
    assert grid[6.0]["promise_inside"] == 1 and grid[4.0]["promise_worst_ratio"] == 0.86
    assert "promise_inside" not in grid[8.0]
    assert "on the promise's edge 2 runs inside, worst |e|/rho 0.860" in toml_tables(result)
