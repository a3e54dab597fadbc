"""The ``casadi-am`` command line: one subcommand per job, one module per group of them.

Each subcommand parses its arguments and calls the library; the work itself lives in the
package so that notebooks and scripts can do the same. The commands register themselves
(:func:`.common.command`) in the order of ``--help``.
"""

from .main import build_parser, main

__all__ = ["build_parser", "main"]
