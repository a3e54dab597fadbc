"""``casadi-am demo``: the main job, as a library function."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from .io import save_figure, to_json, write_text
from .model import AerialManipulator, PlatformParameters
from .plots import plot_workspace


def run_demo(out: Path, console: Console | None = None) -> int:
    """Print the kinematic model and write a workspace figure and ``summary.json`` to ``out``."""
    console = console or Console()
    robot = AerialManipulator()
    g = robot.arm.geometry
    plat = PlatformParameters()
    table = Table(title="aerial manipulator model")
    table.add_column("part")
    table.add_column("value", justify="right")
    for name, val in [
        ("Delta base radius [m]", g.base_radius),
        ("Delta effector radius [m]", g.effector_radius),
        ("upper arm [m]", g.upper_arm),
        ("forearm [m]", g.forearm),
        ("joint limits [rad]", f"{g.q_min} .. {g.q_max}"),
        ("Delta mount p_C^B [m]", np.array2string(robot.p_C_B)),
        ("total mass [kg]", plat.total_mass),
        ("motor-to-motor [m]", plat.motor_to_motor),
    ]:
        table.add_row(name, str(val))
    console.print(table)
    for fn in (
        robot.arm.fk_function,
        robot.arm.ik_function,
        robot.arm.jacobian_function,
        robot.end_effector_function,
        robot.jacobian_function,
        robot.velocity_function,
    ):
        console.print(f"  {fn}")
    home = robot.arm.centre()
    console.print(f"home pose p_E^D = {np.array2string(home, precision=4)} m")
    fig = save_figure(plot_workspace(robot.arm), out / "workspace.png")
    write_text(out / "summary.json", to_json({"home_p_E_D": home, "figures": [str(fig)]}))
    console.print(f"wrote {fig} and {out / 'summary.json'}")
    return 0
