"""The comparison's part of ``reproduce``'s report: Example 1 under both tuning rules, the
paper's orderings tested with the numbers that decide them, and the Pareto fronts.

Every sentence here is computed from the result it renders: an ordering "holds" when the
medians order the methods as the paper's do, and the report prints the medians.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..report import fmt
from . import paper
from .tuning import TILT_LIMIT_DEG, TUNING_SEEDS

ORDERED = {
    "mean_error_m": ("mean error", "cm", 100.0),
    "convergence_time_s": ("convergence", "s", 1.0),
}
"""The metrics whose ordering the paper reports, with their names, units and scales."""


def _median(s: dict[str, Any], key: str) -> float | None:
    value = s.get(key) or {}
    return value.get("median") if isinstance(value, dict) else None


def _gains(options: dict[str, Any] | None) -> str:
    if not options:
        return "-"
    names = {"tracking_weight": "q", "horizon": "N"}
    return ", ".join(f"{names.get(k, k)} = {v:g}" for k, v in options.items())


def paper_order(metric: str) -> list[str]:
    """The methods in the paper's order by ``metric`` (lower first)."""
    return sorted(paper.STATIC_POINT, key=lambda m: paper.STATIC_POINT[m][metric])


def past_tilt_limit(methods: dict[str, dict[str, Any]]) -> dict[str, float]:
    """The methods whose largest peak tilt over their runs passed the flight controller's
    limit (:data:`~casadi_am.studies.tuning.TILT_LIMIT_DEG`), with that peak [deg]."""
    peaks = {m: s.get("peak_tilt_max_deg") for m, s in methods.items()}
    return {m: v for m, v in peaks.items() if v is not None and v > TILT_LIMIT_DEG}


def ordering(methods: dict[str, dict[str, Any]], metric: str) -> str:
    """One sentence: the methods ordered by their median ``metric``, with the medians, and
    whether that is the paper's order."""
    name, unit, scale = ORDERED[metric]
    defined = {m: _median(s, metric) for m, s in methods.items()}
    order = sorted(defined, key=lambda m: (defined[m] is None, defined[m] or 0.0))
    ours = " < ".join(f"{m} {fmt(defined[m], scale)}" for m in order)
    theirs = paper_order(metric)
    verdict = "holds" if order == theirs else "does not hold"
    return f"by {name} [{unit}]: {ours}; the paper's order ({' < '.join(theirs)}) {verdict}."


