"""The tuning protocol: each method's own knobs chosen on a grid by one rule for all (the
paper gives no baseline gains).

Rules (``casadi-am tune --rule``), applied to every method the same way, on a set of
*tuning* seeds (1000 to 1009 by default, :data:`TUNING_SEEDS`) that the evaluation seeds (0
to 20) never use, with the same limits, allocator weights and plant for all:

- ``constrained`` (the default): the lowest median mean tracking error (time average of
  ``||e||``) among the grid points that, in *every* tuning seed, keep the base's peak tilt
  within the flight controller's tilt limit (:data:`TILT_LIMIT_DEG`, the vehicle's), keep the
  task's envelope at every step, and, once inside ``||rho_inf||``, stay there (the first
  entry is the convergence: no overshoot back out). A point outside these is one the vehicle
  or the task does not accept, however low its error. Where no point keeps all of them in
  every seed, the vehicle's limit and the single entry stay and only the envelope gives way:
  among the points within the tilt limit and settled in every seed, those inside the
  envelope in the most seeds, then the lowest error (the choice is marked ``relaxed``, with
  its count of seeds inside); no point within the tilt limit: none is chosen.
- ``unconstrained``: the lowest median mean error, nothing else looked at (the rule that chose
  the baselines' gains before; kept for the record: its points sit next to instability and
  fly past the tilt limit).

Ties (within 1 %) go to the faster median convergence. The knobs (:data:`GRIDS`): CLIK's
``K_p`` and ``K_d``, the MPC's ``q`` and ``N``, and the preset method's preset time ``t_p``
(its aggressiveness knob; ``Lambda`` and ``K`` are the paper's and ``c`` comes from Lemma 1),
reported both at the task's own ``t_p`` and tuned. ``casadi-am tune`` runs the protocol and
prints the ``[methods.*]`` tables to record in the scenario files.

The allocation's own parameters (the effector-centric update's tilt gain, tilt lead and base
band, and the arm box's approach time) are shared by every method that ends in the
allocator, so they are chosen first, by a rule that favours no method: the allocation's job
is to make ``pdot_E`` follow ``pdot_E,d``, so the grid point with the smallest measured
``||Delta||`` wins (the mean over the whole run of ``||pdot_E - pdot_E,d||``, median over
its seeds, :data:`ALLOCATION_SEEDS`, averaged over the three experiments and over the preset
and CLIK methods). The whole run, not ``0..t_p`` alone: after ``t_p`` the effector holds the
target in the envelope's narrowest part, and there a tilt gain of 1 drives a limit cycle with
an unmodelled payload at the effector (``docs/robustness.md``), which a mean over ``0..t_p``
does not see. Ties within 1 % go to the most runs of the preset method inside its envelope
over the disturbed flights, then to the promise at its edge (:data:`PROMISE_FLIGHTS`: the
heaviest payloads it is made for, flown by the tied points alone on the ten tuning seeds):
the most runs inside there, then the smallest worst ``|e| / rho``; then to the smaller mean
peak, and where points are alike in all of these (a band that never binds in those flights
changes none of them), to the lowest score. Points that move the effector alike can still
differ in the promise (at 0.4 kg an arm approach time of 2 s against 4 s, or a 2 cm vertical
band against 3 cm, measured), and the promise is the product; a mean peak that differs by
0.02 % decides nothing.
The grid is searched in two stages (:data:`ALLOCATION_STAGES`): the product of the four
knobs with one band for every axis, then the band per axis (horizontal and vertical) with
the other three held at the first stage's choice. The band is the update's hold on the
measured base, and what it decides shows when something pushes the base off its reference,
which the three experiments hardly do; the tilt gain closes a loop through the mass at the
effector, which they do not carry. So both stages also fly the first scenario (static point)
under the disturbances the estimators' protocol tunes on (:data:`ALLOCATION_DISTURBANCES`:
wind and an unmodelled payload), and score each point by the mean of two averages, over the
experiments and over the disturbed flights. ``casadi-am
tune --allocation`` runs it and prints the ``[allocation]`` keys; the baselines are then
tuned on the chosen allocation.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import replace
from typing import Any

from ..exceptions import ConfigurationError
from ..model.platform import FLIGHT_CONTROLLER_TILT_DEG
from ..sim.scenario import TUNING_RULES, Scenario, require_tuning_rule
from .parallel import Execution, RunSpec, run_many, statistics

TUNING_SEEDS = tuple(range(1000, 1010))
"""The baselines' tuning seeds, never the evaluation's 0-20. Ten: the constrained rule bounds
a *largest* value (the peak tilt over the seeds), and each seed flies its own drawn vehicle
and hover, so three draws under-estimate the evaluation's flights: on static point the MPC's
``q`` 0.03, ``N`` 10 peaked at 34.93 deg over 1000-1002 and passed 35 deg in 6 of the 21
evaluation runs (36.4 deg over 1000-1009)."""

ALLOCATION_SEEDS = (1000, 1001, 1002)
"""The allocation protocol's seeds: its criterion is a median of ``||Delta||``, which three
draws estimate (every point of its 27 x 4 grid flies the three experiments with two methods,
so ten would take an hour)."""

GRIDS: dict[str, dict[str, list[Any]]] = {
    "clik": {
        "Kp": [0.5, 0.6, 0.75, 0.9, 1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0],
        "Kd": [0.0, 0.1, 0.3],
    },
    "mpc": {
        "tracking_weight": [0.003, 0.01, 0.015, 0.02, 0.03, 0.05, 0.1],
        "horizon": [5, 7, 10, 12, 15, 20],
    },
    "preset": {"t_p": [3.0, 4.0, 5.0, 6.0, 8.0, 10.0]},
}
"""The grids of each method's knobs. CLIK: ``K_p`` [1/s] and ``K_d`` [-]. MPC: the tracking
weight ``q`` [1/s^2] (with the allocator's effort weights, N = 1 gives an effective gain
``q dt / (q dt^2 + w)``, so 0.003 to 0.1 spans about 0.3 to 10 1/s) and the horizon ``N``.
The preset method: ``t_p`` [s] (the task's own is added). Steps of about 1.2-1.5 where the
tilt limit is met: a factor-3 step of ``q`` or 2 of ``N`` can jump from a point within the
limit that loses the envelope to one past it that keeps it (static point: ``q`` 0.03 with
``N`` 5 / 10 peaks at 28.9 / 36.4 deg)."""

TIE = 0.01
"""Scores within this share of the lowest are a tie, which a second criterion decides (the
baselines': the faster median convergence; the allocation's: the most preset runs inside the
envelope over the disturbed flights, then the smaller mean peak)."""

RULES = TUNING_RULES
"""The tuning rules (module docstring); the first is the default."""

TILT_LIMIT_DEG = FLIGHT_CONTROLLER_TILT_DEG
"""The flight controller's tilt limit [deg], the constrained rule's bound on a run's peak
base tilt (``peak_tilt_deg``, :mod:`casadi_am.sim.effort`)."""


ALLOCATION_GRID: dict[str, list[Any]] = {
    "tilt_gain": [0.5, 0.75, 1.0],
    "tilt_lead": [0.0, 0.05, 0.1],
    "base_band": [0.02, 0.03, 0.05],
    "arm_approach_time": [0.3, 1.0, 2.0, 4.0],
}
"""The allocation grid's first stage: ``k_t`` [-], the tilt lead [s], the base band [m], one
value for every axis, and the arm box's approach time [s] (see
:mod:`casadi_am.allocation.update` and :class:`~casadi_am.allocation.Limits`)."""

ALLOCATION_BAND_GRID: dict[str, list[Any]] = {
    "base_band": [[h, h, v] for h in (0.02, 0.03, 0.05) for v in (0.02, 0.03, 0.05)],
}
"""The second stage: the base band per axis [m], horizontal (x and y alike: the vehicle is
symmetric and a wind's direction arbitrary) and vertical, on the first stage's values. The
flight controller holds the horizontal position through the tilt and the attitude loop and
the vertical one through the collective thrust: one band for all axes tied two loops to one
value. The full product with the first stage's other knobs would be 324 points (5832 runs),
each point a build of its own allocator, so the other three are held at the first stage's
choice."""

ALLOCATION_DISTURBANCES: tuple[dict[str, float], ...] = tuple(
    {"wind": w, "payload": m} for w in (0.0, 2.0, 4.0) for m in (0.0, 0.2, 0.4) if w or m
)
"""The disturbed flights of the band's stage: steady wind [m/s] along x by an unmodelled
payload [kg] at the effector, the cells the estimators' tuning protocol uses
(``docs/estimation.md``), the undisturbed one left to the experiments."""

ALLOCATION_STAGES: tuple[tuple[dict[str, list[Any]], tuple[dict[str, float], ...]], ...] = (
    (ALLOCATION_GRID, ALLOCATION_DISTURBANCES),
    (ALLOCATION_BAND_GRID, ALLOCATION_DISTURBANCES),
)
"""The allocation protocol's stages, searched in order, each holding the previous choice:
each a grid and the disturbed flights it also scores on (none: the experiments alone)."""

ALLOCATION_METHODS = ("preset", "clik")

PROMISE_FLIGHTS: tuple[dict[str, float], ...] = tuple(
    {"wind": w, "payload": m} for w in (0.0, 2.0, 4.0) for m in (0.4, 0.5)
)
"""The promise's edge, where a tie of the allocation's criterion is decided: the heaviest
unmodelled payloads the promise is made for (to 0.5 kg, at any wind to 4 m/s: issue 34's
goal, ``docs/robustness.md``), steady wind [m/s] by payload [kg], flown by the preset method
on the baselines' ten tuning seeds (:data:`TUNING_SEEDS`). Three seeds and the stages'
cells (to 0.4 kg) did not tell apart two tied points of which one kept 16 of the 20
evaluation runs at 0.5 kg and 4 m/s and the other 20: their worst ``|e| / rho`` there over
the seeds 1000-1009 was 0.927 and 0.863 (0.844 and 0.847 over 1000-1002)."""


def tune_allocation(
    scenarios: Sequence[Scenario],
    methods: Sequence[str] = ALLOCATION_METHODS,
    seeds: Sequence[int] = ALLOCATION_SEEDS,
    stages: Sequence[tuple[dict[str, list[Any]], Sequence[dict[str, float]]]] = ALLOCATION_STAGES,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    start: dict[str, Any] | None = None,
    promise: Sequence[dict[str, float]] = PROMISE_FLIGHTS,
    promise_seeds: Sequence[int] = TUNING_SEEDS,
) -> dict[str, Any]:
    """Run the allocation protocol (module docstring): each stage's grid, in order, with the
    keys chosen so far (``start`` before the first) held, and its disturbed flights of the
    first scenario; a stage's tie is flown on ``promise`` (:data:`PROMISE_FLIGHTS`, the
    first scenario, the preset method, ``promise_seeds``) and decided there. Returns every
    stage's scores (``grid``, each entry with its ``stage``, and a tied entry with its
    ``promise_inside`` and ``promise_worst_ratio``), each stage's choice (``stages``) and
    the chosen ``[allocation]`` keys."""
    chosen: dict[str, Any] = dict(start or {})
    scored: list[dict[str, Any]] = []
    picks: list[dict[str, Any]] = []
    ties: list[dict[str, Any]] = []
    for index, (grid, disturbed) in enumerate(stages):
        stage = _allocation_stage(
            scenarios, methods, seeds, grid, disturbed, chosen, jobs, progress
        )
        tie = _tied(stage, lambda e: e["mean_delta_m_s"])
        if len(tie) > 1 and promise:
            _fly_the_promise(scenarios[0], tie, promise, promise_seeds, jobs, progress)
        pick = min(
            tie,
            key=lambda e: (
                -e["disturbed_inside"],
                -e.get("promise_inside", 0),
                e.get("promise_worst_ratio", 0.0),
                e["peak_delta_m_s"],
                e["mean_delta_m_s"],
            ),
        )
        scored += [{**entry, "stage": index} for entry in stage]
        chosen = dict(pick["allocation"])
        picks.append(chosen)
        ties.append({"tied": len(tie), **{k: v for k, v in pick.items() if k != "allocation"}})
    return {
        "scenarios": [sc.name for sc in scenarios],
        "methods": list(methods),
        "seeds": list(seeds),
        "promise": [dict(d) for d in promise],
        "promise_seeds": list(promise_seeds),
        "grid": scored,
        "stages": picks,
        "decided": ties,
        "chosen": chosen,
    }


def _allocation_stage(
    scenarios: Sequence[Scenario],
    methods: Sequence[str],
    seeds: Sequence[int],
    grid: dict[str, list[Any]],
    disturbed: Sequence[dict[str, float]],
    held: dict[str, Any],
    jobs: Execution | int | None,
    progress: Callable[[int, int], None] | None,
) -> list[dict[str, Any]]:
    """One stage of :func:`tune_allocation`: every point of ``grid`` over ``held``, scored
    by its median mean and peak ``||Delta||`` over the whole run [m/s] (the summaries'
    ``mean_delta_norm`` and ``max_delta_norm``) averaged over the experiments' cells, and,
    with ``disturbed`` flights, the mean of that and the same average over them; with the
    preset method's runs inside its envelope over the disturbed flights
    (``disturbed_inside``)."""
    points = [
        {**held, **dict(zip(grid, v, strict=True))} for v in itertools.product(*grid.values())
    ]
    groups: list[list[tuple[Scenario, str, dict[str, float]]]] = [
        [(sc, m, {}) for sc in scenarios for m in methods]
    ]
    if disturbed:
        groups.append([(scenarios[0], m, dict(d)) for d in disturbed for m in methods])
    specs = [
        RunSpec(sc, m, seed, allocation=point, disturbances=d)
        for point in points
        for cells in groups
        for sc, m, d in cells
        for seed in seeds
    ]
    results = iter(run_many(specs, jobs, progress))
    scored: list[dict[str, Any]] = []
    for point in points:
        mean, peak, inside = 0.0, 0.0, 0
        for cells in groups:
            means, peaks = [], []
            for _sc, method, flight in cells:
                runs = [next(results) for _ in seeds]
                means.append(statistics([r["mean_delta_norm"] for r in runs])["median"] or 0.0)
                peaks.append(statistics([r["max_delta_norm"] for r in runs])["median"] or 0.0)
                if flight and method == "preset":  # a disturbed flight of the preset method
                    inside += sum(r["envelope_violation_steps"] == 0 for r in runs)
            mean += sum(means) / len(cells) / len(groups)
            peak += sum(peaks) / len(cells) / len(groups)
        scored.append(
            {
                "allocation": point,
                "mean_delta_m_s": mean,
                "peak_delta_m_s": peak,
                "disturbed_inside": inside,
            }
        )
    return scored


def _fly_the_promise(
    scenario: Scenario,
    entries: Sequence[dict[str, Any]],
    flights: Sequence[dict[str, float]],
    seeds: Sequence[int],
    jobs: Execution | int | None,
    progress: Callable[[int, int], None] | None,
) -> None:
    """Fly each entry's allocation on ``flights`` of ``scenario`` with the preset method over
    ``seeds``, and record in it ``promise_inside`` (the runs inside the envelope at every
    step) and ``promise_worst_ratio`` (the largest ``|e| / rho`` of any run, [-])."""
    specs = [
        RunSpec(scenario, "preset", seed, allocation=entry["allocation"], disturbances=dict(d))
        for entry in entries
        for d in flights
        for seed in seeds
    ]
    results = iter(run_many(specs, jobs, progress))
    for entry in entries:
        runs = [next(results) for _ in range(len(flights) * len(seeds))]
        entry["promise_inside"] = sum(r["envelope_violation_steps"] == 0 for r in runs)
        entry["promise_worst_ratio"] = max(float(r["worst_envelope_ratio"]) for r in runs)


def grid_score(runs: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """One grid point's figures over its tuning runs (their summaries): the medians of the
    mean error, convergence time and first entry, the largest peak tilt, the runs inside the
    envelope and the runs that stayed inside ``||rho_inf||`` once in (of ``runs``), and
    whether the point is ``admissible`` under the constrained rule (module docstring)."""
    tilt = max(float(r["peak_tilt_deg"]) for r in runs)
    inside = sum(r["envelope_violation_steps"] == 0 for r in runs)
    settled = sum(
        r["first_entry_s"] is not None and r["convergence_time_s"] == r["first_entry_s"]
        for r in runs
    )
    return {
        "mean_error_m": statistics([r["mean_error_m"] for r in runs])["median"],
        "convergence_time_s": statistics([r["convergence_time_s"] for r in runs])["median"],
        "first_entry_s": statistics([r["first_entry_s"] for r in runs])["median"],
        "peak_tilt_deg": tilt,
        "runs": len(runs),
        "runs_inside_envelope": inside,
        "runs_settled": settled,
        "admissible": tilt <= TILT_LIMIT_DEG and inside == len(runs) and settled == len(runs),
    }


def choose(entries: Sequence[dict[str, Any]], rule: str) -> dict[str, Any] | None:
    """The grid entry ``rule`` picks (module docstring), or ``None`` where the constrained
    rule admits none, even relaxed (:func:`relaxed_pool`)."""
    require_tuning_rule(rule)
    pool = [e for e in entries if rule == "unconstrained" or e["admissible"]]
    pool = pool or relaxed_pool(entries)
    if not pool:
        return None
    return _lowest_then(
        pool,
        lambda e: e["mean_error_m"],
        lambda e: (e["convergence_time_s"] is None, e["convergence_time_s"] or 0.0),
    )


def _lowest_then(
    entries: Sequence[dict[str, Any]],
    score: Callable[[dict[str, Any]], float],
    tie_break: Callable[[dict[str, Any]], Any],
) -> dict[str, Any]:
    """The entry with the lowest ``score``, where entries within :data:`TIE` of it are a tie
    that ``tie_break`` (lowest first) decides: both protocols' rule."""
    return min(_tied(entries, score), key=tie_break)


