"""The compiled path: generated C that gives the Python path's numbers, faster."""

import os
import warnings
from dataclasses import replace

import numpy as np
import pytest

from casadi_am import ConfigurationError
from casadi_am.compiled import compile_functions
from casadi_am.sim import Simulator, load_scenario
from casadi_am.sim.runner import default_robot, run_scenario
from casadi_am.sim.sensors import SensorNoise, Wind
from casadi_am.sim.simulator import SimulationSettings

# The two paths evaluate the same expressions; the compiled one in C (other rounding), with
# the same QP solver (DAQP). Over a whole closed-loop run they agree to 1e-12 m; the bound
# leaves room for a compiler's other rounding, far below any physical effect.
TOLERANCE = 1e-9

DISTURBED = SimulationSettings(
    wind=Wind((2.0, 0.0, 0.0), 0.5), noise=SensorNoise().scaled(3.0), payload=0.1, latency=2
)


@pytest.fixture(scope="module")
def sims():
    return Simulator(default_robot()), Simulator(default_robot(), compiled=True)


@pytest.mark.parametrize(
    ("scenario", "method", "settings"),
    [
        ("static-point", "preset", None),
        ("peg-in-hole", "preset", DISTURBED),
        # CLIK's derivative term (aerial grasping ships Kd = 0.3) undisturbed, and CLIK under
        # the disturbances on static point. Not aerial grasping disturbed: there its gains keep
        # the arm at its box in 90 % of the periods, and the clamp's switching grows the two
        # paths' 1e-12 round-off difference to 2e-8 m over 15 s (measured), which is the
        # dynamics amplifying rounding, not a difference of the code paths.
        ("aerial-grasping", "clik", None),
        ("static-point", "clik", DISTURBED),
        ("static-point", "mpc", None),
        ("peg-in-hole", "mpc", DISTURBED),
    ],
)
def test_compiled_path_gives_the_python_numbers(sims, scenario, method, settings):
    py, cc = sims
    if settings is not None:
        py, cc = py.with_settings(settings), cc.with_settings(settings)
    sc = load_scenario(scenario)
    if method == "mpc":
        # The Python MPC is the slow side (a QP per period); the two paths agree period by
        # period, so the move to t_p and the terminal window's start (t_p + 2 s) show it as
        # well as the whole hold would.
        sc = replace(sc, duration=sc.task().t_p + 2.0)
    a = run_scenario(sc, method, 7, simulator=py)
    if method == "mpc":  # the compiled loop around the Python MPC's own QP solve
        b = cc.run_compiled(_python_qp_mpc(cc, sc), sc.task(), sc.start, sc.duration, seed=7)
    else:
        b = run_scenario(sc, method, 7, simulator=cc, compiled=True)
    _assert_same_run(a, b, dict.fromkeys(SERIES, TOLERANCE))


def test_compiled_path_gives_the_python_numbers_with_the_observer(sims):
    """The law's observer of ``Delta`` is part of the compiled loop's law state: the same
    estimate, the same compensated command, the same run (disturbed, peg-in-hole)."""
    py, cc = (s.with_settings(DISTURBED) for s in sims)
    sc = load_scenario("peg-in-hole")
    sc = replace(sc, gains=replace(sc.gains, observer_bandwidth=1.0))
    a = run_scenario(sc, "preset", 7, simulator=py)
    b = run_scenario(sc, "preset", 7, simulator=cc, compiled=True)
    assert np.max(np.abs(a.series["delta_hat"])) > 1e-3  # the observer at work
    _assert_same_run(a, b, dict.fromkeys(SERIES, TOLERANCE))
    got, want = b.metrics.max_delta_error_norm, a.metrics.max_delta_error_norm
    assert got == pytest.approx(want, abs=TOLERANCE)


def test_compiled_path_gives_the_python_numbers_with_the_anchors_share(sims):
    """The anchor's share (``TrackingGains.anchor_unwind``) is taken from the integral after
    the compiled period's allocation as after the Python controller's: the same run, and not
    the run without it (static point, 0.3 kg unmodelled: the base falls past its band)."""
    settings = SimulationSettings(payload=0.3)
    py, cc = (s.with_settings(settings) for s in sims)
    sc = load_scenario("static-point")
    sc = replace(sc, duration=6.0, gains=replace(sc.gains, anchor_unwind=[0.5, 0.5, 0.8]))
    a = run_scenario(sc, "preset", 7, simulator=py)
    b = run_scenario(sc, "preset", 7, simulator=cc, compiled=True)
    _assert_same_run(a, b, dict.fromkeys(SERIES, TOLERANCE))
    off = run_scenario(replace(sc, gains=replace(sc.gains, anchor_unwind=0.0)), "preset", 7,
                       simulator=cc, compiled=True)  # fmt: skip
    assert np.max(np.abs(off.series["e"] - b.series["e"])) > 1e-3  # the share at work


