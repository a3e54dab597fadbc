"""``casadi-am reproduce``: the paper's Section V in this simulator, as a Markdown report.

Example 1 with the three methods (21 runs each) under both tuning rules (the shipped gains,
the constrained rule's, and the unconstrained rule's recorded in the scenario file), the
preset method also at the preset time each rule chose for it, with effort columns and the
paper's orderings tested; the Pareto study of Example 1 (each method over its own knobs);
the preset-time sweep (t_p = 5, 10, 15, 20 s, 21 runs each), aerial grasping (21 runs) and
peg-in-hole (16 trials): our numbers beside the paper's in the same metrics, with the
figures; and, beyond the paper, the grasp-and-carry mission (every method, 21 runs, on each
plant: :mod:`casadi_am.studies.carry`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import numpy as np

from ..exceptions import ConfigurationError
from ..io import save_figure, staged_folder, to_json, write_text
from ..plots import plot_delta, plot_errors
from ..report import fmt
from ..sim.delta import DELTA_SOURCES
from ..sim.plants import DEFAULT_PLANT, PLANTS, require_plant
from ..sim.recording import SimulationResult
from ..sim.scenario import Scenario, load_scenario
from . import paper
from .carry import carry_section, grasp_and_carry, plot_carry
from .compare import compare, plot_comparison, plot_sweep, summarise, sweep_tp
from .comparison_report import example_1_section, ordering, pareto_section, past_tilt_limit
from .parallel import Execution, RunSpec, execution, in_background, kept_workers, run_many
from .pareto import pareto
from .pareto import write_results as write_pareto
from .plants import arm_step
from .tuning import TILT_LIMIT_DEG

SWEEP = (5.0, 10.0, 15.0, 20.0)

RUN_FIGURES = (
    ("delta", "static-point"),
    ("errors", "aerial-grasping"),
    ("errors", "peg-in-hole"),
)
"""The figures of one preset run in the report: ``(kind, scenario)`` (:func:`_run_figure`)."""


def _experiments(
    plant: str,
    runs: int,
    peg_trials: int,
    jobs: Execution | int | None,
    step: Callable[[str], Callable[[int, int], None] | None],
) -> dict[str, Any]:
    """Example 1 (every method), aerial grasping (the preset method's grasp legs of the
    grasp-and-carry mission, which runs every method) and peg-in-hole (preset) on ``plant``:
    summaries, the runs of seed 0 (``"first"``: Example 1's per method; ``"preset_runs"``:
    the preset method's per scenario, for its figures) and peg-in-hole's mean terminal error
    per axis."""
    static = load_scenario("static-point")
    cmp_summary, cmp_first = compare(
        static, runs, jobs=jobs, progress=step(f"Example 1 ({plant})"), plant=plant
    )
    # Example 2 is the grasp leg of the grasp-and-carry mission (the same runs, seed by
    # seed): its preset legs are the experiment's runs.
    carry, carry_first = grasp_and_carry(
        load_scenario("aerial-grasping"),
        runs,
        jobs=jobs,
        progress=step(f"aerial grasping, then carry ({plant})"),
        plant=plant,
    )
    peg_scenario = load_scenario("peg-in-hole")
    peg = run_many(
        [
            RunSpec(peg_scenario, "preset", s, plant=plant, keep_result=(s == 0))
            for s in range(peg_trials)
        ],
        jobs,
        step(f"peg-in-hole ({plant})"),
    )
    peg_axes = [r["terminal_error_axes_m"] for r in peg if r["terminal_error_axes_m"]]
    return {
        "example_1": cmp_summary,
        "first": cmp_first,
        "preset_runs": {
            "static-point": cmp_first["preset"],
            "aerial-grasping": carry_first["preset"].grasp,
            "peg-in-hole": peg[0]["result"],
        },
        "grasping": carry["methods"]["preset"]["grasp"],
        "peg_in_hole": summarise(peg),
        "peg_in_hole_rho0_y": float(peg_scenario.rho0[1]),
        "peg_in_hole_terminal_axes_m": [
            float(np.mean([a[i] for a in peg_axes])) if peg_axes else None for i in range(3)
        ],
        "carry": {k: v for k, v in carry.items() if k != "per_run"},
        "carry_first": carry_first,
    }


def reproduce(
    out: Path,
    runs: int = 21,
    peg_trials: int = 16,
    jobs: Execution | int | None = None,
    progress: Callable[[str, int, int], None] | None = None,
    plants: Sequence[str] = (DEFAULT_PLANT,),
    sweep: Sequence[float] = SWEEP,
    pareto_seeds: int = 3,
) -> dict[str, Any]:
    """Run every study, write ``report.md``, ``reproduce.json`` and figures into ``out``.

    Everything is written into a private folder beside ``out`` and moved into ``out`` when
    the report is complete (:func:`~casadi_am.io.staged_folder`): an interrupted or failed
    study leaves ``out`` as it was.

    Args:
        plants: the plants (:data:`~casadi_am.sim.plants.PLANTS`). Every section runs on the
            first; with more than one, the three experiments also run on the others and the
            report gains a cross-plant table.
        sweep: the preset times [s] of the preset-time sweep (:data:`SWEEP`: the paper's
            5 to 20 s; fewer for a quick look).
        pareto_seeds: seeds per point of the Pareto study on Example 1
            (:mod:`casadi_am.studies.pareto`, seeds ``0 .. pareto_seeds - 1``); 0 leaves it
            out.

    Raises:
        UnknownPlantError, PlantNotInstalledError: a bad plant name, before any run.
        ConfigurationError: no plant, a sweep without a positive preset time, or a negative
            ``pareto_seeds``.
    """
    plants = [require_plant(p) for p in dict.fromkeys(plants)]
    if not plants:
        raise ConfigurationError("reproduce needs at least one plant")
    if not sweep or not all(t > 0 for t in sweep):
        raise ConfigurationError(f"sweep {list(sweep)}: expected one or more preset times > 0 s")
    if pareto_seeds < 0:
        raise ConfigurationError(f"--pareto-seeds {pareto_seeds}: expected 0 or more")
    with staged_folder(out) as stage, kept_workers():
        return _reproduce(stage, runs, peg_trials, jobs, progress, plants, sweep, pareto_seeds)


def _reproduce(
    out: Path,
    runs: int,
    peg_trials: int,
    jobs: Execution | int | None,
    progress: Callable[[str, int, int], None] | None,
    plants: Sequence[str],
    sweep_times: Sequence[float],
    pareto_seeds: int,
) -> dict[str, Any]:
    """:func:`reproduce` into the staging folder ``out``."""
    t0 = time.perf_counter()

    def step(name: str) -> Callable[[int, int], None] | None:
        return None if progress is None else (lambda d, n: progress(name, d, n))

    main = plants[0]
    static = load_scenario("static-point")
    per_plant = {p: _experiments(p, runs, peg_trials, jobs, step) for p in plants}
    first = per_plant[main]
    preset_runs = first["preset_runs"]
    # Figures are drawn on the study's workers while its next runs go on (in_background).
    comparison = in_background(jobs, plot_comparison, first["example_1"], first["first"], out)
    run_figures = [
        in_background(jobs, _run_figure, preset_runs[name], out, kind, name)
        for kind, name in RUN_FIGURES
    ] + [
        in_background(jobs, plot_carry, res["carry"], res["carry_first"], out)
        for res in per_plant.values()
    ]
    front, pareto_files = None, None
    if pareto_seeds:
        front = pareto(
            static, seeds=range(pareto_seeds), jobs=jobs, progress=step(f"Pareto ({main})")
        )
        pareto_files = in_background(jobs, write_pareto, front, out)
    sweep = sweep_tp(
        static, sweep_times, runs, jobs=jobs, progress=step(f"t_p sweep ({main})"), plant=main
    )
    sweep_figure = in_background(jobs, plot_sweep, sweep, out, paper.TP_SWEEP)
    unconstrained, _ = compare(
        replace(static, methods=static.methods_under("unconstrained")),
        runs,
        methods=[m for m in static.methods_under("unconstrained") if m != "preset"],
        jobs=jobs,
        progress=step(f"Example 1, unconstrained rule ({main})"),
        plant=main,
    )
    tuned = _preset_tuned(static, runs, jobs, step, main)
    figures = [*comparison(), sweep_figure(), *(f() for f in run_figures)]
    if pareto_files is not None:
        pareto_files()
    result = {
        "plant": main,
        "dispersion": execution(jobs).dispersion,
        "gains": {static.tuning_rule or "constrained": static.methods, **static.tuned},
        "tuning_relaxed": list(static.tuning_relaxed),
        "example_1": first["example_1"],
        "example_1_unconstrained": unconstrained,
        "preset_tuned": tuned,
        "pareto": front,
        "tp_sweep": sweep,
        "grasping": first["grasping"],
        "peg_in_hole": first["peg_in_hole"],
        "peg_in_hole_rho0_y": first["peg_in_hole_rho0_y"],
        "peg_in_hole_terminal_axes_m": first["peg_in_hole_terminal_axes_m"],
        "plants": {p: _without_runs(r) for p, r in per_plant.items()},
        "arm_step": {p: arm_step(p) for p in plants} if len(plants) > 1 else {},
        "wall_time_s": time.perf_counter() - t0,
    }
    write_text(out / "reproduce.json", to_json(result) + "\n")
    write_text(out / "report.md", render(result, [p.name for p in figures]))
    return result


def _preset_tuned(
    scenario: Scenario,
    runs: int,
    jobs: Execution | int | None,
    step: Callable[[str], Callable[[int, int], None] | None],
    plant: str,
) -> dict[str, dict[str, Any]]:
    """Per tuning rule that chose a preset time for ``scenario`` (``[tuning]``): the preset
    method's runs at it (statistics) and the designer's verdict on it, for that plant."""
    out = {}
    for rule, t_p in scenario.tuned_t_p.items():
        group = run_many(
            [RunSpec(scenario, "preset", s, t_p=t_p, plant=plant) for s in range(runs)],
            jobs,
            step(f"Example 1, preset at t_p = {t_p:g} s ({plant})"),
        )
        verdict = scenario.feasibility(t_p, plant=plant).as_dict()
        out[rule] = {"t_p": t_p, "summary": summarise(group), "verdict": verdict}
    return out


def _without_runs(r: dict[str, Any]) -> dict[str, Any]:
    """:func:`_experiments`'s result without its runs (the JSON-ready part)."""
    return {k: v for k, v in r.items() if k not in ("first", "preset_runs", "carry_first")}


def _run_figure(run: SimulationResult, out: Path, kind: str, scenario: str) -> Path:
    """A figure of one preset run (seed 0, from the experiments) as
    ``<kind>_<scenario>.png``: ``delta`` (the decomposition of Delta) or ``errors`` (the error
    in its envelope, and ``|e|/rho``)."""
    make = {"delta": plot_delta, "errors": plot_errors}[kind]
    fig = make(run)
    path = save_figure(fig, out / f"{kind}_{scenario}.png")
    plt.close(fig)
    return path


def _delta_table(groups: dict[str, dict[str, Any]]) -> list[str]:
    """Markdown rows: per group (a method or an experiment), the median over runs of each
    source's mean ``||Delta||`` over ``0..t_p`` [m/s] and, where computed, its peak share of
    ``||z||`` [cm]."""

    cols = [*DELTA_SOURCES, "total"]
    lines = [
        "| run | " + " | ".join(cols) + " |",
        "|---|" + "---|" * len(cols),
    ]
    for name, summary in groups.items():
        d = summary.get("delta_sources")
        if not d:
            continue
        cells = []
        for c in cols:
            z = d[c].get("z_peak_m")
            share = "" if z is None else f" ({100 * z:.1f})"
            cells.append(f"{d[c]['mean_m_s']:.3f}{share}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _cross_plant(r: dict[str, Any]) -> list[str]:
    """The cross-plant section: each experiment and method on every plant, side by side."""
    plants = r.get("plants", {})
    if len(plants) < 2:
        return []
    lines = [
        "## The same experiments on each plant",
        "",
        "Medians over the same seeds on each plant. `Delta` columns: median over runs of the",
        "mean `||Delta||` over `0..t_p` [m/s], in total and from the base's lag (the source",
        "that depends most on the arm's mass model).",
        "",
        "| experiment | method | plant | mean error [cm] | convergence [s] | terminal [cm] |"
        " runs inside envelope | worst e/rho | Delta total | Delta base |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = []
    for p, res in plants.items():
        for m, s in res["example_1"]["methods"].items():
            rows.append(("static point", m, p, s))
        rows.append(("aerial grasping", "preset", p, res["grasping"]))
        rows.append(("peg-in-hole", "preset", p, res["peg_in_hole"]))
    rows.sort(key=lambda row: (row[0], row[1]))
    for exp, m, p, s in rows:
        d = s.get("delta_sources") or {}
        total = d.get("total", {}).get("mean_m_s")
        base = d.get("base", {}).get("mean_m_s")
        lines.append(
            f"| {exp} | {m} | {p} | {fmt(s['mean_error_m']['median'], 100)} | "
            f"{fmt(s['convergence_time_s']['median'])} | "
            f"{fmt(s['terminal_error_m']['median'], 100)} |"
            f" {s['runs_inside_envelope']}/{s['runs']} | {s['worst_envelope_ratio']:.2f} | "
            f"{'-' if total is None else f'{total:.3f}'} | "
            f"{'-' if base is None else f'{base:.3f}'} |"
        )
    lines += [
        "",
        "Where the plants differ, the mechanisms are known and measured (`docs/plants.md`):",
        "the CasADi plant lumps the arm's moving mass at the effector, which overstates the",
        "base's reaction to an arm motion; MuJoCo's servos are stiff position loops, not ideal,",
        "so the Delta joints sag under gravity and lag the servo model by the loop's",
        "compliance; and MuJoCo's loop closures are soft. Measured by the same open-loop step",
        "of one servo on each plant (`casadi_am/studies/plants.py`, `arm_step`):",
        "",
        "| plant | servo step [rad] | peak base deviation [mm] | largest loop gap [mm] |"
        " joint error at the end [mrad] |",
        "|---|---|---|---|---|",
    ]
    for p, a in r.get("arm_step", {}).items():
        gap = a["max_closure_error_m"]
        lines.append(
            f"| {p} | {a['angle_rad']:g} | {1e3 * a['peak_base_deviation_m']:.1f} | "
            f"{'-' if gap is None else f'{1e3 * gap:.3f}'} | {1e3 * a['joint_error_rad']:.2f} |"
        )
    lines.append("")
    return lines


def render(r: dict[str, Any], figures: list[str]) -> str:
    """The Markdown report: each example, Delta's decomposition, where we differ, and the
    cross-plant table where there is more than one plant."""
    lines = [
        "# The paper's Section V in the casadi-am simulator",
        "",
        f"Generated by `casadi-am reproduce` in {r['wall_time_s']:.0f} s, on the "
        f"`{r['plant']}` plant: {PLANTS[r['plant']].description}",
        _dispersion_line(r.get("dispersion", 0.0)),
        "Both plants share the PX4-style flight controller, the motor and servo lag and the",
        "paper's sensor noise; neither is Gazebo. The numbers are ours, measured, beside the",
        "paper's in the same metrics. Baseline gains come from the tuning protocol",
        "(`casadi_am/studies/tuning.py`), recorded in the scenario files with the rule that",
        "chose them.",
        "",
        *example_1_section(r),
        *pareto_section(r),
        *_sweep(r),
        *_grasping_and_peg(r),
        *carry_section({p: res["carry"] for p, res in r["plants"].items()}),
        *_delta_section(r),
        *_differences(r),
        *_cross_plant(r),
        "Figures: " + ", ".join(figures),
        "",
    ]
    return "\n".join(lines)


def _dispersion_line(scale: float) -> str:
    """The report's line on how its runs differ (``--dispersion``)."""
    if not scale:
        return (
            "Every run starts from the same hover on the nominal vehicle; only the sensor "
            "noise differs between seeds (`--dispersion 1` draws how flights differ)."
        )
    return (
        f"Each seed draws its flight (`--dispersion {scale:g}`: the initial hover, the true "
        "vehicle's mass, inertia, motor and servo constants, the sensors' biases, "
        f"{scale:g} times the default spreads of `casadi_am/sim/dispersion.py`)."
    )


def _sweep(r: dict[str, Any]) -> list[str]:
    """Example 1b: the preset-time sweep."""
    lines = [
        f"## Example 1b: preset-time sweep ({r['tp_sweep']['runs']} runs each)",
        "",
        "| t_p [s] | terminal error [cm] (sd) | paper [cm] | alpha's own terminal error [cm] |"
        " convergence [s] | runs inside envelope |",
        "|---|---|---|---|---|---|",
    ]
    for t, s in r["tp_sweep"]["t_p"].items():
        pv = paper.TP_SWEEP.get(float(t))
        designed = s.get("preset_trajectory") or {}
        own = designed.get("terminal_error_m", {}).get("median")
        lines.append(
            f"| {float(t):g} | {fmt(s['terminal_error_m']['median'], 100)} "
            f"({fmt(s['terminal_error_m']['std'], 100)}) | {fmt(pv, 100)} "
            f"| {fmt(own, 100)} | {fmt(s['convergence_time_s']['median'])} | "
            f"{s['runs_inside_envelope']}/{s['runs']} |"
        )
    return lines


def _grasping_and_peg(r: dict[str, Any]) -> list[str]:
    """Examples 2 and 3: aerial grasping and peg-in-hole beside the paper."""
    g, p = r["grasping"], r["peg_in_hole"]
    ax = r["peg_in_hole_terminal_axes_m"]
    rho0_y = r["peg_in_hole_rho0_y"]
    return [
        "",
        "![terminal error against t_p](sweep_tp.png)",
        "",
        f"## Example 2: aerial grasping ({g['runs']} runs)",
        "",
        "| metric | ours | paper |",
        "|---|---|---|",
        f"| terminal error [cm] (sd) | {fmt(g['terminal_error_m']['median'], 100)} "
        f"({fmt(g['terminal_error_m']['std'], 100)}) | 1.26 (0.81) |",
        f"| convergence / task time [s] | {fmt(g['convergence_time_s']['median'])} | 11.8 |",
        f"| runs inside the envelope | {g['runs_inside_envelope']}/{g['runs']} | all axes inside |",
        "",
        "![aerial grasping, preset, seed 0: error in its envelope](errors_aerial-grasping.png)",
        "",
        f"## Example 3: peg-in-hole ({p['runs']} trials; rho0_y widened to {rho0_y:g} m, see "
        "the file)",
        "",
        "| metric | ours | paper |",
        "|---|---|---|",
        f"| convergence time [s] | {fmt(p['convergence_time_s']['median'])} |"
        " 6.2-6.8 (mean 6.5), task duration |",
        f"| terminal error per axis [cm] | {', '.join(fmt(a, 100) for a in ax)} |"
        " 0.28, 0.46, 0.54 |",
        f"| terminal error [cm] (sd) | {fmt(p['terminal_error_m']['median'], 100)} "
        f"({fmt(p['terminal_error_m']['std'], 100)}) | 0.89 (0.64) |",
        f"| runs inside the envelope | {p['runs_inside_envelope']}/{p['runs']} | - |",
        "",
        "![peg-in-hole, preset, seed 0: error in its envelope](errors_peg-in-hole.png)",
        "",
    ]


def _delta_section(r: dict[str, Any]) -> list[str]:
    """Theorem 1's Delta by source, per method and experiment."""
    e1, g, p = r["example_1"]["methods"], r["grasping"], r["peg_in_hole"]
    return [
        "## Theorem 1's Delta, measured",
        "",
        "Theorem 1 assumes `||Delta|| <= delta_E = 0.01 m/s`, `Delta = pdot_E - pdot_E,d`. Each",
        "run splits the measured `Delta` exactly into six sources (`casadi_am/sim/delta.py`):",
        "the base not following its command, the base's rotation swinging the arm, servo",
        "lag, what the QP did not deliver, the arm's effector-centric correction (which should",
        "cancel much of the first two) and the arm box's clip. Median over runs of each",
        "source's mean `||Delta||` over `0..t_p` [m/s]; in brackets, for the preset method, its",
        "peak share of `||z|| = ||e - alpha||` [cm] (the source filtered through the law's",
        "error dynamics).",
        "",
        *_delta_table(
            {
                **{f"static point, {m}": s for m, s in e1.items()},
                "aerial grasping, preset": g,
                "peg-in-hole, preset": p,
            }
        ),
        "",
        f"![Delta by source, static point, preset, seed 0](delta_{'static-point'}.png)",
        "",
    ]


def _orderings(r: dict[str, Any]) -> list[str]:
    """The bullet on the paper's orderings, from the medians of Example 1's tables."""
    e1 = r["example_1"]["methods"]
    lines = [
        "- Orderings depend on how each method is tuned (the tables above test them). With the",
        "  shipped gains (the constrained rule) and the preset method at the task's `t_p`,",
        f"  {ordering(e1, 'mean_error_m')} And {ordering(e1, 'convergence_time_s')}",
    ]
    tuned = r.get("preset_tuned", {}).get("constrained")
    if tuned:
        group = {**e1, "preset": tuned["summary"]}
        says = "accepts" if tuned["verdict"]["feasible"] else "refuses"
        s = tuned["summary"]
        lines += [
            f"  At the preset time the same rule chose for it, {tuned['t_p']:g} s,",
            f"  {ordering(group, 'mean_error_m')} And {ordering(group, 'convergence_time_s')}",
            f"  The designer {says} that preset time; it kept the envelope in",
            f"  {s['runs_inside_envelope']} of {s['runs']} runs here.",
        ]
    free = r.get("example_1_unconstrained")
    if free:
        baselines = {m: s for m, s in free["methods"].items() if m != "preset"}
        past = list(past_tilt_limit(baselines))
        each = ", ".join(
            f"{m} {100 * s['mean_error_m']['median']:.2f} cm"
            f" (largest peak tilt {s['peak_tilt_max_deg']:.1f} deg,"
            f" inside the envelope in {s['runs_inside_envelope']} of {s['runs']} runs)"
            for m, s in baselines.items()
            if s.get("peak_tilt_max_deg") is not None
        )
        where = (
            f"past the flight controller's {TILT_LIMIT_DEG:g} deg in {', '.join(past)}"
            if past
            else f"within the flight controller's {TILT_LIMIT_DEG:g} deg"
        )
        lines += [
            "  Tuned on the mean error alone (the unconstrained rule), the baselines reach",
            f"  {each}: {where}. The preset method follows `alpha` to within millimetres, so",
            "  its figures are those of the schedule its design fixes (`l_E` from `t_p`, `c`",
            "  from Lemma 1).",
        ]
    return lines


def _differences(r: dict[str, Any]) -> list[str]:
    """Where our numbers differ from the paper's, and the mechanisms."""
    delta_mean = r["example_1"]["methods"]["preset"]["delta_sources"]["total"]["mean_m_s"]
    delta_e = load_scenario("static-point").gains.delta_E
    return [
        "## Where we differ, and why",
        "",
        *_orderings(r),
        "- Terminal error against `t_p`: the paper's metric averages `||e||` over the 5 s after",
        "  the first entry into `||rho_inf||`. With a larger `t_p`, `alpha` decays more slowly",
        "  through that window, and the error follows it, so the metric rises with `t_p` here",
        "  (the column 'alpha's own terminal error' gives the same numbers); in Gazebo a noise",
        "  floor presumably dominates the window instead.",
        "- Delta: even with the effector-centric allocation the measured mean `||Delta||` of a",
        f"  static-point preset run is {delta_mean:.3f} m/s over `0..t_p`, "
        f"{delta_mean / delta_e:.0f} times Theorem 1's",
        f"  `delta_E` = {delta_e} m/s; the envelope holds because the preset trajectory keeps a",
        "  margin, not because the theorem's assumption does.",
        "- Allocation: the paper's free-running integration of the QP's velocity is replaced by",
        "  the end-effector-centric update (base anchored to the measured base, arm absorbing",
        "  the base's error and tilt at position level, arm box approached softly); see",
        "  `docs/paper.md` for the measurement that made it necessary.",
        "- Noise: the paper's noise levels (0.01 cm GPS) are small against the plant's own",
        "  dynamics, so the spread over seeds is much smaller than in Gazebo.",
        "- The paper's rotation term is off in every run (through the base's acceleration",
        "  feed-forward it makes this loop oscillate; see `docs/paper.md`).",
        "",
    ]


__all__ = ["SWEEP", "render", "reproduce"]
