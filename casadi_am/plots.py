"""Figures: the Delta workspace, the envelope with its preset trajectory.

Every function returns a Matplotlib figure and does not show or save it; use
:func:`casadi_am.io.save_figure` to write one. The Agg backend is used when no display is set.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import matplotlib

if not matplotlib.get_backend().lower().startswith(("module://", "qt", "tk", "gtk", "wx", "mac")):
    matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from .io import atomic_write
from .model.chain import default_robot
from .model.delta import ARM_ANGLES, DeltaArm
from .model.platform import PlatformParameters
from .sim.delta import DELTA_SOURCES, LAW_TERMS
from .sim.flight_controller import rotor_positions
from .sim.recording import AXES
from .tracking.preset import PresetTrajectory


def fixed_layout(
    fig: Figure,
    left: float,
    right: float,
    bottom: float,
    top: float,
    wspace: float = 0.2,
    hspace: float = 0.2,
) -> None:
    """Margins (figure fractions) fixed for a run's figures, which every run draws: what
    ``tight_layout`` computes for them, without its extra pass over the figure (half of the
    time their four PNGs took, measured: 5.4-6.2 s against 2.8-3.3 s)."""
    fig.subplots_adjust(
        left=left, right=right, bottom=bottom, top=top, wspace=wspace, hspace=hspace
    )


def plot_workspace(arm: DeltaArm, box: Any = None, n: int = 21) -> Figure:
    """The Delta workspace (points of fk over the joint grid), with an optional inner box.

    Args:
        arm: the Delta arm.
        box: ``(lower, upper)`` (3,) arrays of a box to draw [m], e.g. the allocator's limits.
        n: joint-grid points per axis.
    """
    pts = arm.workspace_samples(n)
    fig = plt.figure(figsize=(10, 4.2))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    ax3.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=1, alpha=0.25, c=pts[:, 2], cmap="viridis")
    ax3.set_xlabel("x [m]")
    ax3.set_ylabel("y [m]")
    ax3.set_zlabel("z (down) [m]")
    ax3.invert_zaxis()
    ax3.set_title("Delta workspace (fk over joint limits)")
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.scatter(pts[:, 0], pts[:, 2], s=1, alpha=0.2)
    ax2.set_xlabel("x [m]")
    ax2.set_ylabel("z (down) [m]")
    ax2.invert_yaxis()
    ax2.set_title("side view (x-z)")
    if box is not None:
        lo, hi = (np.asarray(v, dtype=float) for v in box)
        ax2.add_patch(
            Rectangle((lo[0], lo[2]), hi[0] - lo[0], hi[2] - lo[2], fill=False, color="r", lw=1.5)
        )
        ax2.text(lo[0], lo[2], "allocator box", color="r", fontsize=8, va="bottom")
    fig.tight_layout()
    return fig


def plot_envelope(traj: PresetTrajectory, horizon: float | None = None) -> Figure:
    """``rho``, ``-rho`` and ``alpha`` per axis (as in the paper's Fig. 2b)."""
    horizon = horizon or 10.0 / traj.envelope.decay
    t = np.linspace(0.0, horizon, 2000)
    rho = traj.envelope.rho(t)
    alpha = traj.alpha(t)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), sharex=True)
    for i, ax in enumerate(axes):
        ax.fill_between(t, -rho[:, i], rho[:, i], color="C0", alpha=0.12, label="envelope")
        ax.plot(t, rho[:, i], "C0", lw=1)
        ax.plot(t, -rho[:, i], "C0", lw=1)
        ax.plot(t, alpha[:, i], "C3", lw=1.5, label=r"preset $\alpha$")
        ax.set_title(f"{AXES[i]}: c = {float(np.asarray(traj.c)[i]):.3g}")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("error [m]")
    axes[0].legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    return fig