def _python_qp_mpc(sim, sc):
    """The MPC on the Python DAQP backend, for ``sim`` (as run_scenario builds it, which on
    the compiled path takes the generated step instead)."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.allocation.mpc_qp import MpcSettings
    from casadi_am.controllers.mpc import MpcController

    al = ReferenceAllocator(sim.robot, sim.limits, dt=sim.settings.dt, centric=sc.centric)
    return MpcController(al, MpcSettings(**sc.methods["mpc"]))


SERIES = ("e", "p_B_d", "q_d", "delta", "pdot_Ed", "delta_hat")
"""The series two runs are compared on (positions [m], joint angles [rad], velocities
[m/s])."""


def _assert_same_run(a, b, tolerances, clamps=True):
    """Runs ``a`` and ``b`` agree in each series of :data:`SERIES` to its tolerance, in their
    metrics to the error's, and in their counts exactly (the clamps' too with ``clamps``)."""
    for key in SERIES:
        np.testing.assert_allclose(b.series[key], a.series[key], atol=tolerances[key], rtol=0)
    tolerance, rate_tolerance = tolerances["e"], tolerances["delta"]
    ma, mb = a.metrics, b.metrics
    assert mb.envelope_violation_steps == ma.envelope_violation_steps
    assert mb.convergence_time_s == ma.convergence_time_s
    assert mb.fallbacks == ma.fallbacks and (mb.clamps == ma.clamps or not clamps)
    assert mb.terminal_error_m == pytest.approx(ma.terminal_error_m, abs=tolerance)
    if a.delta_summary is not None and b.delta_summary is not None:
        got = b.delta_summary["total"]["mean_m_s"]
        assert got == pytest.approx(a.delta_summary["total"]["mean_m_s"], abs=rate_tolerance)


def test_compiled_path_runs_the_mpc_as_its_generated_step(sims, monkeypatch):
    """On the compiled path run_scenario takes the MPC's generated C step (``c-daqp``: no
    Python QP solve), which solves its least-distance form where the Python MPC solves the
    dense QP: the same MPC to the solver's tolerance (1e-6). Where the active set changes the
    two solvers' answers differ by more than the tolerance in velocity (both within it of
    feasibility): measured on static point, 3.5e-7 m in the error and 2.1e-7 m in the base
    reference, 3.4e-6 rad in the joints, 4.5e-5 m/s in the commanded velocity; the bounds
    are those rounded up to a power of ten, with the counts (fallbacks, violations) equal."""
    from casadi_am.allocation.mpc_qp import MpcSettings
    from casadi_am.controllers.mpc import MpcController

    py, cc = sims
    sc = load_scenario("static-point")
    sc = replace(sc, duration=sc.task().t_p + 2.0)
    a = run_scenario(sc, "mpc", 7, simulator=py)

    def refuse(*args, **kwargs):
        raise AssertionError("the compiled path solved the MPC's QP in Python")

    monkeypatch.setattr(MpcController, "solve", refuse)
    b = run_scenario(sc, "mpc", 7, simulator=cc, compiled=True)
    tol = MpcSettings().tolerance
    _assert_same_run(
        a,
        b,
        {"e": tol, "p_B_d": tol, "q_d": 10 * tol, "delta": 100 * tol, "pdot_Ed": 100 * tol}
        | {"delta_hat": 0.0},
    )


def test_compiled_path_runs_no_python_control_step(sims, monkeypatch):
    """The compiled run of the preset method is compiled: the Python controller's step is never
    called (its speed is bench-sim's to measure, not a unit test's)."""
    from casadi_am.controllers.allocated import AllocatedController

    _, cc = sims

    def refuse(*args, **kwargs):
        raise AssertionError("the compiled loop called the Python control step")

    monkeypatch.setattr(AllocatedController, "step", refuse)
    res = run_scenario(load_scenario("peg-in-hole"), "preset", 0, simulator=cc, compiled=True)
    assert res.metrics.envelope_violation_steps == 0


def test_compiled_loop_refuses_what_it_cannot_run(sims):
    """CLIK on another backend than the loop's DAQP runs in Python; the MuJoCo plant has no
    compiled path."""
    _, cc = sims
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.controllers.registry import make_controller

    sc = load_scenario("static-point")
    al = ReferenceAllocator(cc.robot, cc.limits, dt=0.01, backend="osqp")
    clik = make_controller("clik", al, sc.gains, sc.methods.get("clik"))
    with pytest.raises(ConfigurationError, match="runs in Python"):
        cc.run_compiled(clik, sc.task(), sc.start, 1.0)
    with pytest.raises(ConfigurationError, match="casadi plant"):
        Simulator(default_robot(), plant="mujoco", compiled=True)


def test_disturbance_settings_are_validated():
    with pytest.raises(ConfigurationError, match="payload"):
        SimulationSettings(payload=-0.1)
    with pytest.raises(ConfigurationError, match="latency"):
        SimulationSettings(latency=1.5)
    with pytest.raises(ConfigurationError, match="noise factor"):
        SensorNoise().scaled(-1.0)
    with pytest.raises(ConfigurationError, match="plant is built"):
        Simulator(default_robot()).with_settings(SimulationSettings(dt=0.02))


def test_latency_delays_what_the_controller_sees(sims):
    """With a latency of L periods the controller's measurement of the effector is the
    plant's of L periods earlier (up to the 0.1 mm position noise); its clock is not late."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.controllers.registry import make_controller

    py, _ = sims
    sim = py.with_settings(SimulationSettings(latency=3))
    sc = load_scenario("static-point")
    ctrl = make_controller("preset", ReferenceAllocator(sim.robot, sim.limits), sc.gains)
    seen = []
    res = sim.run(ctrl, sc.task(), sc.start, 2.0, on_step=lambda m, c: seen.append(m))
    p_E = res.series["p_E"]
    measured = np.array([m.p_E for m in seen])
    assert np.allclose([m.t for m in seen], res.series["t"])
    np.testing.assert_allclose(measured[3:], p_E[:-3], atol=1e-3)
    assert np.abs(measured[3:] - p_E[3:]).max() > 5e-3  # and it is not the current one


