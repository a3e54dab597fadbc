"""What the commands share: consoles, argument types and options, the command registry,
folder outputs and progress."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from rich.console import Console

from ..compiled import compiler_available
from ..exceptions import ConfigurationError, InfeasibleTaskError
from ..io import staged_folder, write_json
from ..sim.dispersion import STUDY_SCALE
from ..sim.plants import DEFAULT_PLANT, PLANTS, PlantSpec
from ..sim.scenario import Scenario
from ..studies.parallel import Execution

if TYPE_CHECKING:  # imported when a bar is drawn, not when the CLI starts
    from rich.progress import Progress

# Off a terminal Rich would cut tables to 80 columns ("casadi-..."): give them room instead.
WIDTH = None if sys.stdout.isatty() else 160
console = Console(stderr=True, width=None if sys.stderr.isatty() else 160)
out = Console(width=WIDTH)

Handler = Callable[[argparse.Namespace], int]
COMMANDS: dict[str, tuple[Callable[[argparse.ArgumentParser], None], Handler, str]] = {}


def command(
    name: str, help_: str, handler: Handler
) -> Callable[[Callable[[argparse.ArgumentParser], None]], Handler]:
    """Register a subcommand: decorate its argument builder, naming its handler."""

    def deco(build: Callable[[argparse.ArgumentParser], None]) -> Handler:
        COMMANDS[name] = (build, handler, help_)
        return handler

    return deco


def whole_number(
    minimum: int, what: str, maximum: int | None = None, why: str = ""
) -> Callable[[str], int]:
    """An argparse type: a whole number of at least ``minimum`` (and at most ``maximum``,
    for the reason ``why``)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"{value}: {what} of at least {minimum}")
        if maximum is not None and value > maximum:
            raise argparse.ArgumentTypeError(f"{value}: at most {maximum} ({why})")
        return value

    return parse


count_type = whole_number(1, "expected a whole number")
"""Something counted (runs, cases, processes): at least 1."""
MAX_RUNS = 10_000
"""The most runs a study takes per method (and per cell or preset time): a run costs 0.1 to
1 s, so 10 000 are hours; the study plans every run before the first starts, and a billion
would fill the memory before any output."""
runs_type = whole_number(
    1, "expected a whole number", MAX_RUNS, "a run costs 0.1-1 s: 10 000 are already hours"
)
"""A number of runs: 1 to :data:`MAX_RUNS`."""
seed_type = whole_number(0, "a seed is a whole number")
"""A random seed: at least 0 (NumPy refuses negative seeds)."""


def _plant_line(name: str, spec: PlantSpec) -> str:
    extra = f" (the `{spec.extra}` extra)" if spec.extra else ""
    return f"{name}{extra}: {spec.description.rstrip('.')}"


def plant_option(parser: argparse.ArgumentParser, many: bool = False) -> None:
    """``--plant``: the plant to simulate on (several for the studies that compare them)."""
    parser.add_argument(
        "--plant",
        choices=list(PLANTS),
        nargs="+" if many else None,
        default=[DEFAULT_PLANT] if many else DEFAULT_PLANT,
        help="the plant: "
        + "; ".join(_plant_line(n, spec) for n, spec in PLANTS.items())
        + (
            "; with several, every section runs on the first and the three experiments on "
            "each, side by side"
            if many
            else ""
        ),
    )


COMPILED_HELP = (
    "the generated-C path: the whole control period in C for the preset method and CLIK, "
    "and for the MPC on DAQP its generated C step (the Python MPC to DAQP's tolerance, 1e-6); "
    "otherwise the same numbers to rounding"
)
"""What ``--compiled`` does, for every command that takes it."""


def execution_options(parser: argparse.ArgumentParser) -> None:
    """``--jobs``, ``--dask`` and ``--compiled`` of the studies (see ``Execution``)."""
    parser.add_argument(
        "--jobs", type=count_type, help="processes, or local Dask workers (default: the core count)"
    )
    parser.add_argument(
        "--dask",
        metavar="ADDRESS",
        help="run on a Dask cluster: its scheduler's address (tcp://host:8786), or 'local' to "
        "start a LocalCluster of --jobs workers here (the cluster extra)",
    )
    path = parser.add_mutually_exclusive_group()
    path.add_argument(
        "--compiled",
        action="store_true",
        help=f"{COMPILED_HELP} (the default where gcc is found)",
    )
    path.add_argument(
        "--python",
        action="store_true",
        help="the reference Python path (slower; the one a --deadline-ms runs on)",
    )
    deadline_option(parser)
    dispersion_option(parser)