def plot_trajectory_3d(result: Any) -> Figure:
    """3D paths of the base and the end-effector, with start and target (z up on the plot)."""
    s = result.series
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    ax.plot(s["p_E"][:, 0], s["p_E"][:, 1], -s["p_E"][:, 2], "C3", label="end-effector")
    ax.plot(s["p_B"][:, 0], s["p_B"][:, 1], -s["p_B"][:, 2], "C0", label="base")
    target = np.asarray(result.task.target)
    ax.scatter(*target[:2], -target[2], c="k", marker="*", s=80, label="target")
    ax.scatter(s["p_E"][0, 0], s["p_E"][0, 1], -s["p_E"][0, 2], c="C3", marker="o")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("height -z [m]")
    ax.legend(fontsize=8)
    ax.set_title(f"{result.method}: 3D path")
    fixed_layout(fig, 0.03, 0.97, 0.05, 0.92)
    return fig


def plot_errors(result: Any) -> Figure:
    """Tracking error per axis inside its envelope, with the preset trajectory if any (top),
    and ``|e|/rho`` per axis on a log scale with the envelope's edge at 1, the preset time
    and every step outside marked (bottom): a 2 cm envelope is invisible on the top row."""
    s = result.series
    t = s["t"]
    fig, grid = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    axes = grid[0]
    t_p = float(result.task.t_p)
    for i, ax in enumerate(grid[1]):
        ratio = np.abs(s["e"][:, i]) / s["rho"][:, i]
        ax.semilogy(t, ratio, "C3", lw=1.0)
        ax.axhline(1.0, color="k", lw=0.8)
        ax.axvline(t_p, color="C2", ls=":", lw=1.0, label=r"$t_p$")
        out = ratio > 1.0
        if out.any():
            ax.plot(t[out], ratio[out], "kx", ms=3, label=f"outside ({int(out.sum())} steps)")
        ax.set_ylim(1e-3, max(3.0, float(np.nanmax(ratio)) * 1.2))
        ax.set_title(rf"$|e_{AXES[i]}| / \rho_{AXES[i]}$")
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    for i, ax in enumerate(axes):
        ax.fill_between(
            t, -s["rho"][:, i], s["rho"][:, i], color="C0", alpha=0.12, label="envelope"
        )
        ax.plot(t, s["e"][:, i], "C3", lw=1.2, label="error")
        if np.all(np.isfinite(s["alpha"][:, i])):
            ax.plot(t, s["alpha"][:, i], "k--", lw=0.9, label=r"preset $\alpha$")
        ax.axvline(t_p, color="C2", ls=":", lw=1.0, label=r"$t_p$")
        ax.set_title(f"e_{AXES[i]}")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("[m]")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{result.method}, seed {result.seed}: tracking error", fontsize=10)
    fixed_layout(fig, 0.06, 0.985, 0.10, 0.885, wspace=0.18, hspace=0.2)
    return fig


def plot_delta(result: Any) -> Figure:
    """Theorem 1's ``Delta`` by source (:mod:`casadi_am.sim.delta`): the norm of each source
    over time with ``delta_E`` and ``t_p`` marked (left) and, for the preset method, each
    source's share of ``||z||`` (right, where a share was computed)."""

    s = result.series
    t = s["t"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 3.6), sharex=True)
    t_p = float(result.task.t_p)
    sources = {n: s[f"delta_{n}"] for n in DELTA_SOURCES if f"delta_{n}" in s}
    for i, (name, v) in enumerate(sources.items()):
        ax1.plot(t, np.linalg.norm(v, axis=1), f"C{i}", lw=0.8, label=name)
    ax1.plot(t, np.linalg.norm(s["delta"], axis=1), "k", lw=1.0, label="total")
    ax1.axhline(0.01, color="k", ls="--", lw=0.8, label=r"$\delta_E$ = 0.01")
    ax1.set_yscale("log")
    ax1.set_ylim(1e-4, None)
    ax1.set_title(r"$\|\Delta\|$ by source [m/s]")
    names = (*DELTA_SOURCES, *LAW_TERMS)
    shares = {n: s[f"z_share_{n}"] for n in names if f"z_share_{n}" in s}
    if shares:
        for i, (name, z) in enumerate(shares.items()):
            ax2.plot(t, np.linalg.norm(z, axis=1), f"C{i}", lw=0.8, label=name)
        z_true = s["e"] - s["alpha"]  # the shares add up to it
        ax2.plot(t, np.linalg.norm(z_true, axis=1), "k", lw=1.0, label=r"$z$")
        ax2.set_title(r"share of $\|z\| = \|e - \alpha\|$ by source [m]")
    else:
        ax2.set_title("share of z: preset method only")
    for ax in (ax1, ax2):
        ax.axvline(t_p, color="C2", ls=":", lw=1.0)
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3, which="both")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, ncol=2)
    fig.suptitle(f"{result.method}, seed {result.seed}: where Delta comes from", fontsize=10)
    fig.text(
        0.5,
        0.012,
        "Each curve is the norm of one source's vector. The sources add as vectors and cancel "
        "in part (the arm's correction opposes the base's error), so one of them can lie "
        "above the total.",
        ha="center",
        fontsize=7,
    )
    fixed_layout(fig, 0.05, 0.985, 0.165, 0.81, wspace=0.13)
    return fig