def test_payload_is_carried_and_unknown_to_the_flight_controller(sims):
    """A payload the flight controller does not know: the vehicle still hovers (its
    integrator holds the weight) and the error grows with the mass."""
    py, _ = sims
    sc = load_scenario("static-point")
    worst = [
        run_scenario(
            sc, "preset", 0, simulator=py.with_settings(SimulationSettings(payload=m))
        ).metrics.worst_envelope_ratio
        for m in (0.0, 0.3)
    ]
    assert worst[1] > worst[0]


def test_compile_cache_is_reused(tmp_path, monkeypatch):
    import casadi as ca

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    fn = ca.Function("twice", [x], [2 * x])
    built = compile_functions("cam_test", [fn])["twice"]
    assert np.allclose(np.asarray(built([1.0, 2.0])).ravel(), [2.0, 4.0])
    (lib,) = tmp_path.glob("cam_test_*/libcam_test.so")
    stamp = lib.stat().st_mtime_ns
    compile_functions("cam_test", [fn])
    assert lib.stat().st_mtime_ns == stamp  # found, not rebuilt
    fn2 = ca.Function("twice", [x], [3 * x])
    compile_functions("cam_test", [fn2])
    assert len(list(tmp_path.glob("cam_test_*"))) == 2  # another source, another library
    assert os.access(lib, os.R_OK)


def test_a_library_calls_another_librarys_functions_instead_of_generating_them(
    tmp_path, monkeypatch
):
    """What the compiled loops do with the plant: call its compiled Functions and link its
    library, whose path is part of the caller's cache key."""
    import subprocess

    import casadi as ca

    from casadi_am.compiled import compile_library

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    inner_lib = compile_library("cam_inner", [ca.Function("inner", [x], [ca.sin(x) * 7.0])])
    inner = ca.external("inner", str(inner_lib))
    y = ca.MX.sym("y", 2)
    outer = ca.Function("outer", [y], [inner(y) + 1.0])
    built = compile_functions("cam_outer", [outer], needs=(inner_lib,))["outer"]
    v = np.array([0.3, -1.2])
    assert np.array_equal(np.asarray(built(v)).ravel(), np.sin(v) * 7.0 + 1.0)
    (entry,) = tmp_path.glob("cam_outer_*")
    assert "sin(" not in (entry / "cam_outer.c").read_text()  # inner's body is not generated
    dyn = subprocess.run(
        ["readelf", "-d", str(entry / "libcam_outer.so")], capture_output=True, text=True
    ).stdout
    assert "libcam_inner.so" in dyn and str(inner_lib.parent) in dyn  # linked, with its path
    # Without the library it calls, the build fails with a message (it used to link, and
    # loading it ended the process with the dynamic loader's exit code 127).
    with pytest.raises(
        ConfigurationError, match=r"(?s)compiling cam_outer failed.*reference to .inner"
    ):
        compile_library("cam_outer", [outer])


