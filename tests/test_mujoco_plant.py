"""The MuJoCo plant: its model matches the project's kinematics, it hovers, its arm pushes the
base as the CasADi plant's does, and the closed loop keeps its promise on it."""

import json
import pickle

import numpy as np
import pytest

from casadi_am import ConfigurationError, PlatformParameters
from casadi_am.cli import main
from casadi_am.exceptions import PlantNotInstalledError, UnknownPlantError
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.disturbances import disturbed_settings
from casadi_am.sim.flight_controller import FlightControllerGains
from casadi_am.sim.mujoco_model import ArmMassSplit, MujocoSettings
from casadi_am.sim.mujoco_plant import MujocoPlant
from casadi_am.sim.plant import ServoParameters
from casadi_am.sim.plant_base import PlantInput
from casadi_am.sim.plants import PLANTS, make_plant, require_plant
from casadi_am.sim.runner import default_robot, run_grasp_and_carry, run_scenario
from casadi_am.studies.plants import arm_step

ROBOT = default_robot()
PLAT = PlatformParameters()
Z = np.zeros(3)

# The loops' largest gap in the fastest servo motion the tests make (a 0.75 rad step) at the
# default 1 ms MuJoCo step, measured 0.056 mm; with 2 ms it was 0.53 mm.
CLOSURE_BOUND = 1e-4


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant(ROBOT, PLAT, ServoParameters(), FlightControllerGains(), 0.01)


def _hold(p_B, theta):
    return PlantInput(np.asarray(p_B), Z, Z, 0.0, np.asarray(theta), Z, Z, Z, Z)


@pytest.mark.parametrize(
    "q", [[0.45, 0.45, 0.45], [0.75, 0.25, 0.55], [0.0, 0.9, 0.4], [1.2, -0.3, 0.6]]
)
def test_assembled_pose_is_the_delta_forward_kinematics(plant, q):
    """The initial state closes the loops exactly; the effector sits at ``DeltaArm.fk``."""
    q = np.array(q)
    x = plant.initial_state(np.array([0.1, -0.2, -2.0]), ROBOT.arm.servos_from_joints(q))
    out = plant.outputs(x)
    assert plant.closure_error(x) < 1e-10
    np.testing.assert_allclose(out.q, q, atol=1e-12)
    expected = ROBOT.end_effector(out.p_B, out.R_B, q)
    np.testing.assert_allclose(out.p_E, expected, atol=1e-10)


def test_effector_follows_the_kinematics_while_the_arm_moves(plant):
    """Under gravity and a fast servo step, ``p_E`` and ``fk(q)`` of the measured joints
    differ by no more than the loops' gap, and the gap stays within its measured bound."""
    q0 = plant.home
    x = plant.initial_state(np.array([0.0, 0.0, -2.0]), ROBOT.arm.servos_from_joints(q0))
    p_B0 = plant.outputs(x).p_B
    target = ROBOT.arm.servos_from_joints(q0 + np.array([0.75, -0.3, 0.2]))
    worst_gap, worst_fk = 0.0, 0.0
    for _ in range(60):
        x = plant.step(x, _hold(p_B0, target))
        out = plant.outputs(x)
        gap = plant.closure_error(x)
        fk = np.linalg.norm(out.p_E - ROBOT.end_effector(out.p_B, out.R_B, out.q))
        worst_gap, worst_fk = max(worst_gap, gap), max(worst_fk, fk)
    assert worst_gap < CLOSURE_BOUND
    assert worst_fk < 2.0 * CLOSURE_BOUND
    assert worst_fk > 0.0  # the closure is soft: this is a measurement, not an identity


def test_hover_holds(plant):
    theta = ROBOT.arm.servos_from_joints(plant.home)
    p = np.array([0.3, -0.1, -2.5])
    x = plant.initial_state(p, theta)
    for _ in range(300):
        x = plant.step(x, _hold(p, theta))
    out = plant.outputs(x)
    assert np.linalg.norm(out.p_B - p) < 1e-4
    assert np.linalg.norm(out.omega) < 1e-4
    np.testing.assert_allclose(out.R_B, np.eye(3), atol=1e-4)
    # The servos are stiff position loops: gravity bends the joints by a few milliradians.
    assert np.max(np.abs(out.q - plant.home)) < 5e-3


def test_an_arm_step_pushes_the_base_the_same_way_on_both_plants():
    """Same direction; less far on MuJoCo, where the arm's mass is spread over its links
    (the CasADi plant lumps it at the effector: docs/plants.md)."""
    steps = {p: arm_step(p) for p in PLANTS}
    a, b = (np.array(steps[p]["peak_base_deviation"]) for p in ("casadi", "mujoco"))
    assert a @ b / (np.linalg.norm(a) * np.linalg.norm(b)) > 0.99
    assert 0.3 < np.linalg.norm(b) / np.linalg.norm(a) < 1.0
    assert steps["mujoco"]["max_closure_error_m"] < CLOSURE_BOUND