def dispersion_option(parser: argparse.ArgumentParser, study: bool = True) -> None:
    """``--dispersion SCALE``: how much flights differ (a multiplier of the default spreads);
    a study draws the default model unless ``--nominal``, a single run (``study=False``) is
    nominal unless asked."""
    default = STUDY_SCALE if study else 0.0
    what = (
        "draw per seed how flights differ (the initial hover, the true vehicle's mass, "
        "inertia, motor and servo constants, the sensors' biases; docs/simulator.md), "
        "SCALE times the default spreads; 0: every run from the same hover on the nominal "
        "vehicle"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--dispersion", type=float, default=default, metavar="SCALE", help=what)
    if study:
        group.add_argument(
            "--nominal",
            action="store_const",
            const=0.0,
            dest="dispersion",
            help="every run from the same hover on the nominal vehicle (--dispersion 0)",
        )


def estimation_options(parser: argparse.ArgumentParser) -> None:
    """``--hover-thrust-gain K`` and ``--observer-bandwidth W``: the estimators of what the
    model does not know (docs/estimation.md), over what the scenario file says."""
    group = parser.add_argument_group("estimation (docs/estimation.md)")
    group.add_argument(
        "--hover-thrust-gain",
        type=float,
        default=None,
        metavar="K",
        help="the flight controller's hover-thrust (mass) estimator at rate K [1/s], as "
        "PX4 runs one; 0: off (the default, unless the scenario's [flight_controller] says)",
    )
    group.add_argument(
        "--observer-bandwidth",
        type=float,
        default=None,
        metavar="W",
        help="the preset law's observer of Delta, compensated in its command, at bandwidth "
        "W [rad/s]; 0: off (the default, unless the scenario's [gains] says)",
    )


def estimated(args: argparse.Namespace, scenario: Scenario) -> Scenario:
    """``scenario`` with the estimators :func:`estimation_options` asked for.

    Raises:
        ConfigurationError: a gain or bandwidth the estimators refuse, naming the option.
    """
    try:
        return scenario.with_estimation(args.hover_thrust_gain, args.observer_bandwidth)
    except ConfigurationError as exc:
        raise ConfigurationError(f"--hover-thrust-gain / --observer-bandwidth: {exc}") from None


NO_COMPILER_NOTE = (
    "note: no C compiler (gcc) found: running the Python path, 2-4 times slower than the "
    "compiled one (install gcc, or pass --python to choose it and silence this note)"
)


def compiled_path(args: argparse.Namespace) -> bool:
    """Whether a study runs on the compiled path: ``--compiled``; not with ``--python`` or a
    deadline (the Python loop times each solve); otherwise wherever a C compiler is found,
    saying once on stderr that it runs slower where none is."""
    if args.compiled:
        return True
    if args.python or deadline_of(args) is not None:
        return False
    if compiler_available():
        return True
    console.print(NO_COMPILER_NOTE)
    return False


def milliseconds(text: str) -> float:
    """An argparse type: a positive time in milliseconds."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number of milliseconds") from None
    if not (np.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"{text}: expected a positive time [ms]")
    return value


def deadline_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--deadline-ms",
        type=milliseconds,
        help="emulate a real-time budget: each QP solve may take this long [ms] (the solver's "
        "own time limit where it has one; every miss is counted and reported). Off by "
        "default, so that the numbers do not depend on the machine's load",
    )


def deadline_of(args: argparse.Namespace) -> float | None:
    """``--deadline-ms`` in seconds (``None``: no deadline)."""
    ms = getattr(args, "deadline_ms", None)
    return None if ms is None else ms * 1e-3


def switch(parser: argparse.ArgumentParser, flag: str, help_: str) -> None:
    """An on/off flag, off by default."""
    parser.add_argument(flag, action="store_true", help=help_)


def compiled_option(parser: argparse.ArgumentParser) -> None:
    switch(parser, "--compiled", f"{COMPILED_HELP} (needs gcc)")


def execution_of(args: argparse.Namespace) -> Execution:
    """A study's :class:`Execution` from its options (the path by :func:`compiled_path`)."""
    return Execution(
        jobs=args.jobs,
        dask=args.dask,
        compiled=compiled_path(args),
        deadline=deadline_of(args),
        dispersion=args.dispersion,
    )


def vec3_option(
    parser: argparse.ArgumentParser, flag: str, help_: str, required: bool = False
) -> None:
    parser.add_argument(
        flag, nargs=3, type=float, metavar=("X", "Y", "Z"), help=help_, required=required
    )


def allow_infeasible_option(parser: argparse.ArgumentParser) -> None:
    """``--allow-infeasible``: run a preset-method task the vehicle cannot keep."""
    switch(
        parser,
        "--allow-infeasible",
        "run the preset method on a task whose envelope the vehicle cannot keep by the "
        "designer's verdict (casadi-am envelope --scenario); the summary says it was infeasible",
    )


def vehicle_verdict_of(
    scenario: Scenario,
    t_p: float | None,
    methods: Sequence[str],
    allow: bool,
    plant: str = DEFAULT_PLANT,
) -> dict[str, object]:
    """The designer's verdict on ``scenario`` at ``t_p`` for the vehicle on ``plant``
    (JSON-ready), checked before any run.

    Raises:
        InfeasibleTaskError: infeasible, the preset method among ``methods``, and not
            ``allow``: one line naming what breaks and the smallest feasible preset time.
    """
    verdict = scenario.feasibility(t_p, plant=plant)
    if not verdict.feasible and "preset" in methods and not allow:
        use = "" if verdict.suggested_t_p is None else f": use --t-p {verdict.suggested_t_p:.2f}"
        raise InfeasibleTaskError(
            f"scenario {scenario.name!r} is not feasible for the vehicle: {verdict.reason}; "
            f"{verdict.advice}{use}, or run it anyway with --allow-infeasible"
        )
    return verdict.as_dict()


def write_outputs(
    args: argparse.Namespace, result: object, write: Callable[[Path], list[Path]]
) -> None:
    """A study's ``--out`` folder (``write(stage)``, as :func:`write_folder`) and ``--json``
    (``result``), where asked for."""
    if args.out:
        write_folder(args.out, write)
    if args.json:
        write_json(args.json, result)


def write_folder(out_dir: str, write: Callable[[Path], list[Path]]) -> None:
    """``write`` the files of ``--out`` into a staging folder, moved into ``out_dir`` whole
    (:func:`~casadi_am.io.staged_folder`), and name each file written."""

    with staged_folder(out_dir) as stage:
        paths = [Path(out_dir) / p.relative_to(stage) for p in write(stage)]
    for path in paths:
        console.print(f"wrote {path}")


def report_console(args: argparse.Namespace) -> Console:
    """Where tables go: stdout, unless the JSON goes there (then stderr)."""
    return console if getattr(args, "json", None) == "-" else out


# What the studies share.
PROGRESS_EVERY = 10.0
"""[s] between the progress lines a long job writes to stderr when it is not a terminal."""


def progress_bar() -> Progress:
    """Rich's progress bar on stderr, drawn on a terminal only and cleared when done: off a
    terminal (a log, CI, a captured stream) it would print nothing useful but an empty line
    before an error."""
    from rich.progress import Progress

    return Progress(console=console, transient=True, disable=not console.is_terminal)


def study_progress(label: str, unit: str = "runs"):  # type: ignore[no-untyped-def]
    """A progress bar on a terminal; elsewhere (a log, CI) a plain line on stderr every
    :data:`PROGRESS_EVERY` seconds and at the end (``label: done/total unit``), so a long
    job is never silent."""
    import time

    bar = progress_bar()
    task = bar.add_task(label, total=None)
    last = [time.monotonic()]

    def update(done: int, total: int, part: str = "") -> None:
        bar.update(task, completed=done, total=total)
        now = time.monotonic()
        if not console.is_terminal and (now - last[0] >= PROGRESS_EVERY or done == total):
            last[0] = now
            where = f"{label}, {part}" if part else label
            print(f"{where}: {done}/{total} {unit}", file=sys.stderr, flush=True)

    return bar, update