def test_bench_sim_runs_the_generated_mpc_against_the_python_mpc(tmp_path):
    """``bench-sim --generated-mpc``: the MPC row's compiled path is the generated C step in
    the compiled loop, its Python path the Python MPC; the two error series agree to the
    solvers' tolerances (the C step at 1e-10, the Python MPC at 1e-6). (The static point with
    a 6-stage horizon: its step builds in seconds, the scenario's stages take longer.)"""
    import re
    from importlib import resources

    from casadi_am.bench.sim import bench_sim

    text = resources.files("casadi_am.scenarios").joinpath("static-point.toml").read_text()
    head, table = text.split("[methods.mpc]", 1)
    table, n = re.subn(r"horizon = \d+", "horizon = 6", table, count=1)
    assert n == 1
    short = tmp_path / "static-point-n6.toml"
    short.write_text(head + "[methods.mpc]" + table)
    (row,) = bench_sim([str(short)], ["mpc"], repeats=1, generated_mpc="daqp")
    assert row["compiled_backend"] == "c-daqp" and row["method"] == "mpc"
    assert row["compiled_rtf"] > 0 and row["python_rtf"] > 0
    assert row["max_error_difference_m"] < 1e-4
    (plain,) = bench_sim(["static-point"], ["preset"], repeats=1, generated_mpc="daqp")
    assert plain["compiled_backend"] == "daqp"


_COMPILE_ONE = """
import sys
import casadi as ca
import numpy as np
import casadi_am.compiled as cc
from casadi_am.compiled import compile_functions

build = cc._build_entry
cc._build_entry = lambda *a: (print("built", flush=True), build(*a))[1]
x = ca.SX.sym("x", 40)
y = x
for k in range(100):  # a source that takes gcc a moment: the processes overlap
    y = ca.sin(y) * ca.cos(x) + k * 1e-3
fn = ca.Function("busy", [x], [ca.sum1(y)])
got = float(compile_functions("cam_race", [fn])["busy"](np.ones(40)))
ref = float(fn(np.ones(40)))
sys.exit(0 if got == ref else 3)
"""


def test_concurrent_first_compiles_of_one_configuration_all_succeed(tmp_path):
    """Six processes compile the same new configuration into one empty cache at once (a
    process pool on a new scenario, nodes sharing ``$CASADI_AM_CACHE``): every one succeeds,
    one of them compiles (the others wait on the entry's lock and use its library), one
    complete entry is left, and a later run uses it."""
    import subprocess
    import sys

    env = {**os.environ, "CASADI_AM_CACHE": str(tmp_path)}
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _COMPILE_ONE],
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
        )
        for _ in range(6)
    ]
    outs, errors = zip(*(p.communicate(timeout=600) for p in procs), strict=True)
    assert [p.returncode for p in procs] == [0] * 6, [e.decode() for e in errors]
    assert sum(o.count(b"built") for o in outs) == 1
    entries = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    assert len(entries) == 1 and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
    (lib,) = entries[0].glob("libcam_race.so")
    mtime = lib.stat().st_mtime_ns
    again = subprocess.run([sys.executable, "-c", _COMPILE_ONE], env=env, capture_output=True)
    assert again.returncode == 0 and b"Warning" not in again.stderr, again.stderr
    assert lib.stat().st_mtime_ns == mtime  # used, not rebuilt