@pytest.mark.parametrize(("payload", "bound"), [(0.0, 0.01), (0.5, 0.02)])
def test_the_plants_agree_when_they_carry_the_same_arm(payload, bound):
    """With nearly all of the arm's mass at its effector on MuJoCo (90 %; its closed chain does
    not solve with massless links), the two plants carry nearly the same arm, and the base flies
    the same static-point run on both: the largest difference of its position over the run,
    preset method, seed 0, the nominal flight, is 4.3 mm without payload and 6.4 mm with 0.5
    kg at the effector. The CasADi plant before its two-body coupling (no ``omega_dot x r`` in
    its translation) differed by 29.6 and 111.8 mm (docs/plants.md)."""
    sc = load_scenario("static-point")
    parts = sc.vehicle.simulator_parts()
    casadi_sim = Simulator(**parts)
    settings = disturbed_settings(casadi_sim.settings, {"payload": payload})
    casadi_sim = casadi_sim.with_settings(settings)
    split = MujocoSettings(mass_split=ArmMassSplit(0.05, 0.05, 0.9))
    mj = MujocoPlant(
        parts["robot"], parts["platform"], parts["servo"], parts["gains"], settings.dt, split
    )
    runs = [
        run_scenario(sc, "preset", 0, simulator=sim)
        for sim in (casadi_sim, Simulator(**parts, settings=settings, plant=mj))
    ]
    a, b = (r.series["p_B"] for r in runs)
    n = min(len(a), len(b))
    assert np.max(np.linalg.norm(a[:n] - b[:n], axis=1)) < bound


@pytest.mark.parametrize("plant_name", PLANTS)
def test_static_point_converges_inside_its_envelope_on_both_plants(plant_name):
    sc = load_scenario("static-point")
    res = run_scenario(sc, "preset", 0, plant=plant_name)
    assert res.plant == plant_name
    assert res.summary()["plant"] == plant_name
    m = res.metrics
    assert m.convergence_time_s is not None and m.convergence_time_s <= sc.t_p
    assert m.envelope_violation_steps == 0
    assert m.terminal_error_m < float(np.linalg.norm(sc.rho_inf))


def test_same_seed_same_run_on_mujoco():
    sim = Simulator(ROBOT, plant="mujoco")
    sc = load_scenario("peg-in-hole")
    a = run_scenario(sc, "preset", 3, simulator=sim)
    b = run_scenario(sc, "preset", 3, simulator=sim)
    np.testing.assert_array_equal(a.series["e"], b.series["e"])


def test_bad_plant_inputs_are_typed_errors(monkeypatch):
    with pytest.raises(UnknownPlantError, match="available plants: casadi, mujoco"):
        Simulator(ROBOT, plant="gazebo")
    err = pickle.loads(pickle.dumps(UnknownPlantError("gazebo", PLANTS)))
    assert "casadi, mujoco" in str(err)
    with pytest.raises(ConfigurationError, match="whole number of MuJoCo steps"):
        MujocoPlant(
            ROBOT, PLAT, ServoParameters(), FlightControllerGains(), 0.0105, MujocoSettings()
        )
    with pytest.raises(ConfigurationError, match="summing to 1"):
        ArmMassSplit(0.5, 0.5, 0.5)
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "mujoco" else real(name, *a)
    )
    with pytest.raises(PlantNotInstalledError, match=r"pip install 'casadi-am\[mujoco\]'"):
        require_plant("mujoco")
    with pytest.raises(PlantNotInstalledError):
        make_plant("mujoco", ROBOT, PLAT, ServoParameters(), FlightControllerGains(), 0.01, 5)


def test_mass_split_sets_the_links_masses(plant):
    m = plant.model
    moving = sum(m.body_mass[i] for i in range(m.nbody) if m.body(i).name not in ("world", "base"))
    assert moving == pytest.approx(PLAT.arm_moving_mass, rel=1e-12)
    assert m.body("base").mass[0] == pytest.approx(PLAT.quad_mass + PLAT.arm_base_mass)
    assert m.body("effector").mass[0] == pytest.approx(0.40 * PLAT.arm_moving_mass)


