"""A recorded run drawn by MuJoCo's offscreen renderer (EGL, headless) as a GIF.

Each frame poses the MuJoCo model at the run's recorded base position, attitude and Delta
joints (whichever plant the run came from), adds the target and the envelope box around it,
and renders from the ``chase`` camera, which follows the vehicle. Needs the ``mujoco`` extra
and an EGL library (Debian's ``libegl1``); ``MUJOCO_GL`` is set to ``egl`` unless the user
chose another back end before MuJoCo was first imported.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ConfigurationError
from ..io import atomic_write
from ..model.chain import AerialManipulator, default_robot
from ..model.platform import PlatformParameters
from .flight_controller import FlightControllerGains
from .mujoco_plant import MujocoPlant, import_mujoco
from .plant import ServoParameters


def render_run(
    result: Any,
    path: str | os.PathLike[str],
    fps: int = 20,
    size: tuple[int, int] = (360, 480),
    robot: AerialManipulator | None = None,
    platform: PlatformParameters | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write ``result`` (a :class:`~casadi_am.sim.SimulationResult`) as a GIF, ``fps`` frames
    per simulated second, each ``size`` = (height, width) pixels, with the ground (``z = 0``),
    the target where it is, the envelope box and the time stamped on each frame; atomically.

    Args:
        robot: the vehicle's robot (:func:`~casadi_am.model.chain.default_robot` when
            ``None``).
        platform: its platform (the default's when ``None``).
        progress: called as ``progress(frame, frames)`` as the frames are rendered.

    Raises:
        ConfigurationError: MuJoCo cannot open an offscreen OpenGL context here (the
            message says what to install).
    """
    from PIL import Image, ImageDraw

    plant = MujocoPlant(
        robot or default_robot(),
        platform or PlatformParameters(),
        ServoParameters(),
        FlightControllerGains(),
        0.01,
    )
    mujoco = import_mujoco()
    m, d = plant.model, plant.data
    try:
        renderer = mujoco.Renderer(m, *size)
    except Exception as err:  # the GL back end raises its own types
        raise ConfigurationError(
            f"MuJoCo cannot render offscreen here ({err}); install an EGL library (Debian: "
            "apt-get install libegl1) or set MUJOCO_GL=osmesa with libosmesa6"
        ) from err
    s = result.series
    dt = float(s["t"][1] - s["t"][0]) if len(s["t"]) > 1 else 0.01
    stride = max(1, round(1.0 / (fps * dt)))
    steps = range(0, len(s["t"]), stride)
    frames = []
    try:
        for n, k in enumerate(steps):
            target = result.task.target_at(float(s["t"][k]))
            d.qpos[:] = plant.qpos_at(s["p_B"][k], s["R_B"][k], s["q"][k])
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_camlight(m, d)
            renderer.update_scene(d, camera="chase")
            _add_ground(renderer.scene, mujoco)
            _add_marker(renderer.scene, mujoco, target, np.zeros(3), (0.9, 0.1, 0.1, 1.0))
            _add_marker(renderer.scene, mujoco, target, s["rho"][k], (0.1, 0.8, 0.2, 0.12))
            image = Image.fromarray(renderer.render())
            ImageDraw.Draw(image).text((8, 6), f"t = {s['t'][k]:.2f} s", fill=(255, 255, 255))
            frames.append(image)
            if progress is not None:
                progress(n + 1, len(steps))
    finally:
        renderer.close()

    def write(tmp: Path) -> None:
        frames[0].save(
            tmp,
            format="GIF",
            save_all=True,
            append_images=frames[1:],
            duration=round(1000 / fps),
            loop=0,
        )

    return atomic_write(path, write)


GROUND_HALF = 20.0
"""Half the side of the ground drawn under the vehicle [m]."""
GROUND_RGBA = (0.55, 0.58, 0.55, 1.0)
"""The ground's colour."""


def _add_geom(
    scene: Any,
    mujoco: Any,
    kind: Any,
    size: np.ndarray,
    pos: np.ndarray,
    mat: np.ndarray,
    rgba: tuple[float, ...],
) -> None:
    """A decorative geom of MuJoCo type ``kind`` added to ``scene`` (none once it is full)."""
    if scene.ngeom >= scene.maxgeom:
        return
    mujoco.mjv_initGeom(
        scene.geoms[scene.ngeom],
        kind,
        np.asarray(size, dtype=float),
        np.asarray(pos, dtype=float),
        np.asarray(mat, dtype=float).ravel(),
        np.asarray(rgba, dtype=np.float32),
    )
    scene.ngeom += 1


def _add_ground(scene: Any, mujoco: Any) -> None:
    """The ground, ``z = 0`` (z points down: the plane faces up, toward ``-z``), a grey grid
    drawn for orientation only (no geometry of the model)."""
    facing_up = np.diag([1.0, -1.0, -1.0])  # the plane's normal turned from +z to -z
    size = np.array([GROUND_HALF, GROUND_HALF, 1.0])
    plane = mujoco.mjtGeom.mjGEOM_PLANE
    _add_geom(scene, mujoco, plane, size, np.zeros(3), facing_up, GROUND_RGBA)


def _add_marker(
    scene: Any, mujoco: Any, centre: np.ndarray, half: np.ndarray, rgba: tuple[float, ...]
) -> None:
    """A sphere at ``centre`` (``half`` all zero) or a box of half-widths ``half`` [m]."""
    box = bool(np.any(half > 0))
    kind = mujoco.mjtGeom.mjGEOM_BOX if box else mujoco.mjtGeom.mjGEOM_SPHERE
    size = half if box else np.array([0.025, 0.0, 0.0])
    _add_geom(scene, mujoco, kind, size, centre, np.eye(3), rgba)


__all__ = ["render_run"]
