"""``casadi-am envelope``: design and certify an envelope and a preset trajectory."""

from __future__ import annotations

import argparse
import warnings

import numpy as np
from rich.table import Table

from ..exceptions import LemmaWarning
from ..io import save_figure, write_json
from ..plots import plot_envelope
from ..tracking import Envelope, PresetTrajectory
from .common import (
    command,
    console,
    report_console,
    vec3_option,
)


def run_envelope(args: argparse.Namespace) -> int:

    env = Envelope.design(args.rho0, args.rho_inf, args.t_p, args.eps_ratio)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", LemmaWarning)
        traj = PresetTrajectory(env, args.e0, args.edot0 or np.zeros(3), c=args.c)
    for w in caught:
        console.print(f"[yellow]warning:[/] {w.message}")
    cert = traj.certify()
    data = {
        "decay": env.decay,
        "eps_p": env.eps_p(args.t_p),
        "t_p": args.t_p,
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
    }
    table = Table(title="performance envelope and preset trajectory")
    table.add_column("quantity")
    for ax in "xyz":
        table.add_column(ax, justify="right")
    for key in ("rho0", "rho_inf", "e0", "b", "c", "c_min"):
        table.add_row(key, *(f"{v:.4g}" for v in np.asarray(data[key], dtype=float)))
    shown = report_console(args)  # results on stdout, unless the JSON goes there
    shown.print(table)
    verdict = "[green]certified[/]" if cert.certified else "[red]NOT certified[/]"
    shown.print(
        f"l_E = {env.decay:.4g} 1/s, eps_p = {data['eps_p']:.4g} m; {verdict}: worst margin "
        f"{cert.worst_margin:.4g} m at t = {cert.worst_margin_time:.3g} s on axis "
        f"{data['worst_axis']}"
    )
    if args.json:
        write_json(args.json, data)
    if args.plot:
        save_figure(plot_envelope(traj), args.plot)
    return 0 if cert.certified else 3


@command(
    "envelope",
    "design an envelope and a preset trajectory and certify them (exit code 3 when the "
    "certification fails)",
    run_envelope,
)
def _build_envelope(p: argparse.ArgumentParser) -> None:
    vec3_option(p, "--e0", "initial tracking error [m]", required=True)
    vec3_option(p, "--edot0", "initial error rate [m/s] (default 0)")
    vec3_option(p, "--rho0", "initial envelope half-width [m]", required=True)
    vec3_option(p, "--rho-inf", "steady-state envelope half-width [m]", required=True)
    p.add_argument("--t-p", type=float, required=True, help="preset time [s]")
    vec3_option(p, "--c", "preset-trajectory parameter c [1/s] (default: from Lemma 1)")
    p.add_argument("--eps-ratio", type=float, default=0.1, help="eps_p / ||rho_inf||")
    p.add_argument("--json", help="write the result as JSON to PATH, or - for stdout")
    p.add_argument("--plot", help="write the figure to PATH (.png, .pdf, .svg)")