def test_simulate_cli_on_mujoco(capsys):
    assert main(["simulate", "--plant", "mujoco", "--scenario", "peg-in-hole", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["plant"] == "mujoco" and data["envelope_violation_steps"] == 0


def test_unknown_plant_on_the_cli_lists_the_plants(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "--plant", "gazebo"])
    assert exc.value.code == 2
    assert "casadi" in capsys.readouterr().err


def test_the_grasp_and_carry_mission_keeps_its_promise_on_mujoco():
    """The preset method's mission on MuJoCo: the carry flies on from the grasp's final
    MuJoCo state (positions, velocities, motors, the flight controller's integrators), with
    the 0.3 kg object on the effector body, and both legs stay inside their envelopes."""
    sim = Simulator(plant="mujoco")
    mission = run_grasp_and_carry("aerial-grasping", "preset", 0, simulator=sim)
    end = sim.plant.outputs(mission.grasp.final_state)
    np.testing.assert_array_equal(mission.carry.series["p_E"][0], end.p_E)
    assert mission.inside and mission.carry.metrics.convergence_time_s is not None


@pytest.fixture(scope="module")
def two_plant_report(tmp_path_factory):
    """``reproduce`` on both plants, MuJoCo first, once for the tests below (a minute)."""
    from casadi_am.studies.reproduce import reproduce

    out = tmp_path_factory.mktemp("reproduce")
    # One preset time: the sweep is not what these tests look at.
    return out, reproduce(
        out,
        runs=1,
        peg_trials=1,
        jobs=1,
        plants=("mujoco", "casadi"),
        sweep=(5.0,),
        pareto_seeds=0,  # the Pareto study's own test is tests/test_pareto.py
    )


@pytest.mark.xdist_group("reproduce")  # one worker builds the fixture for both
def test_reproduce_on_two_plants_reports_them_side_by_side(two_plant_report):
    out, result = two_plant_report
    assert result["plant"] == "mujoco" and set(result["plants"]) == {"mujoco", "casadi"}
    report = (out / "report.md").read_text()
    assert "on the `mujoco` plant" in report
    section = report.split("## The same experiments on each plant")[1]
    for exp in ("static point", "aerial grasping", "peg-in-hole"):
        for p in ("casadi", "mujoco"):
            assert any(
                line.startswith(f"| {exp} |") and f"| {p} |" in line
                for line in section.splitlines()
            )
    assert "peak base deviation" in section
    saved = json.loads((out / "reproduce.json").read_text())
    assert set(saved["arm_step"]) == {"mujoco", "casadi"}
    carry = report.split("## Beyond the paper: grasp and carry")[1].split("\n## ")[0]
    for p in ("casadi", "mujoco"):
        assert all(f"| {p} | {m} |" in carry for m in ("preset", "clik", "mpc"))
        assert f"carry_{p}.png" in carry and (out / f"carry_{p}.png").is_file()
        assert set(saved["plants"][p]["carry"]["methods"]) == {"preset", "clik", "mpc"}


@pytest.mark.xdist_group("reproduce")
def test_reproduce_on_one_plant_has_no_cross_plant_table(two_plant_report):
    """The report of the same study on MuJoCo alone (the result ``reproduce`` returns for one
    plant: the main plant's sections, one entry under ``plants``, no arm-step table)."""
    from casadi_am.studies.reproduce import render

    out, result = two_plant_report
    alone = {**result, "plants": {"mujoco": result["plants"]["mujoco"]}, "arm_step": {}}
    report = render(alone, [p.name for p in out.glob("*.png")])
    assert "on the `mujoco` plant" in report
    assert "The same experiments on each plant" not in report


def test_bench_plant_cli(capsys):
    argv = ["bench-plant", "--scenarios", "peg-in-hole", "--repeats", "1", "--json", "-"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert {r["plant"] for r in data["runs"]} == set(PLANTS)
    assert all(r["realtime_factor_median"] > 0 for r in data["runs"])
    assert {a["plant"] for a in data["arm_step"]} == set(PLANTS)


def test_offscreen_render_of_a_run(tmp_path):
    """MuJoCo's renderer (EGL) draws a recorded run: one frame per 1/fps s, not blank, and
    the vehicle moves between the first and the last frame."""
    from dataclasses import replace

    from PIL import Image

    from casadi_am.sim.mujoco_render import render_run

    res = run_scenario(load_scenario("peg-in-hole"), "preset", 0)
    short = replace(res, series={k: v[:200] for k, v in res.series.items()})
    calls = []
    path = render_run(
        short, tmp_path / "run.gif", fps=10, size=(120, 160), progress=lambda i, n: calls.append(i)
    )
    assert calls == list(range(1, 21))
    with Image.open(path) as im:
        assert im.n_frames == 20
        frames = []
        for i in (0, im.n_frames - 1):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB"), dtype=float))
    assert frames[0].shape == (120, 160, 3)
    assert frames[0].mean() > 5.0  # something was drawn
    assert np.abs(frames[0] - frames[1]).mean() > 0.5  # and it moved
    # The ground fills the lower half of the view (the camera looks down onto it).
    lower = frames[0][80:]
    assert lower.std(axis=(0, 1)).max() < 40 and 100 < lower.mean() < 200


def test_render_needs_a_gif(tmp_path, capsys):
    assert main(["simulate", "--render", str(tmp_path / "run.mp4")]) == 2
    assert "is written as .gif" in capsys.readouterr().err
