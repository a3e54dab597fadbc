import json
import sys

import casadi as ca
import numpy as np
import pytest

from casadi_am.codegen import CodegenOptions, OutputNotEmptyError, build, check, generate, load
from casadi_am.codegen.check import compare, max_difference, random_inputs, run_compiled
from casadi_am.exceptions import ConfigurationError
from casadi_am.native.steps import STATUS_BAD_INPUT, STATUS_FALLBACK, STATUS_OK

from .factories import MCU

# The module's folders are built once (module fixtures), so its tests run on one worker of
# the parallel suite (pytest-xdist's loadgroup), not twice on two.
pytestmark = pytest.mark.xdist_group("codegen")


@pytest.fixture(scope="module")
def qrqp_allocator(tmp_path_factory):
    gen = generate(tmp_path_factory.mktemp("alloc"), CodegenOptions("allocator", "qrqp"))
    build(gen)
    return gen


def test_folder_is_self_contained_and_stamped(qrqp_allocator):
    folder = qrqp_allocator.folder
    for name in (
        "cam_allocator_casadi.c",
        "cam_allocator_casadi.h",
        "cam_config.h",
        "cam_io.h",
        "cam_step.h",
        "cam_step.c",
        "cam_qp.h",
        "cam_qp_qrqp.h",
        "cam_qp_qrqp.c",
        "Makefile",
        "CMakeLists.txt",
        "README.md",
        "stamp.json",
        "main.c",
        "cam_bench.c",
        "cam_check.c",
        "FindCasadiQP.cmake",
        "libcam_allocator.so",
        "example",
    ):
        assert (folder / name).exists(), name
    stamp = json.loads((folder / "stamp.json").read_text())
    assert stamp["solver"] == "qrqp" and len(stamp["model_hash"]) == 64
    readme = (folder / "README.md").read_text()
    for name in ("R_B", "pdot_Ed", "sdot_prev", "s_next", "status", "m/s"):
        assert name in readme


def test_refuses_non_empty_folder_and_never_deletes(tmp_path):
    (tmp_path / "mine.txt").write_text("keep me")
    with pytest.raises(OutputNotEmptyError, match="not empty"):
        generate(tmp_path, CodegenOptions())
    generate(tmp_path, CodegenOptions(), force=True)
    assert (tmp_path / "mine.txt").read_text() == "keep me"


def test_bad_options():
    with pytest.raises(ConfigurationError, match="solver"):
        CodegenOptions(solver="gurobi")
    with pytest.raises(ConfigurationError, match="identifier"):
        CodegenOptions(prefix="1abc")


