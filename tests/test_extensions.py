"""Each kind of extension is one class (or function) and one registration line, and then
reachable from the command line like a built-in one (CONTRIBUTING.md, "Adding an extension").

Each registration here goes through ``monkeypatch`` so that it is undone after the test; in a
user's code it is the plain call named in each test's docstring.
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from casadi_am import ConfigurationError
from casadi_am.backends import registry as backends
from casadi_am.backends.daqp_backend import DaqpBackend
from casadi_am.cli import main
from casadi_am.codegen import CodegenOptions, build, generate, max_difference, random_inputs
from casadi_am.codegen.check import run_compiled
from casadi_am.controllers import registry as controllers
from casadi_am.controllers.clik import ClikController
from casadi_am.native.targets import TARGETS, CodegenTarget
from casadi_am.sim import disturbances, plants
from casadi_am.sim.casadi_plant import CasadiPlant
from casadi_am.sim.disturbances import Disturbance
from casadi_am.sim.plants import PlantSpec
from casadi_am.sim.sensors import Wind
from casadi_am.tracking.gains import TrackingGains

RUN_NUMBERS = ("mean_error_m", "terminal_error_m", "worst_envelope_ratio", "final_error_m")


def _simulate(tmp_path, *args):
    out = tmp_path / "run.json"
    assert main(["simulate", "--scenario", "peg-in-hole", *args, "--json", str(out)]) == 0
    return json.loads(out.read_text())


def _numbers(summary):
    return {k: summary[k] for k in RUN_NUMBERS}


class RenamedDaqp(DaqpBackend):
    """DAQP under a name of its own."""

    name = "renamed-daqp"


def test_a_backend_is_a_class_and_one_line(tmp_path, monkeypatch):
    """``casadi_am.backends.registry.register(RenamedDaqp)``."""
    monkeypatch.setitem(backends._REGISTRY, RenamedDaqp.name, RenamedDaqp)
    assert RenamedDaqp.name in backends.available_backends()
    ours = _simulate(tmp_path, "--backend", "renamed-daqp")
    ref = _simulate(tmp_path, "--backend", "daqp")
    assert _numbers(ours) == _numbers(ref)  # the same solver: the same run


class GentleClik(ClikController):
    """CLIK at a quarter of its tuned gain."""

    name = "gentle-clik"


def _gentle(allocator, _gains, _options):
    return GentleClik(allocator, Kp=0.5)


def test_a_controller_is_a_class_and_one_line(tmp_path, monkeypatch):
    """``casadi_am.register_controller("gentle-clik", _gentle)``."""
    monkeypatch.setitem(controllers._FACTORIES, "gentle-clik", _gentle)
    gentle = _simulate(tmp_path, "--method", "gentle-clik")
    clik = _simulate(tmp_path, "--method", "clik")
    assert gentle["method"] == "gentle-clik"
    # Lower gain, slower approach: a larger mean error than the tuned CLIK's.
    assert gentle["mean_error_m"] > clik["mean_error_m"]


class CountingPlant(CasadiPlant):
    """The CasADi plant, counting its periods."""

    name = "counting"
    periods = 0

    def step(self, x, u):
        CountingPlant.periods += 1
        return super().step(x, u)


def _counting(robot, platform, servo, gains, dt, substeps, compiled):
    return CountingPlant(robot, platform, servo, gains, dt, substeps, compiled=compiled)


def test_a_plant_is_a_class_and_one_line(tmp_path, monkeypatch):
    """``casadi_am.sim.plants.register_plant(PlantSpec("counting", _counting, ...))``."""
    spec = PlantSpec("counting", _counting, "the CasADi plant, counting its periods.")
    monkeypatch.setitem(plants.PLANTS, spec.name, spec)
    CountingPlant.periods = 0
    ours = _simulate(tmp_path, "--plant", "counting")
    ref = _simulate(tmp_path)
    assert ours["plant"] == "counting"
    assert CountingPlant.periods == round(ours["sim_time_s"] / 0.01)
    assert _numbers(ours) == _numbers(ref)  # the same physics: the same run


def _crosswind(s, v):
    return replace(s, wind=Wind((s.wind.mean[0], v, s.wind.mean[2]), s.wind.gust_std))


def test_a_disturbance_is_one_entry(tmp_path, monkeypatch):
    """``DISTURBANCES["crosswind"] = Disturbance(...)`` in casadi_am.sim.disturbances."""
    entry = Disturbance("steady wind along y", "m/s", (0.0, 2.0), _crosswind)
    monkeypatch.setitem(disturbances.DISTURBANCES, "crosswind", entry)
    out = tmp_path / "grid.json"
    argv = ["robustness", "--scenario", "peg-in-hole", "--x", "crosswind", "--y", "noise", "1"]
    argv += ["--methods", "preset", "--runs", "1", "--jobs", "1", "--json", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert data["x"] == {"name": "crosswind", "values": [0.0, 2.0], "unit": "m/s"}
    terminal = [c["terminal_median_m"] for c in data["cells"] if c["method"] == "preset"]
    assert len(terminal) == 2 and np.all(np.isfinite(terminal))
    assert terminal[0] != terminal[1]  # the wind reached the plant


def _eager_controller(options, robot, limits, weights, gains):
    """The controller's step with twice the tracking gains, under the target's name."""
    eager = TrackingGains(Lambda=2 * gains.Lambda, K=2 * gains.K, delta_E=gains.delta_E)
    return TARGETS["controller"].build(options, robot, limits, weights, eager)


def test_a_codegen_target_is_one_spec_and_one_line(tmp_path, monkeypatch, capsys):
    """``casadi_am.native.targets.register_target(CodegenTarget("eager", ...))``: generated,
    built and checked against its model from the command line (on random inputs alone: it
    has no closed-loop entry)."""
    spec = CodegenTarget("eager", "the controller, twice the gains", _eager_controller)
    monkeypatch.setitem(TARGETS, spec.name, spec)
    out = tmp_path / "gen"
    argv = ["codegen", "--target", "eager", "--solver", "qrqp", "--out", str(out)]
    assert main([*argv, "--compile", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["target"] == "eager" and (out / "libcam_eager.so").exists()
    gen = generate(tmp_path / "again", CodegenOptions("eager", "qrqp"))
    build(gen)
    assert max_difference(gen, random_inputs(gen, 30)) <= 1e-9
    plain = generate(tmp_path / "plain", CodegenOptions("controller", "qrqp"))
    build(plain)
    args = random_inputs(plain, 20)
    i = gen.function.name_out().index("pdot_Ed")
    ours, theirs = (np.array([o[i] for o in run_compiled(g, args)]) for g in (gen, plain))
    assert np.max(np.abs(ours - theirs)) > 1e-3  # the other gains reached the C step
    with pytest.raises(ConfigurationError, match="C identifier"):
        CodegenTarget("eager-controller", "", _eager_controller)


def test_the_documented_own_controller_runs_as_written(monkeypatch, capsys):
    """docs/scenarios.md's example, executed verbatim: a controller of one's own, registered
    in one call, flown by run_scenario."""
    import re
    from pathlib import Path

    page = (Path(__file__).parents[1] / "docs" / "scenarios.md").read_text()
    code = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    monkeypatch.setattr(controllers, "_FACTORIES", dict(controllers._FACTORIES))
    exec(compile(code, "docs/scenarios.md", "exec"), {})
    printed = capsys.readouterr().out
    error = float(printed.split()[0])
    assert 0.01 < error < 0.5 and "crashed: False" in printed
    assert "proportional" in controllers._FACTORIES