def _leg_points(robot: Any, p_B: np.ndarray, R_B: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(3, 4, 3): per Delta leg the shoulder, elbow, forearm end and effector centre in the
    inertial frame [m]."""

    g = robot.arm.geometry
    p = robot.arm.fk(q)
    legs = []
    for i, phi in enumerate(ARM_ANGLES):
        u = np.array([np.cos(phi), np.sin(phi), 0.0])
        shoulder = g.base_radius * u
        elbow = (g.base_radius + g.upper_arm * np.cos(q[i])) * u
        elbow[2] = g.upper_arm * np.sin(q[i])
        joint = p + g.effector_radius * u
        legs.append([shoulder, elbow, joint, p])
    pts = np.asarray(legs) @ robot.R_D_B.T + robot.p_C_B  # Delta frame -> body frame
    inertial: np.ndarray = pts @ R_B.T + p_B  # body -> inertial
    return inertial


_BOX_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
"""The envelope box's corners per unit half-width."""
_BOX_EDGES = (
    (0, 1), (0, 2), (0, 4), (1, 3), (1, 5), (2, 3), (2, 6), (3, 7), (4, 5), (4, 6), (5, 7), (6, 7)
)  # fmt: skip
"""The box's twelve edges, as pairs of :data:`_BOX_CORNERS`."""


def _cube_axes(ax: Any, points: np.ndarray) -> None:
    """Equal-scaled 3-D axes around ``points`` (k, 3) [m, height up] with 0.3 m of margin."""
    lo, hi = points.min(axis=0) - 0.3, points.max(axis=0) + 0.3
    span = float(np.max(hi - lo)) / 2
    mid = (lo + hi) / 2
    for setter, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid, strict=True):
        setter(m - span, m + span)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("height -z [m]")


