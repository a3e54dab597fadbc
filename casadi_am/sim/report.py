"""Writing a run to disk: time series (CSV), figures, summary (JSON), all atomically."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from ..io import save_figure, to_json, write_text
from ..plots import plot_errors, plot_references, plot_trajectory_3d
from .simulator import SimulationResult


def write_run(result: SimulationResult, out: Path, prefix: str = "") -> list[Path]:
    """Write ``timeseries.csv``, ``trajectory.png``, ``errors.png``, ``references.png`` and
    ``summary.json`` (each with ``prefix``) into ``out``; returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    names, table = result.csv_columns()
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    paths = [write_text(out / f"{prefix}timeseries.csv", buf.getvalue())]
    for name, make in (
        ("trajectory", plot_trajectory_3d),
        ("errors", plot_errors),
        ("references", plot_references),
    ):
        fig = make(result)
        paths.append(save_figure(fig, out / f"{prefix}{name}.png"))
        plt.close(fig)
    paths.append(write_text(out / f"{prefix}summary.json", to_json(result.summary()) + "\n"))
    return paths


__all__ = ["write_run"]
