"""Reporting a run: to disk (time series as CSV, figures, summary as JSON, all atomically)
and as a metrics table. The presentation layer beside :mod:`casadi_am.plots`; the simulator
itself only computes."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from rich.markup import escape
from rich.table import Table

from .io import save_figure, to_json, write_text
from .plots import plot_delta, plot_errors, plot_references, plot_trajectory_3d
from .sim.simulator import SimulationResult


def write_run(
    result: SimulationResult, out: Path, prefix: str = "", figures: bool = True
) -> list[Path]:
    """Write ``timeseries.csv`` (the run's data, a function of its inputs and seed),
    ``timings.csv`` (its wall-clock timings, :data:`~casadi_am.timing.TIMING_SERIES`),
    where ``figures``: ``trajectory.png``, ``errors.png``, ``references.png``, ``delta.png``
    (for methods that allocate), and ``summary.json`` (each with ``prefix``) into ``out``;
    returns the paths written."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [
        write_text(out / f"{prefix}timeseries.csv", _csv(*result.csv_columns())),
        write_text(out / f"{prefix}timings.csv", _csv(*result.timing_columns())),
    ]
    drawn = [
        ("trajectory", plot_trajectory_3d),
        ("errors", plot_errors),
        ("references", plot_references),
    ]
    if result.delta_summary is not None:
        drawn.append(("delta", plot_delta))
    for name, make in drawn if figures else []:
        fig = make(result)
        paths.append(save_figure(fig, out / f"{prefix}{name}.png"))
        plt.close(fig)
    paths.append(write_text(out / f"{prefix}summary.json", to_json(result.summary()) + "\n"))
    return paths


def fmt(v: float | None, scale: float = 1.0, digits: int = 2) -> str:
    """A number for a report's table: ``v`` times ``scale`` (100: metres as centimetres) to
    ``digits`` decimals; ``-`` for ``None`` (a metric a run does not define)."""
    return "-" if v is None else f"{scale * v:.{digits}f}"


def _csv(names: list[str], table: np.ndarray) -> str:
    """``table`` as CSV text under the header ``names``."""
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    return buf.getvalue()


def metrics_table(rows: list[dict[str, object]], title: str, deadline: bool = False) -> Table:
    """A table of run metrics, one column per run. ``title`` and the method names are shown
    as plain text (a user's scenario name may hold brackets Rich would read as markup).
    ``deadline``: the runs had a QP deadline, whose misses get a row."""
    table = Table(title=escape(title))
    table.add_column("metric")
    for r in rows:
        table.add_column(escape(str(r.get("method", ""))), justify="right")
    keys = [
        ("mean_error_m", "mean error (m)"),
        ("convergence_time_s", "convergence time (s)"),
        ("first_entry_s", "first entry (s)"),
        ("terminal_error_m", "terminal error (m)"),
        ("envelope_violation_steps", "envelope violations (steps)"),
        ("worst_envelope_ratio", "worst |e|/rho"),
        ("peak_tilt_deg", "peak base tilt (deg)"),
        ("peak_base_acceleration_m_s2", "peak base acceleration (m/s^2)"),
        ("peak_effector_speed_m_s", "peak effector speed (m/s)"),
        ("command_effort_m2_s", "command effort (m^2/s)"),
        ("max_delta_norm", "max ||Delta|| (m/s)"),
        ("max_delta_error_norm", "max ||Delta - Delta_hat|| (m/s)"),
        ("z_envelope_share", "max |z|/rho (z = e - alpha)"),
        ("mean_delta_tp", "mean ||Delta||, 0..t_p (m/s)"),
        ("fallbacks", "QP fallbacks"),
        *([("deadline_misses", "QP deadline misses")] if deadline else []),
        ("realtime_factor", "real-time factor"),
    ]
    for key, label in keys:
        cells = []
        for r in rows:
            v = _mean_delta(r) if key == "mean_delta_tp" else r.get(key)
            cells.append("-" if v is None else (f"{v:.4g}" if isinstance(v, float) else str(v)))
        table.add_row(label, *cells)
    return table


def _mean_delta(row: dict[str, object]) -> float | None:
    """The mean ``||Delta||`` over ``0..t_p`` of a run summary (``delta_sources``)."""
    sources = row.get("delta_sources")
    if not isinstance(sources, dict):
        return None
    return float(sources["total"]["mean_m_s"])


EFFORT_ROWS = (
    "first_entry_s",
    "peak_tilt_deg",
    "peak_base_acceleration_m_s2",
    "peak_effector_speed_m_s",
    "command_effort_m2_s",
)
"""The effort and safety figures :func:`metrics_table` shows (a compare row gives their
medians)."""

__all__ = ["EFFORT_ROWS", "fmt", "metrics_table", "write_run"]