@pytest.mark.parametrize("solver", ["qrqp", "daqp", "osqp"])
def test_strict_flags_at_o0_and_o3(tmp_path, solver):
    import subprocess

    from casadi_am.native.options import casadi_root

    gen = generate(tmp_path, CodegenOptions("controller", solver))
    sources = ["cam_controller_casadi.c", "cam_step.c", f"cam_qp_{solver}.c", "main.c"]
    strict = ["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    for level in ("-O0", "-O3"):
        for src in sources:
            proc = subprocess.run(
                [*strict, level, f"-I{casadi_root() / 'include'}", "-c", src, "-o", "/dev/null"],
                cwd=gen.folder,
                capture_output=True,
                text=True,
                check=False,
            )
            assert proc.returncode == 0, (src, level, proc.stderr)


def test_allocator_check_qrqp(qrqp_allocator):
    """1000 random inputs and a recorded closed-loop run of each paper experiment, no heap
    allocation in the loop, clean under ASan/UBSan and valgrind."""
    report = check(qrqp_allocator, n_random=1000, bench_iterations=5000)
    assert report.max_abs_diff <= 1e-9
    assert max(report.max_abs_diff_closed_loop.values()) <= 1e-9
    assert set(report.max_abs_diff_closed_loop) == {
        "static-point",
        "aerial-grasping",
        "peg-in-hole",
    }
    assert report.mallocs_in_loop == 0
    # CasADi 3.8's qrqp fails on a few random problems (the model falls back there too);
    # never in closed loop.
    assert report.fallbacks["bench_closed_loop"] == 0 and report.fallbacks["compared"] <= 10
    assert report.sanitizers == "clean" and report.valgrind == "clean"
    assert report.passed
    assert report.c_step_us_median > 0 and report.python_step_us_median > 0  # timings, measured
    assert (qrqp_allocator.folder / "closed_loop_inputs.bin").stat().st_size > 0
    stamp = json.loads((qrqp_allocator.folder / "stamp.json").read_text())
    assert stamp["checks"] == {"check": "passed", "mcu": "not run"}  # ran to its end


def test_bad_input_gives_status_not_nan(qrqp_allocator):
    gen = qrqp_allocator
    args = random_inputs(gen, 2, seed=3)
    names = gen.function.name_in()
    args[1][names.index("q")] = np.array([np.nan, 0.1, 0.2])
    out = run_compiled(gen, args)
    status = gen.function.name_out().index("status")
    assert out[0][status][0] == STATUS_OK
    assert out[1][status][0] == STATUS_BAD_INPUT
    for o in out[1]:
        assert np.all(np.isfinite(o))
    s_in = args[1][names.index("s")]
    np.testing.assert_array_equal(out[1][gen.function.name_out().index("s_next")], s_in)


def test_a_non_rotation_attitude_is_a_bad_input(qrqp_allocator):
    """``R_B = 2 I`` (or any matrix further than 1e-4 from orthonormal) is refused with
    status 1 and finite outputs: the step used to solve with it and return a command up to
    0.1 m/s off."""
    gen = qrqp_allocator
    args = random_inputs(gen, 2, seed=4)
    args[1][gen.function.name_in().index("R_B")] = 2.0 * np.eye(3)
    out = run_compiled(gen, args)
    status = gen.function.name_out().index("status")
    assert out[0][status][0] == STATUS_OK and out[1][status][0] == STATUS_BAD_INPUT
    assert all(np.all(np.isfinite(o)) for o in out[1])


def test_the_calling_contract_is_kept(qrqp_allocator):
    """``cam_contract.c`` under AddressSanitizer and UBSan: a step before ``init`` or with a
    NULL workspace, input or output pointer is refused with its negative code (a NULL
    output used to crash the step), ``init`` twice leaks nothing, ``free`` twice is
    harmless."""
    import subprocess

    build(qrqp_allocator, ("sanitize",))
    run = subprocess.run(
        ["./cam_contract_asan"], cwd=qrqp_allocator.folder, capture_output=True, text=True
    )
    assert run.returncode == 0 and "contract kept" in run.stdout, run.stdout + run.stderr


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_allocator_other_solvers_match_the_model_without_allocating(tmp_path, solver):
    """DAQP: within 1e-9 of the model. OSQP (no polishing, which would allocate): within its
    stated bound, 1e-6. Both: no heap allocation in the loop, on either workload."""
    gen = generate(tmp_path, CodegenOptions("allocator", solver))
    report = check(
        gen, n_random=300, scenarios=("static-point",), bench_iterations=2000, valgrind=False
    )
    assert report.tolerance == (1e-9 if solver == "daqp" else 1e-6)
    assert report.max_abs_diff <= report.tolerance
    assert report.max_abs_diff_closed_loop["static-point"] <= report.tolerance
    assert report.mallocs_in_loop == 0 and report.sanitizers == "clean" and report.passed


def test_cmake_build_finds_the_solver_library(tmp_path):
    """The folder's CMakeLists.txt (with FindCasadiQP.cmake for DAQP) builds and runs."""
    import subprocess

    from casadi_am.native.options import casadi_root

    gen = generate(tmp_path / "src", CodegenOptions("controller", "daqp"))
    build_dir = tmp_path / "build"
    subprocess.run(
        ["cmake", "-S", str(gen.folder), "-B", str(build_dir), f"-DCASADI_ROOT={casadi_root()}"],
        check=True,
        capture_output=True,
    )
    subprocess.run(["cmake", "--build", str(build_dir)], check=True, capture_output=True)
    run = subprocess.run([str(build_dir / "example")], capture_output=True, text=True, check=True)
    assert run.stdout.startswith("status 0") and "q_d:" in run.stdout


def test_folder_builds_wherever_it_is_copied(tmp_path):
    """No path of the generating machine in the folder: copied elsewhere, ``make`` finds the
    solver library through the interpreter it is given (``PYTHON``), and says what to set
    when that interpreter has no casadi."""
    import shutil
    import subprocess

    from casadi_am.native.options import casadi_root

    gen = generate(tmp_path / "src", CodegenOptions("controller", "daqp"))
    for f in gen.folder.iterdir():
        text = f.read_text(errors="replace")
        assert str(casadi_root()) not in text and sys.prefix not in text, f.name
    copy = tmp_path / "elsewhere" / "controller"
    shutil.copytree(gen.folder, copy)
    subprocess.run(
        ["make", "-s", f"PYTHON={sys.executable}", "example"], cwd=copy, check=True, timeout=300
    )
    run = subprocess.run([str(copy / "example")], capture_output=True, text=True, check=True)
    assert run.stdout.startswith("status 0")
    bad = subprocess.run(
        ["make", "-s", "PYTHON=/bin/false", "example"], cwd=copy, capture_output=True, text=True
    )
    assert bad.returncode != 0 and "CASADI_ROOT is empty" in bad.stderr


def test_workspaces_are_independent(tmp_path):
    """Two compiled steps in one process (one workspace each) give, interleaved, what one
    gives alone: no hidden globals, even with DAQP's hot start."""
    gen = generate(tmp_path, CodegenOptions("allocator", "daqp"))
    build(gen)
    a, b, alone = load(gen), load(gen), load(gen)
    seq_a, seq_b = random_inputs(gen, 40, seed=1), random_inputs(gen, 40, seed=2)
    for x, y in zip(seq_a, seq_b, strict=True):
        out_a, out_b = a(*x), b(*y)
        for u, v in zip(out_a, alone(*x), strict=True):
            np.testing.assert_array_equal(u, v)
        assert np.all(np.isfinite(np.concatenate(out_b)))


def test_solver_failure_uses_the_documented_fallback(tmp_path):
    """With an adapter that always fails, the step reports status 2 and applies
    clip(-H^-1 g, lb, ub), as the model's fallback branch does."""
    import subprocess

    gen = generate(tmp_path, CodegenOptions("allocator", "daqp"))
    (gen.folder / "cam_qp_daqp.c").write_text(
        '#include "cam_qp_daqp.h"\n'
        "size_t cam_qp_size(void) { return sizeof(cam_qp); }\n"
        "int cam_qp_init(cam_qp *qp, int n, int m, double t) "
        "{ (void)t; qp->n = n; qp->m = m; qp->ready = 1; return 0; }\n"
        "int cam_qp_solve(cam_qp *qp, const double *H, const double *g, const double *A,\n"
        "  const double *lbA, const double *ubA, const double *lb, const double *ub,\n"
        "  double *x, double *z, double *y) { (void)qp; (void)H; (void)g; (void)A; (void)lbA;"
        " (void)ubA; (void)lb; (void)ub; (void)x; (void)z; (void)y; return 7; }\n"
        "int cam_qp_iterations(const cam_qp *qp) { (void)qp; return 0; }\n"
        "void cam_qp_free(cam_qp *qp) { (void)qp; }\n"
    )
    subprocess.run(
        ["make", "-s", f"PYTHON={sys.executable}", "cam_check"], cwd=gen.folder, check=True
    )
    args = random_inputs(gen, 20, seed=5)
    steps = gen.steps
    status = gen.function.name_out().index("status")
    for x, out in zip(args, run_compiled(gen, args), strict=True):
        assert out[status][0] == STATUS_FALLBACK
        H, g, lb, ub, bad, aux = (np.asarray(v) for v in steps.qp(*x))
        expected = steps.out(*x, lb, ub, bad, aux, steps.fallback(H, g, lb, ub), 1.0)
        for u, v in zip(out, expected, strict=True):
            np.testing.assert_allclose(u, np.ravel(np.asarray(v), order="F"), atol=1e-12)


def test_state_outside_its_box_is_resolved_not_failed(qrqp_allocator):
    """A reference state far outside its box (crossing position and velocity bounds) is
    resolved inside the step: status 0, finite outputs, speed within the limits."""
    from casadi_am.allocation.limits import Limits

    gen = qrqp_allocator
    args = random_inputs(gen, 3, seed=4)
    names = gen.function.name_in()
    for k, offset in enumerate((0.5, -0.5, 3.0)):
        args[k][names.index("s")][3 + k] += offset
    out = run_compiled(gen, args)
    sdot = gen.function.name_out().index("sdot")
    for o in out:
        assert o[gen.function.name_out().index("status")][0] == STATUS_OK
        assert np.all(np.isfinite(np.concatenate(o)))
        assert np.all(np.abs(o[sdot]) <= Limits().v_max + 1e-9)
    assert max_difference(gen, args) <= 1e-9


def test_controller_check_qrqp(tmp_path):
    gen = generate(tmp_path, CodegenOptions("controller", "qrqp"))
    report = check(
        gen, n_random=1000, scenarios=("peg-in-hole",), bench_iterations=3000, valgrind=False
    )
    assert report.max_abs_diff <= 1e-9
    assert report.max_abs_diff_closed_loop["peg-in-hole"] <= 1e-9
    assert report.mallocs_in_loop == 0 and report.passed
    assert report.c_step_us_median > 0 and report.python_step_us_median > 0  # timings, measured


def test_controller_with_the_observer_equals_its_model_and_the_python_law(tmp_path):
    """The law's observer of ``Delta`` is part of the generated step's state (``eso`` in,
    ``eso_next`` out): the C step equals its model on random inputs and in the closed loop,
    and the model's command and next observer state are the Python law's."""
    from casadi_am import Envelope, PresetTrackingLaw, PresetTrajectory, TrackingGains

    gains = TrackingGains(observer_bandwidth=1.5)
    gen = generate(tmp_path, CodegenOptions("controller", "qrqp"), gains=gains)
    report = check(gen, n_random=300, scenarios=("peg-in-hole",), bench_iterations=300,
                   valgrind=False)  # fmt: skip
    assert report.max_abs_diff <= 1e-9 and report.passed
    assert report.max_abs_diff_closed_loop["peg-in-hole"] <= 1e-9
    p_O = np.array([1.0, -1.0, -1.5])
    tr = PresetTrajectory(Envelope.design([2, 2, 1.2], 0.02, 5.0), np.array([-1.0, 1.0, -0.6]))
    law = PresetTrackingLaw(gains, 0.01, gen.limits.base_velocity)
    law.reset(tr)
    law.eso = np.array([-0.99, 1.0, -0.6, 0.02, -0.01, 0.03])  # an estimate at work
    args = dict(zip(gen.function.name_in(), random_inputs(gen, 1)[0], strict=True))
    args.update(t=np.array([0.7]), p_O=p_O, pdot_O=np.zeros(3), z_int=law.z_int.copy(),
                eso=law.eso.copy(), e0=tr.e0, b=tr.b, c=np.asarray(tr.c, dtype=float),
                decay=np.array([tr.envelope.decay]))  # fmt: skip
    args["p_E"] = p_O + tr.alpha(0.7) + 0.01
    out = gen.steps.model(*(ca.DM(args[n]) for n in gen.function.name_in()))
    got = dict(zip(gen.steps.model.name_out(), (np.array(v).ravel() for v in out), strict=True))
    st = law.step(0.7, args["p_E"], p_O)
    np.testing.assert_allclose(got["pdot_Ed"], st.pdot_Ed, rtol=0, atol=1e-13)
    np.testing.assert_allclose(got["eso_next"], law.eso, rtol=0, atol=1e-13)
    law.unwind_anchor(args["s"][:3], got["sdot"][:3], got["p_B_d"])  # the anchor's share
    np.testing.assert_allclose(got["z_int_next"], law.z_int, rtol=0, atol=1e-13)


def test_float_within_stated_bound(tmp_path):
    """Single precision: within 1e-3 of the double model wherever the C step reports success;
    where qrqp fails on the float-rounded data, the step says so (status 2, the fallback)."""
    from casadi_am.fastfn import FastFunction

    gen = generate(tmp_path, CodegenOptions("allocator", "qrqp", use_float=True))
    build(gen)
    args = random_inputs(gen, 300)
    model = FastFunction(gen.function)
    status = gen.function.name_out().index("status")
    worst, fallbacks = 0.0, 0
    for x, out in zip(args, run_compiled(gen, args), strict=True):
        if out[status][0] == STATUS_FALLBACK:
            fallbacks += 1
            continue
        for u, v in zip(model(*x), out, strict=True):
            worst = max(worst, float(np.max(np.abs(np.ravel(u, order="F") - v))))
    assert 0 < worst <= 1e-3
    assert fallbacks <= 3


def test_codegen_cli(tmp_path, capsys):
    from casadi_am.cli import main

    out = tmp_path / "gen"
    assert (
        main(
            [
                "codegen",
                "--out",
                str(out),
                "--target",
                "allocator",
                "--solver",
                "qrqp",
                "--compile",
                "--json",
                "-",
            ]
        )
        == 0
    )
    data = json.loads(capsys.readouterr().out)
    assert data["solver"] == "qrqp" and (out / "cam_bench").exists() and (out / "example").exists()
    assert data["folder"] == str(out) and data["checks"]["check"] == "not run"
    assert main(["codegen", "--out", str(out)]) == 2  # not empty, no --force


def test_an_interrupted_codegen_leaves_the_previous_folder(tmp_path, monkeypatch):
    """The folder is generated, built and checked in a staging folder and moved into --out
    when complete: a check interrupted (Ctrl-C) leaves the previous generation as it was, and
    no staging folder; the command exits 130 with one line."""
    from casadi_am.cli import codegen as codegen_command
    from casadi_am.cli import main

    out = tmp_path / "gen"
    assert main(["codegen", "--out", str(out), "--target", "allocator", "--solver", "qrqp"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def interrupted(gen, *args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(codegen_command, "check", interrupted)  # where the command calls it
    argv = ["codegen", "--out", str(out), "--solver", "daqp", "--force", "--check"]
    assert main(argv) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["gen"]


def test_python_allocator_equals_the_generated_model(qrqp_allocator):
    """The Python allocator (``allocation_qp`` and ``reference_update`` through the backend)
    and the symbolic model the C step is checked against compute the same references from
    the same recorded closed-loop inputs, measured base position included."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.codegen.closed_loop import recorded_inputs
    from casadi_am.sim.runner import default_robot

    gen = qrqp_allocator
    inputs = recorded_inputs(gen, "peg-in-hole")[::10]
    names_in, names_out = gen.function.name_in(), gen.function.name_out()
    al = ReferenceAllocator(default_robot(), dt=gen.options.dt, backend="casadi-qrqp")
    worst = 0.0
    for args in inputs:
        v = dict(zip(names_in, args, strict=True))
        al.s_d, al.sdot_prev = v["s"].copy(), v["sdot_prev"].copy()
        st = al.step(v["R_B"], v["omega"], v["q"], v["pdot_Ed"], v["p_B"])
        model = dict(zip(names_out, gen.function(*args), strict=True))
        assert float(model["status"]) == 0
        for ours, key in (
            (st.p_B_d, "p_B_d"),
            (st.p_E_D_d, "p_E_D_d"),
            (st.q_d, "q_d"),
            (st.sdot, "sdot"),
            (al.s_d, "s_next"),
        ):
            worst = max(worst, float(np.max(np.abs(ours - model[key].full().ravel()))))
    assert len(inputs) > 50
    assert worst <= 1e-9


def test_force_replaces_exactly_the_previous_generation(tmp_path):
    """``--force`` with another target and solver: the previous generation's sources and
    binaries (listed in its stamp) go, the user's own files stay."""
    (tmp_path / "notes.txt").write_text("mine")
    first = generate(tmp_path, CodegenOptions("allocator", "daqp"), force=True)
    build(first)
    assert (tmp_path / "cam_qp_daqp.c").exists() and (tmp_path / "libcam_allocator.so").exists()
    second = generate(tmp_path, CodegenOptions("controller", "qrqp"), force=True)
    names = {p.name for p in tmp_path.iterdir()}
    for stale in (
        "cam_qp_daqp.c",
        "cam_qp_daqp.h",
        "libcam_allocator.so",
        "cam_bench",
        "example",
        "cam_allocator_casadi.c",
    ):
        assert stale not in names, stale
    assert (tmp_path / "notes.txt").read_text() == "mine"
    stamp = json.loads((tmp_path / "stamp.json").read_text())
    assert set(stamp["files"]) <= names
    assert names == set(stamp["files"]) | {"notes.txt"}
    assert second.options.solver == "qrqp"


@MCU
@pytest.mark.parametrize(("target", "use_float"), [("controller", False), ("allocator", True)])
def test_step_runs_on_an_emulated_cortex_m7(tmp_path, target, use_float):
    """The qrqp step builds for a Cortex-M7 with the strict flags, runs on QEMU's MPS2-AN500
    and prints the host's outputs (float: within the float bound); no static state."""
    from casadi_am.codegen.mcu import check_mcu

    gen = generate(tmp_path, CodegenOptions(target, "qrqp", use_float=use_float))
    report = check_mcu(gen)
    assert report.passed, report
    assert report.static_data_bytes == 0
    assert 5_000 < report.code_bytes < 100_000 and 500 < report.workspace_bytes < 20_000
    # The whole image brings libm and newlib's malloc, its RAM the workspace; the stack's
    # mark and the worst step's instruction count are measured, not zero.
    assert report.code_bytes < report.image_flash_bytes < report.code_bytes + 40_000
    assert report.workspace_bytes <= report.image_ram_bytes
    assert 100 < report.stack_bytes_max < 65_536 and report.step_instructions_max > 10_000
    assert "## Measured on a Cortex-M7" in (gen.folder / "README.md").read_text()


@MCU
def test_the_mpc_step_fits_a_flight_controllers_budget(tmp_path):
    """N = 10 on the Cortex-M7 (DAQP from its sources): the whole image's RAM (static, the
    heap init takes, the stack's mark) within 128 kB and its flash within 256 kB, the data held
    once (the rows in DAQP's own workspace; measured 124.7 kB and 82.2 kB), and the outputs the
    host's."""
    from casadi_am.codegen.mcu import check_mcu

    opts = CodegenOptions("mpc", "daqp", horizon=10, solver_source="pypi")
    report = check_mcu(generate(tmp_path, opts))
    assert report.passed, report
    ram = report.image_ram_bytes + report.heap_bytes + report.stack_bytes_max
    assert ram <= 128_000 and report.image_flash_bytes <= 256_000, report
    rows = (12 * 10 - 6 + 6 * 10) * 6 * 10 * 8  # the least-distance rows, once
    assert rows < report.heap_bytes < rows + 40_000


def test_mcu_build_refuses_a_linked_solver(tmp_path):
    from casadi_am.codegen.mcu import check_mcu

    gen = generate(tmp_path, CodegenOptions("allocator", "daqp"))
    with pytest.raises(ConfigurationError, match="--solver-source pypi"):
        check_mcu(gen)
    with pytest.raises(ConfigurationError, match="cortex-m7"):
        check_mcu(gen, "cortex-a53")


MPC_PYTHON_BOUND = {"daqp": 1e-8, "osqp": 1e-6}
"""How close the generated MPC step is held to the Python MPC on the same solver: DAQP's
active set gives the exact optimum both ways; the C OSQP step stops ADMM at its tolerance
without polishing (OSQP 1.x's polish allocates) where the Python MPC's OSQP polishes."""


@pytest.fixture(scope="module", params=["daqp", "osqp"])
def mpc_folder(request, tmp_path_factory):
    from casadi_am.native.build import build as build_folder

    gen = generate(
        tmp_path_factory.mktemp(f"mpc_{request.param}"),
        CodegenOptions("mpc", request.param, horizon=6),
    )
    build_folder(gen, ("cam_check", f"lib{gen.options.name}.so"))
    return gen


def test_mpc_step_matches_its_model(mpc_folder):
    """The generated MPC step (DAQP or OSQP with rows, the unconstrained shortcut) against
    its symbolic model on random saturating inputs, to the check's bound (1e-9 for DAQP,
    1e-6 for the unpolished OSQP), and never a fallback there."""
    from casadi_am.codegen.check import check_tolerance

    got = compare(mpc_folder, random_inputs(mpc_folder, 60, seed=8))
    assert got.worst <= check_tolerance(mpc_folder) and got.c_fallbacks == 0, got


def test_every_mpc_command_is_within_its_limit(mpc_folder):
    """On the flight extremes (:func:`~casadi_am.codegen.inputs.flight_inputs`: tilt past
    the flight controller's limit, near-singular attitudes, a previous command 1.3 times
    outside its box, saturating and huge inputs) every command of the MPC step is within
    the velocity limit whatever its status: with the previous command outside its box the
    fallback used to command up to 4 times the limit."""
    from casadi_am.codegen.inputs import LIMIT_TOLERANCE, flight_inputs, limit_violation

    inputs = flight_inputs(mpc_folder, 60, seed=5)
    assert limit_violation(mpc_folder, run_compiled(mpc_folder, inputs)) <= LIMIT_TOLERANCE


def test_mpc_step_falls_back_only_where_the_model_does(mpc_folder):
    """On random saturating inputs and the flight extremes, the C step reports its fallback
    (status 2) only where the model does: DAQP hot started from a distant previous problem
    used to fail where a cold start solves (7 of 150 flight inputs at N = 10), OSQP set up
    on placeholder data kept their scaling (22 of 219 random inputs). One exception, OSQP on
    the huge inputs (1e6 m/s commands): ADMM cannot reach 1e-10 absolute on data of that
    size in double, and the model gets there only by polishing, which allocates in OSQP 1.x
    (the step reports its fallback there, within the limits: the test above)."""
    from casadi_am.codegen.inputs import FLIGHT_KINDS, flight_inputs
    from casadi_am.fastfn import FastFunction

    flight = flight_inputs(mpc_folder, 60, seed=6)
    if mpc_folder.options.solver == "osqp":
        flight = [x for i, x in enumerate(flight) if FLIGHT_KINDS[i % len(FLIGHT_KINDS)] != "huge"]
    inputs = random_inputs(mpc_folder, 60, seed=6) + flight
    model = FastFunction(mpc_folder.function)
    status = mpc_folder.function.name_out().index("status")
    only_c = [
        i
        for i, (args, out) in enumerate(zip(inputs, run_compiled(mpc_folder, inputs), strict=True))
        if out[status][0] == STATUS_FALLBACK
        and np.ravel(model(*args)[status])[0] != STATUS_FALLBACK
    ]
    assert not only_c, only_c


def test_a_hot_start_that_ends_outside_a_bound_is_solved_again_cold(tmp_path):
    """At the shipped horizon (N = 20), DAQP hot started from the working set of flight input
    446 stopped "optimal" on input 447 at a point 0.52 outside a bound (a cold start solves
    it): the step's check refused the answer and fell back. The step now seeks an answer the
    check refuses once more, cold, and solves it as the model does."""
    from casadi_am.codegen.inputs import flight_inputs
    from casadi_am.native.build import build as build_folder

    gen = generate(tmp_path, CodegenOptions("mpc", "daqp", horizon=20, solver_source="pypi"))
    build_folder(gen, ("cam_check",))
    pair = flight_inputs(gen, 500)[446:448]
    got = compare_outputs_of(gen, pair)
    assert got.c_fallbacks == 0 and got.worst_solved <= 1e-9, got


def compare_outputs_of(gen, inputs):
    from casadi_am.codegen.check import compare_outputs

    return compare_outputs(gen, inputs, run_compiled(gen, inputs), scaled=True)


def test_mpc_step_equals_the_python_mpc(mpc_folder):
    """Along a recorded closed-loop run, the C step's command and next state equal the
    Python MpcController's (same horizon, weight and solver at 1e-10) to the solver's bound
    (:data:`MPC_PYTHON_BOUND`)."""
    from casadi_am.allocation import ReferenceAllocator
    from casadi_am.codegen.closed_loop import mpc_settings, recorded_inputs
    from casadi_am.controllers import Measurement, Task
    from casadi_am.controllers.mpc import MpcController

    step = load(mpc_folder)
    names = mpc_folder.function.name_in()
    out_names = mpc_folder.function.name_out()
    mpc = MpcController(ReferenceAllocator(), mpc_settings(mpc_folder))
    al = mpc.allocator
    q = al.robot.arm.ik(0.5 * (al.limits.arm_lower + al.limits.arm_upper))
    worst = 0.0
    inputs = recorded_inputs(mpc_folder, "static-point")[::15]
    for args in inputs:
        v = dict(zip(names, args, strict=True))
        mpc.task = Task(v["p_O"], 5.0, np.full(3, 1.0), np.full(3, 0.02))
        al.s_d, al.sdot_prev = v["s"], v["sdot_prev"]
        cmd = mpc.step(Measurement(0.0, v["p_E"], v["p_B"], v["R_B"], v["omega"], q))
        c = dict(zip(out_names, step(*args), strict=True))
        assert c["status"][0] == 0 and not cmd.fallback
        assert cmd.sdot is not None
        worst = max(worst, np.max(np.abs(c["sdot"] - cmd.sdot)), np.max(np.abs(c["q_d"] - cmd.q_d)))
        worst = max(worst, np.max(np.abs(c["s_next"] - al.s_d)))
    print(f"max |C - Python MPC| over {len(inputs)} recorded periods: {worst:.1e}")
    assert len(inputs) > 50 and worst <= MPC_PYTHON_BOUND[mpc_folder.options.solver], worst


def test_mpc_target_refuses_qrqp_with_its_measured_reason():
    with pytest.raises(ConfigurationError, match="Failed to calculate search direction") as e:
        CodegenOptions("mpc", "qrqp")
    assert "--solver daqp --solver-source pypi" in str(e.value)  # the self-contained way
    # An unknown solver is named as such, not given qrqp's reason.
    with pytest.raises(ConfigurationError, match=r"solver 'foo': expected one of"):
        CodegenOptions("mpc", "foo")


@pytest.mark.parametrize("backend", ["casadi-osqp", "c-osqp"])
def test_osqp_does_not_call_a_feasible_mpc_qp_infeasible(tmp_path, backend):
    """The constrained MPC QPs of the check's first 75 random saturating steps (N = 10, seed
    0; feasible by construction), solved in order by one backend (warm started, as the C
    step solves them): with OSQP's default certificate tolerance (1e-4) while stopping at
    1e-10, OSQP declared some of them primal infeasible (steps 57 and 73 in the C step,
    73 in the model); the model's options and the C adapter now set the certificates to
    the stopping tolerance, and every one is solved to the exact optimum."""
    from casadi_am.backends.base import QPProblem
    from casadi_am.backends.registry import make_backend, solve_qp
    from casadi_am.backends.settings import SolverSettings

    gen = generate(tmp_path, CodegenOptions("mpc", "osqp", horizon=10))
    A = np.array(gen.steps.rows.call([])[0])
    solver = make_backend(backend, SolverSettings(tolerance=1e-10))
    solved = 0
    for args in random_inputs(gen, 75):
        data = [np.array(v) for v in gen.steps.qp.call([ca.DM(a) for a in args])]
        H, g, lb, ub, _bad, _aux, lo, hi, _free, free_ok = data
        if free_ok.item():  # the unconstrained minimiser is the solution: no solve
            continue
        qp = QPProblem(
            H=H, g=g.ravel(), A=A, l=lo.ravel(), u=hi.ravel(), lb=lb.ravel(), ub=ub.ravel()
        )
        sol = solver.solve(qp)
        assert sol.found, (solved, sol.status)
        assert np.max(np.abs(sol.x - solve_qp(qp, "quadprog").x)) < 1e-6
        solved += 1
    assert solved > 60