def _tied(
    entries: Sequence[dict[str, Any]], score: Callable[[dict[str, Any]], float]
) -> list[dict[str, Any]]:
    """The entries whose ``score`` is within :data:`TIE` of the lowest (a tie of one)."""
    best = min(score(e) for e in entries)
    return [e for e in entries if score(e) <= (1.0 + TIE) * best]


def relaxed_pool(entries: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The constrained rule's pool where no entry is admissible: the entries within the tilt
    limit and settled in every seed (``runs_settled == runs``) that are inside the envelope
    in the most seeds; empty if none keeps the tilt limit and settles."""
    kept = [
        e
        for e in entries
        if e["peak_tilt_deg"] <= TILT_LIMIT_DEG and e["runs_settled"] == e["runs"]
    ]
    most = max((e["runs_inside_envelope"] for e in kept), default=0)
    return [e for e in kept if e["runs_inside_envelope"] == most]


def _grid(scenario: Scenario, method: str, grids: dict[str, dict[str, list[Any]]]) -> list[Any]:
    grid = dict(grids[method])
    if method == "preset":  # the task's own preset time is always scored
        grid["t_p"] = sorted({*grid["t_p"], float(scenario.t_p)})
    return [dict(zip(grid, v, strict=True)) for v in itertools.product(*grid.values())]


def _spec(scenario: Scenario, method: str, seed: int, opts: dict[str, Any]) -> RunSpec:
    """One run of a grid point: the preset method's knobs are the task's (``t_p``, and a
    factor ``rho0_scale`` on ``rho0`` where the grid has one), the others' their options."""
    if method == "preset":
        if "rho0_scale" in opts:
            scenario = replace(scenario, rho0=float(opts["rho0_scale"]) * scenario.rho0)
        return RunSpec(scenario, method, seed, t_p=opts["t_p"])
    return RunSpec(scenario, method, seed, options=opts)


def grid_runs(
    scenario: Scenario,
    methods: Sequence[str],
    seeds: Sequence[int],
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    grids: dict[str, dict[str, list[Any]]] | None = None,
) -> list[tuple[str, dict[str, Any], list[dict[str, Any]]]]:
    """Every point of ``methods``' grids (:data:`GRIDS` by default) run on ``seeds``:
    ``(method, options, the runs' summaries)`` per point, in grid order (what :func:`tune`
    and :mod:`casadi_am.studies.pareto` share).

    Raises:
        ConfigurationError: a method without a grid.
    """
    grids = grids or GRIDS
    unknown = [m for m in methods if m not in grids]
    if unknown:
        raise ConfigurationError(
            f"no tuning grid for {', '.join(unknown)}; methods with one: {', '.join(grids)}"
        )
    plan = [(m, opts) for m in methods for opts in _grid(scenario, m, grids)]
    specs = [_spec(scenario, m, s, opts) for m, opts in plan for s in seeds]
    results = run_many(specs, jobs, progress)
    n = len(seeds)
    return [(m, opts, results[i * n : (i + 1) * n]) for i, (m, opts) in enumerate(plan)]


def tune(
    scenario: Scenario,
    methods: Sequence[str] = tuple(GRIDS),
    seeds: Sequence[int] = TUNING_SEEDS,
    jobs: Execution | int | None = None,
    progress: Callable[[int, int], None] | None = None,
    rule: str = RULES[0],
    grids: dict[str, dict[str, list[Any]]] | None = None,
) -> dict[str, Any]:
    """Run the protocol under ``rule``; returns per method the whole grid's scores
    (:func:`grid_score`), the chosen options (``None`` where the constrained rule admits
    no point), what every rule would choose from the same runs (``chosen_by``), and for the
    preset method also its score at the task's own ``t_p``.

    Raises:
        ConfigurationError: an unknown rule, or a method without a grid.
    """
    require_tuning_rule(rule)  # before any run
    points = grid_runs(scenario, methods, seeds, jobs, progress, grids)
    out: dict[str, Any] = {
        "scenario": scenario.name,
        "seeds": list(seeds),
        "rule": rule,
        "tilt_limit_deg": TILT_LIMIT_DEG,
        "methods": {},
    }
    for method, opts, runs in points:
        entry = out["methods"].setdefault(method, {"grid": []})
        entry["grid"].append({"options": opts, **grid_score(runs)})
    for method, entry in out["methods"].items():
        picks = {r: choose(entry["grid"], r) for r in RULES}
        entry["chosen_by"] = {r: None if e is None else e["options"] for r, e in picks.items()}
        entry["chosen"] = entry["chosen_by"][rule]
        pick = picks[rule]
        entry["relaxed"] = False
        if pick is not None and rule == "constrained" and not pick["admissible"]:
            entry["relaxed"] = True
            entry["relaxed_inside"] = f"{pick['runs_inside_envelope']}/{pick['runs']}"
        if method == "preset":
            given = [e for e in entry["grid"] if e["options"]["t_p"] == float(scenario.t_p)]
            entry["given"] = given[0]
    return out


def _decided(stage: int, pick: dict[str, Any]) -> str:
    """A comment line on how stage ``stage`` of the allocation protocol chose ``pick``."""
    line = (
        f"# stage {stage}: {pick['tied']} point(s) within {TIE:.0%} of the lowest whole-run "
        f"||Delta||; the choice {pick['mean_delta_m_s']:.5f} m/s, {pick['disturbed_inside']} "
        "disturbed preset runs inside"
    )
    if "promise_inside" in pick:
        line += (
            f", on the promise's edge {pick['promise_inside']} runs inside, worst |e|/rho "
            f"{pick['promise_worst_ratio']:.3f}"
        )
    return line


def toml_tables(result: dict[str, Any]) -> str:
    """The chosen options as TOML tables for a scenario file (``[methods.*]``, or
    ``[allocation]`` for :func:`tune_allocation`'s result)."""
    if "scenario" not in result:
        lines = [
            f"# chosen by `casadi-am tune --allocation` on {', '.join(result['scenarios'])}, "
            f"methods {', '.join(result['methods'])}, seeds {result['seeds']}",
            *(_decided(i, d) for i, d in enumerate(result.get("decided", []))),
            "[allocation]",
            *(f"{key} = {val!r}" for key, val in result["chosen"].items()),
        ]
        return "\n".join(lines) + "\n"
    lines = [
        f"# chosen by `casadi-am tune --scenario {result['scenario']}` on seeds {result['seeds']}"
    ]
    lines[0] += f", rule {result['rule']}"
    for method, entry in result["methods"].items():
        chosen = entry["chosen"]
        none_keeps = (
            f"no grid point keeps the base's tilt within {result['tilt_limit_deg']:.0f} deg, "
            "the envelope and a single entry into ||rho_inf|| in every tuning seed"
        )
        if entry.get("relaxed"):
            lines.append(
                f"# [methods.{method}]: {none_keeps}; relaxed: within the tilt limit, settled, "
                f"inside the envelope in {entry['relaxed_inside']} seeds"
            )
        if chosen is None:
            lines.append(f"# [methods.{method}]: {none_keeps}")
        elif method == "preset":  # its knob is the task's preset time: recorded in [tuning]
            lines.append(f"# preset method: t_p = {chosen['t_p']!r} (the task keeps its own)")
        else:
            lines.append(f"[methods.{method}]")
            lines += [f"{key} = {val!r}" for key, val in chosen.items()]
    preset = result["methods"].get("preset", {}).get("chosen_by", {})
    lines += ["", "[tuning]", f"rule = {result['rule']!r}"]
    if preset.get(result["rule"]):
        lines.append(f"t_p = {preset[result['rule']]['t_p']!r}")
    relaxed = [m for m, e in result["methods"].items() if e.get("relaxed")]
    if relaxed:
        lines.append(f"relaxed = {relaxed!r}")
    for other in (r for r in RULES if r != result["rule"]):
        lines.append(f"[tuning.{other}]")
        if preset.get(other):
            lines.append(f"t_p = {preset[other]['t_p']!r}")
        for method, entry in result["methods"].items():
            picked = entry.get("chosen_by", {}).get(other)
            if method != "preset" and picked is not None:
                lines.append(f"[tuning.{other}.{method}]")
                lines += [f"{key} = {val!r}" for key, val in picked.items()]
    return "\n".join(lines) + "\n"


__all__ = [
    "ALLOCATION_BAND_GRID",
    "ALLOCATION_DISTURBANCES",
    "ALLOCATION_GRID",
    "ALLOCATION_METHODS",
    "ALLOCATION_SEEDS",
    "ALLOCATION_STAGES",
    "GRIDS",
    "PROMISE_FLIGHTS",
    "RULES",
    "TIE",
    "TILT_LIMIT_DEG",
    "TUNING_SEEDS",
    "choose",
    "grid_runs",
    "grid_score",
    "toml_tables",
    "tune",
    "tune_allocation",
]