@pytest.mark.parametrize("damage", ["truncated", "empty", "missing manifest"])
def test_a_damaged_library_is_rebuilt_with_one_warning(tmp_path, monkeypatch, damage):
    """A truncated library would kill the process that loads it (SIGBUS), an empty one raise
    from ``dlopen``: each is found by its checksum before it is loaded, and rebuilt."""
    import casadi as ca

    from casadi_am.exceptions import CacheWarning

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path))
    x = ca.SX.sym("x", 2)
    fn = ca.Function("twice", [x], [2 * x])
    compile_functions("cam_damage", [fn])
    (lib,) = tmp_path.glob("cam_damage_*/libcam_damage.so")
    if damage == "missing manifest":
        (lib.parent / "manifest.json").unlink()
    else:
        size = lib.stat().st_size
        with lib.open("r+b") as f:
            f.truncate(size // 2 if damage == "truncated" else 0)
    with pytest.warns(CacheWarning, match="damaged") as record:
        built = compile_functions("cam_damage", [fn])["twice"]
    assert len(record) == 1
    assert np.allclose(np.asarray(built([1.0, 2.0])).ravel(), [2.0, 4.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compile_functions("cam_damage", [fn])  # intact now: no warning


def test_an_unwritable_cache_falls_back_to_a_private_one(monkeypatch):
    """A cache folder that cannot be written (here under /sys, which refuses even root) gives
    way to a private temporary cache, with one warning naming both folders."""
    import casadi as ca

    import casadi_am.compiled as compiled
    from casadi_am.exceptions import CacheWarning

    monkeypatch.setenv("CASADI_AM_CACHE", "/sys/casadi-am-cache")
    monkeypatch.setattr(compiled, "_private", None)
    x = ca.SX.sym("x", 2)
    fn = ca.Function("twice", [x], [2 * x])
    with pytest.warns(CacheWarning, match="/sys/casadi-am-cache cannot be written") as record:
        built = compile_functions("cam_readonly", [fn])["twice"]
    assert len(record) == 1
    assert np.allclose(np.asarray(built([1.0, 2.0])).ravel(), [2.0, 4.0])
    private = compiled.cache_dir()
    assert str(private) != "/sys/casadi-am-cache" and any(private.glob("cam_readonly_*"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        compile_functions("cam_readonly", [fn])  # found in the private cache


def test_an_entry_builds_whatever_its_private_folders_random_name(tmp_path, monkeypatch):
    """CasADi refuses to generate "<name>.c" into a folder whose path contains "<name>.c":
    the private build folder's random part (here forced to start with "c") must not make the
    entry's name into that."""
    import tempfile

    import casadi as ca

    from casadi_am.compiled import cache_entry

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path))
    monkeypatch.setattr(tempfile, "_get_candidate_names", lambda: iter(["c0vouzzd", "c1abcdef"]))
    x = ca.SX.sym("x")
    name = "cam_random_name"

    def build(folder):
        cg = ca.CodeGenerator(f"{name}.c")
        cg.add(ca.Function("f", [x], [x]))
        cg.generate(str(folder) + os.sep)

    assert (cache_entry(name, build, (f"{name}.c",)) / f"{name}.c").is_file()


@pytest.mark.parametrize(
    ("scenario", "settings"), [("static-point", None), ("peg-in-hole", DISTURBED)]
)
def test_generated_mpc_periods_in_c_give_the_python_loops_numbers(sims, scenario, settings):
    """The generated MPC's periods run in C (measurement, C step, plant:
    :mod:`casadi_am.sim.mpc_periods`) give the Python loop's run of the same controller to
    rounding, with disturbances and latency too. Not the clamp count and the Delta
    decomposition: the compiled loop's reference update reports the arm box's plan and clamps,
    the Python loop's generated controller cannot (its step outputs no unclipped reference;
    the module documents it), so only the compiled run has a decomposition."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.allocation.mpc_qp import MpcSettings
    from casadi_am.controllers.mpc_generated import GeneratedMpcController

    py, cc = sims
    if settings is not None:
        py, cc = py.with_settings(settings), cc.with_settings(settings)
    sc = load_scenario(scenario)
    sc = replace(sc, duration=sc.task().t_p + 2.0)

    def controller(sim):
        al = ReferenceAllocator(sim.robot, sim.limits, dt=sim.settings.dt, centric=sc.centric)
        options = {**sc.methods["mpc"], "backend": "c-daqp"}
        return GeneratedMpcController(al, MpcSettings(**options))

    a = py.run(controller(py), sc.task(), sc.start, sc.duration, seed=5)
    b = cc.run_compiled(controller(cc), sc.task(), sc.start, sc.duration, seed=5)
    _assert_same_run(a, b, dict.fromkeys(SERIES, TOLERANCE), clamps=False)
    assert b.metrics.clamps > 0 or scenario != "static-point"  # 49 on static point
    assert a.delta_summary is None and b.delta_summary is not None