def _header() -> list[str]:
    return [
        "| method | gains | mean error [cm] (sd) | paper [cm] (sd) | convergence [s] (first entry) "
        "| paper [s] | terminal error [cm] | peak tilt [deg] median (max) "
        "| peak base acceleration [m/s^2] | runs inside envelope | runs within the tilt limit |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]


def _row(method: str, s: dict[str, Any], options: dict[str, Any] | None) -> str:
    p = paper.STATIC_POINT.get(method, {})
    paper_mean, paper_sd = p.get("mean_error_m"), p.get("mean_error_sd_m")
    return (
        f"| {method} | {_gains(options)} | {fmt(_median(s, 'mean_error_m'), 100)} "
        f"({fmt((s['mean_error_m'] or {}).get('std'), 100)}) | {fmt(paper_mean, 100)} "
        f"({fmt(paper_sd, 100)}) | "
        f"{fmt(_median(s, 'convergence_time_s'))} ({fmt(_median(s, 'first_entry_s'))}) | "
        f"{p.get('convergence_time_s', '-')} | {fmt(_median(s, 'terminal_error_m'), 100)} | "
        f"{fmt(_median(s, 'peak_tilt_deg'), digits=1)} "
        f"({fmt(s.get('peak_tilt_max_deg'), digits=1)}) | "
        f"{fmt(_median(s, 'peak_base_acceleration_m_s2'))} | "
        f"{s['runs_inside_envelope']}/{s['runs']} | {s.get('runs_within_tilt_limit', '-')}/"
        f"{s['runs']} |"
    )


def _rule_table(
    title: str,
    methods: dict[str, dict[str, Any]],
    gains: dict[str, dict[str, Any]],
    tuned: dict[str, Any] | None,
) -> list[str]:
    """One rule's table: the preset method at the task's ``t_p`` and at the rule's own
    (``tuned``: its ``t_p``, statistics and the designer's verdict), the baselines at the
    rule's gains; the paper's orderings tested both ways; who flew past the tilt limit."""
    lines = [title, "", *_header()]
    lines += [_row(m, s, gains.get(m)) for m, s in methods.items()]
    variants = {"at the task's t_p": methods}
    if tuned:
        verdict = tuned["verdict"]
        says = "accepts" if verdict["feasible"] else "refuses"
        row = _row("preset", tuned["summary"], {"t_p": tuned["t_p"]})
        lines.append(row.replace("| preset |", "| preset (tuned t_p) |", 1))
        variants[f"at its tuned t_p = {tuned['t_p']:g} s (the designer {says} it)"] = {
            **methods,
            "preset": tuned["summary"],
        }
    lines.append("")
    for label, group in variants.items():
        lines.append(
            f"With the preset method {label}: orderings {ordering(group, 'mean_error_m')} "
            f"And {ordering(group, 'convergence_time_s')}"
        )
    summaries = dict(methods)
    if tuned:
        summaries["preset (tuned t_p)"] = tuned["summary"]
    beyond = [f"{m} ({v:.1f} deg)" for m, v in past_tilt_limit(summaries).items()]
    lines += [
        "",
        f"Past the flight controller's tilt limit ({TILT_LIMIT_DEG:.0f} deg) in some run: "
        + (", ".join(beyond) if beyond else "no method")
        + ".",
        "",
    ]
    return lines


def example_1_section(r: dict[str, Any]) -> list[str]:
    """Example 1 under the constrained rule (the shipped gains), then under the
    unconstrained rule; in each, the preset method at the task's ``t_p`` and at the rule's."""
    e1 = r["example_1"]
    gains = r.get("gains", {})
    tuned = r.get("preset_tuned", {})
    lines = [
        f"## Example 1: static point ({e1['runs']} runs per method)",
        "",
        "Each method's knobs come from the tuning protocol (`casadi-am tune`, tuning seeds",
        f"{TUNING_SEEDS[0]}-{TUNING_SEEDS[-1]}, never the evaluation seeds 0-20), one rule for "
        "all. Under the",
        "**constrained** rule, the shipped one, a point is admissible only if in every tuning",
        "seed the base's peak tilt stays within the flight controller's limit, the envelope is",
        "kept and the error, once inside `||rho_inf||`, stays there; the **unconstrained** rule",
        "looks at the mean error alone. The preset method's knob is its preset time: it runs at",
        "the task's own (the promise asked of it) and at the one the rule chose.",
        "",
        *_rule_table(
            "### Constrained rule (shipped gains)",
            e1["methods"],
            gains.get("constrained", {}),
            tuned.get("constrained"),
        ),
    ]
    relaxed = r.get("tuning_relaxed") or []
    if relaxed:
        lines += [
            f"No grid point of {', '.join(relaxed)} kept the tilt limit, the envelope and a",
            "single entry into `||rho_inf||` in every tuning seed: the shipped points are the",
            "constrained rule's relaxation (the tilt limit and the single entry kept, the most",
            "tuning seeds inside the envelope, then the lowest error), recorded as `relaxed` in",
            "the scenario file.",
            "",
        ]
    free = r.get("example_1_unconstrained")
    if free:
        lines += _rule_table(
            "### Unconstrained rule (the mean error alone)",
            {"preset": e1["methods"]["preset"], **free["methods"]},
            gains.get("unconstrained", {}),
            tuned.get("unconstrained"),
        )
    alpha = e1["methods"]["preset"].get("preset_trajectory")
    if alpha:
        lines += [
            "The preset trajectory `alpha` itself (task's `t_p`) has a mean error of "
            f"{fmt(_median(alpha, 'mean_error_m'), 100)} cm and converges at "
            f"{fmt(_median(alpha, 'convergence_time_s'))} s: the preset method's figures are "
            "those of the schedule its design fixes.",
            "",
        ]
    figures = "![error over time](compare_error.png) ![statistics](compare_statistics.png)"
    return [*lines, figures, ""]


def _best_within(
    points: Sequence[dict[str, Any]], method: str, metric: str
) -> dict[str, Any] | None:
    pool = [
        p
        for p in points
        if p["method"] == method
        and p[metric] is not None
        and p["peak_tilt_deg"] is not None
        and p["peak_tilt_deg"] <= TILT_LIMIT_DEG
        and p["kept_envelope"]
    ]
    return min(pool, key=lambda p: p[metric]) if pool else None


def pareto_section(r: dict[str, Any]) -> list[str]:
    """The Pareto fronts (figure) and, per method, the best point within the tilt limit that
    kept the envelope."""
    front = r.get("pareto")
    if not front:
        return []
    lines = [
        f"## Error against effort: each method over its own knobs ({len(front['seeds'])} "
        "seeds per point)",
        "",
        "Every point of each method's grid (CLIK `Kp` x `Kd`, the MPC `q` x `N`, the preset",
        "method `t_p` x a factor on `rho0`), the medians over its seeds; filled points kept the",
        "envelope in every seed; the dotted line is the tilt limit (`casadi-am pareto`).",
        "",
        "| method | lowest mean error within the tilt limit, envelope kept [cm] | at | "
        "its convergence [s] | its peak tilt [deg] |",
        "|---|---|---|---|---|",
    ]
    for method in front["fronts"]:
        best = _best_within(front["points"], method, "mean_error_m")
        if best is None:
            lines.append(f"| {method} | none | - | - | - |")
            continue
        lines.append(
            f"| {method} | {fmt(best['mean_error_m'], 100)} | {_gains(best['options'])} | "
            f"{fmt(best['convergence_time_s'])} | {fmt(best['peak_tilt_deg'], digits=1)} |"
        )
    return [*lines, "", "![Pareto fronts, static point](pareto.png)", ""]


__all__ = ["example_1_section", "ordering", "paper_order", "pareto_section"]
