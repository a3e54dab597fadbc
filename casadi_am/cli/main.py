"""The parser of every registered subcommand, the output checks, and the entry point."""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Sequence
from pathlib import Path

from rich.markup import escape

from .._version import __version__
from ..exceptions import CasadiAmError, ConfigurationError
from ..interrupts import exit_code, signal_name, sigterm_raises
from ..sim.plants import require_plant
from . import (  # noqa: F401
    bench,
    calibrate,
    codegen,
    demo,
    envelope,
    pareto,
    simulate,
    soundness,
    studies,
)
from .common import (
    COMMANDS,
    Handler,
    console,
)

GROUPS = (
    "envelope",
    "simulate",
    "studies",
    "pareto",
    "soundness",
    "calibrate",
    "codegen",
    "demo",
    "bench",
)
"""The command modules in the order of ``--help`` (within one, the order they define)."""


def _group(item: tuple[str, tuple[object, Handler, str]]) -> int:
    return GROUPS.index(item[1][1].__module__.rsplit(".", 1)[-1])


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="casadi-am",
        description="Prespecified-performance kinematic tracking for aerial manipulators.",
        epilog="Exit codes: 0 success; 2 bad input or an unusable output path (one line on "
        "stderr, nothing written); 3 envelope: the design is not certified.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (add_arguments, handler, help_) in sorted(COMMANDS.items(), key=_group):
        sp = sub.add_parser(
            name,
            help=help_,
            description=help_,
            formatter_class=_DefaultsFormatter,
        )
        add_arguments(sp)
        sp.set_defaults(handler=handler)
    return parser


class _DefaultsFormatter(argparse.HelpFormatter):
    """Every option's help ends with its default, unless it has none (``None``, a flag)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default not in (None, False, argparse.SUPPRESS) and "%(default)" not in text:
            text += " (default: %(default)s)"
        return text


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


OUTPUT_FLAGS = ("out", "json", "plot", "export", "animate", "render")
"""The options that name a path a command writes (``--out`` a folder, the others files)."""


def require_writable(path: Path, flag: str, folder: bool) -> None:
    """Check that ``path`` (a folder with ``folder``, else a file) can be written, by creating
    and removing a temporary file in its nearest existing folder: nothing is left behind.

    Raises:
        ConfigurationError: the nearest existing ancestor is a file, or takes no new file
            (a read-only file system, ``/proc``, no permission), naming it and the reason.
    """
    base = path if folder else path.parent
    ancestor = base.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise ConfigurationError(f"--{flag} {path}: {ancestor} is a file; expected a folder there")
    try:
        with tempfile.TemporaryFile(dir=ancestor):
            pass
    except OSError as err:
        raise ConfigurationError(
            f"--{flag} {path}: cannot write in {ancestor} ({err.strerror or err}); expected a "
            "path in a folder this user can write"
        ) from None


def check_outputs(args: argparse.Namespace) -> None:
    """Check every output a command was asked to write *before* it does any work, so that a
    long job never fails at its end on a path it could not use.

    Raises:
        ConfigurationError: ``--out`` names an existing file; ``--json``, ``--plot`` or
            ``--export`` names a folder; a path that cannot be written
            (:func:`require_writable`); ``--plot`` has a format Matplotlib is not asked
            for here.
    """
    out = getattr(args, "out", None)
    if out and Path(out).exists() and not Path(out).is_dir():
        raise ConfigurationError(f"--out {out}: is a file; expected a folder (new or existing)")
    for flag in ("json", "plot", "export", "animate", "render"):
        target = getattr(args, flag, None)
        if target and target != "-" and Path(target).is_dir():
            raise ConfigurationError(f"--{flag} {target}: is a folder; expected a file path")
    for flag in ("animate", "render"):
        target = getattr(args, flag, None)
        if target and Path(target).suffix.lower() != ".gif":
            raise ConfigurationError(f"--{flag} {target}: the animation is written as .gif")
    for flag in OUTPUT_FLAGS:
        target = getattr(args, flag, None)
        if isinstance(target, str | Path) and str(target) not in ("", "-"):
            require_writable(Path(target), flag, folder=flag == "out")
    if getattr(args, "render", None):
        require_plant("mujoco")  # the renderer is MuJoCo's, whatever the plant
    plot = getattr(args, "plot", None)
    if plot and Path(plot).suffix.lower() not in FIGURE_SUFFIXES:
        raise ConfigurationError(
            f"--plot {plot}: unknown figure format; expected one of {', '.join(FIGURE_SUFFIXES)}"
        )


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``casadi-am`` console script. Returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        with sigterm_raises():
            check_outputs(args)
            return int(args.handler(args))
    except CasadiAmError as err:
        # The message is plain text: Rich would read "[solvers]" or "[envelope]" as markup.
        console.print(f"[red]error:[/] {escape(str(err))}", soft_wrap=True)
        return 2
    except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (interrupts.Terminated)
        console.print(
            f"[red]stopped[/] by {signal_name(exc)}: queued runs cancelled, workers stopped, "
            "no output folder half-written",
            soft_wrap=True,
        )
        return exit_code(exc)
