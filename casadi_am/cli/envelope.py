"""``casadi-am envelope``: design and certify an envelope and a preset trajectory."""

from __future__ import annotations

import argparse
import warnings
from typing import Any

import numpy as np
from rich.markup import escape
from rich.table import Table

from ..exceptions import ConfigurationError, LemmaWarning
from ..io import save_figure, write_json
from ..plots import plot_envelope
from ..sim.plants import plant_capacity
from ..sim.scenario import load_scenario
from ..tracking import Envelope, PresetTrajectory
from ..tracking.design import vehicle_verdict
from ..tracking.feasibility import Feasibility
from .common import (
    command,
    console,
    plant_option,
    report_console,
    vec3_option,
)


def _trajectory(args: argparse.Namespace) -> tuple[PresetTrajectory, Feasibility, float]:
    """The trajectory, the vehicle's verdict and the preset time: a scenario's (as the
    preset controller designs it at the start), or the one the options describe."""
    if args.scenario is not None:
        sc = load_scenario(args.scenario)
        traj, caught = sc.trajectory(args.t_p)
        verdict = sc.feasibility(args.t_p, plant=args.plant)
        t_p = sc.task(t_p=args.t_p).t_p
    else:
        missing = [f for f in ("e0", "rho0", "rho_inf", "t_p") if getattr(args, f) is None]
        if missing:
            raise ConfigurationError(
                "envelope needs --scenario NAME|FILE, or all of --e0, --rho0, --rho-inf and "
                f"--t-p (missing: {', '.join('--' + m.replace('_', '-') for m in missing)})"
            )
        t_p = args.t_p

        def build(tp: float, rho0: Any = args.rho0) -> PresetTrajectory:
            env = Envelope.design(rho0, args.rho_inf, tp, args.eps_ratio)
            return PresetTrajectory(env, args.e0, args.edot0 or np.zeros(3), c=args.c)

        def widen(factor: float) -> PresetTrajectory:
            return build(t_p, factor * np.asarray(args.rho0, dtype=float))

        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always", LemmaWarning)
            traj = build(t_p)
        caught = [w.message for w in seen if isinstance(w.message, LemmaWarning)]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", LemmaWarning)
            capacity = plant_capacity(args.plant)
            verdict = vehicle_verdict(build, t_p, capacity, widen=widen)
    for w in caught:
        console.print(f"[yellow]warning:[/] {w}")
    return traj, verdict, t_p


def run_envelope(args: argparse.Namespace) -> int:

    traj, verdict, t_p = _trajectory(args)
    env = traj.envelope
    cert = traj.certify()
    data = {
        "decay": env.decay,
        "eps_p": env.eps_p(t_p),
        "t_p": t_p,
        "rho0": env.rho0,
        "rho_inf": env.rho_inf,
        "e0": traj.e0,
        "edot0": traj.edot0,
        "b": traj.b,
        "c": np.asarray(traj.c, dtype=float),
        "c_min": traj.c_min,
        "eps": traj.eps,
        "satisfies_lemma": traj.satisfies_lemma,
        "certified": cert.certified,
        "worst_margin": cert.worst_margin,
        "worst_margin_time": cert.worst_margin_time,
        "worst_axis": "xyz"[cert.worst_axis],
        **verdict.as_dict(),
    }
    table = Table(title="performance envelope and preset trajectory")
    table.add_column("quantity")
    for ax in "xyz":
        table.add_column(ax, justify="right")
    for key in ("rho0", "rho_inf", "e0", "b", "c", "c_min"):
        table.add_row(key, *(f"{v:.4g}" for v in np.asarray(data[key], dtype=float)))
    shown = report_console(args)  # results on stdout, unless the JSON goes there
    shown.print(table)
    certified = "[green]certified[/]" if cert.certified else "[red]NOT certified[/]"
    shown.print(
        f"l_E = {env.decay:.4g} 1/s, eps_p = {data['eps_p']:.4g} m; {certified}: worst margin "
        f"{cert.worst_margin:.4g} m at t = {cert.worst_margin_time:.3g} s on axis "
        f"{data['worst_axis']}"
    )
    if verdict.feasible:
        shown.print(
            "[green]feasible for the vehicle[/]: smallest margin per axis "
            + ", ".join(f"{100 * m:.1f} cm" for m in verdict.margin)
        )
    else:
        shown.print(
            f"[red]NOT feasible for the vehicle[/]: {escape(verdict.reason)}; "
            f"{escape(verdict.advice)}"
        )
    if args.json:
        write_json(args.json, data)
    if args.plot:
        save_figure(plot_envelope(traj), args.plot)
    return 3 if not cert.certified else 0 if verdict.feasible else 4


@command(
    "envelope",
    "design an envelope and a preset trajectory, certify them and judge them against the "
    "vehicle's limits (exit code 3 when the certification fails, 4 when the vehicle cannot "
    "keep the envelope)",
    run_envelope,
)
def _build_envelope(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scenario",
        help="built-in name or TOML file: its task, from its start, as the preset controller "
        "designs it (instead of --e0, --rho0, --rho-inf; --t-p overrides its preset time)",
    )
    vec3_option(p, "--e0", "initial tracking error [m]")
    vec3_option(p, "--edot0", "initial error rate [m/s] (default 0)")
    vec3_option(p, "--rho0", "initial envelope half-width [m]")
    vec3_option(p, "--rho-inf", "steady-state envelope half-width [m]")
    p.add_argument("--t-p", type=float, help="preset time [s]")
    vec3_option(p, "--c", "preset-trajectory parameter c [1/s] (default: from Lemma 1)")
    p.add_argument("--eps-ratio", type=float, default=0.1, help="eps_p / ||rho_inf||")
    p.add_argument("--json", help="write the result as JSON to PATH, or - for stdout")
    p.add_argument("--plot", help="write the figure to PATH (.png, .pdf, .svg)")
    plant_option(p)
