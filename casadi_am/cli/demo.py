"""``casadi-am demo``: the main job."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..demo import run_demo as demo
from .common import (
    command,
    compiled_option,
    out,
    plant_option,
)


def run_demo(args: argparse.Namespace) -> int:

    return demo(Path(args.out), console=out, plant=args.plant, compiled=args.compiled)


@command("demo", "the main job: run the paper's static-point experiment and report it", run_demo)
def _build_demo(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", default="casadi-am-demo", help="folder for figures and summary")
    plant_option(p)
    compiled_option(p)