def animate_run(
    result: Any,
    path: Any,
    robot: Any | None = None,
    fps: int = 20,
    stride: int = 5,
    platform: PlatformParameters | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Any:
    """Write a GIF of a run (Matplotlib's animation with Pillow): the base as its rotor
    cross, the Delta arm's legs, the end-effector and its path, the target (where it is, for
    a moving one), and the envelope ``rho(t)`` as a box around it, drawn to scale (a few
    centimetres once converged: the title gives ``|e|`` and ``rho``); height up. Every
    ``stride``-th control step is a frame.

    Args:
        result: a :class:`~casadi_am.sim.SimulationResult`.
        path: the ``.gif`` to write (atomically).
        robot: the simulated robot (:func:`casadi_am.default_robot` when ``None``).
        platform: the vehicle's platform, for its rotors' layout (the default when ``None``).
        progress: called as ``progress(frame, frames)`` while the frames are drawn.
    """
    from matplotlib.animation import FuncAnimation, PillowWriter

    robot = robot or default_robot()
    s = result.series
    frames = range(0, len(s["t"]), stride)
    flip = np.array([1.0, 1.0, -1.0])  # height up on the plot
    target = np.asarray(result.task.target) * flip
    path_O = np.array([result.task.target_at(t) for t in s["t"]]) * flip
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    _cube_axes(ax, np.vstack([s["p_E"] * flip, s["p_B"] * flip, path_O]))
    (star,) = ax.plot(*([v] for v in target), "k*", ms=9, label="target")
    (path_line,) = ax.plot([], [], [], "C3", lw=1.0, label="end-effector")
    (base_dot,) = ax.plot([], [], [], "C0-o", lw=2.0, ms=3, label="base (rotors)")
    rotors = rotor_positions(platform or PlatformParameters())
    legs = [ax.plot([], [], [], "C7-", lw=1.5)[0] for _ in range(3)]
    (box,) = ax.plot([], [], [], "C2-", lw=0.8, label=r"envelope $\rho(t)$")
    title = ax.set_title("")
    ax.legend(fontsize=7, loc="upper left")

    def draw(k: int) -> list[Any]:
        p_E = s["p_E"][: k + 1] * flip
        path_line.set_data_3d(p_E[:, 0], p_E[:, 1], p_E[:, 2])
        # The two rotor diagonals through the base, in the body's attitude.
        cross = (s["p_B"][k] + rotors @ s["R_B"][k].T) * flip
        cross = np.vstack([cross[:2], [np.nan] * 3, cross[2:]])
        base_dot.set_data_3d(cross[:, 0], cross[:, 1], cross[:, 2])
        o = path_O[k]
        star.set_data_3d([o[0]], [o[1]], [o[2]])
        pts = _leg_points(robot, s["p_B"][k], s["R_B"][k], s["q"][k]) * flip
        for line, leg in zip(legs, pts, strict=True):
            line.set_data_3d(leg[:, 0], leg[:, 1], leg[:, 2])
        c = o + _BOX_CORNERS * s["rho"][k]
        seg = np.vstack([np.vstack([c[a], c[b], [np.nan] * 3]) for a, b in _BOX_EDGES])
        box.set_data_3d(seg[:, 0], seg[:, 1], seg[:, 2])
        e, rho = 100 * np.linalg.norm(s["e"][k]), 100 * float(np.max(s["rho"][k]))
        title.set_text(
            f"{result.method}, seed {result.seed}, t = {s['t'][k]:.2f} s\n"
            f"|e| = {e:.1f} cm, largest rho = {rho:.1f} cm"
        )
        return [path_line, base_dot, star, *legs, box, title]

    anim = FuncAnimation(fig, draw, frames=frames, blit=False)
    writer = PillowWriter(fps=fps)
    out = atomic_write(
        path, lambda tmp: anim.save(str(tmp), writer=writer, progress_callback=progress)
    )
    plt.close(fig)
    return out


def plot_references(result: Any) -> Figure:
    """Base position against its reference, and Delta joints against theirs."""
    s = result.series
    t = s["t"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 3.4))
    # Height up, as on the 3-D plot: -z (the inertial z points down).
    sign = np.array([1.0, 1.0, -1.0])
    for i, lab in enumerate(("x", "y", "height -z")):
        ax1.plot(t, sign[i] * s["p_B"][:, i], f"C{i}", label=f"p_B {lab}")
        ax1.plot(t, sign[i] * s["p_B_d"][:, i], f"C{i}--", lw=0.9)
    for i in range(3):
        ax2.plot(t, s["q"][:, i], f"C{i}", label=f"q_{i + 1}")
        ax2.plot(t, s["q_d"][:, i], f"C{i}--", lw=0.9)
    ax1.set_title("base position (dashed: reference) [m]")
    ax2.set_title("Delta joints (dashed: reference) [rad]")
    for ax in (ax1, ax2):
        ax.set_xlabel("t [s]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    fixed_layout(fig, 0.05, 0.985, 0.175, 0.89, wspace=0.11)
    return fig


__all__ = [
    "animate_run",
    "plot_delta",
    "plot_envelope",
    "plot_errors",
    "plot_references",
    "plot_trajectory_3d",
    "plot_workspace",
]
