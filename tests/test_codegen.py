import json

import numpy as np
import pytest

from casadi_am.codegen import CodegenOptions, OutputNotEmptyError, build, check, generate
from casadi_am.codegen.build import max_difference, random_inputs, run_compiled
from casadi_am.codegen.steps import STATUS_BAD_INPUT, STATUS_OK
from casadi_am.exceptions import ConfigurationError


@pytest.fixture(scope="module")
def qrqp_allocator(tmp_path_factory):
    gen = generate(tmp_path_factory.mktemp("alloc"), CodegenOptions("allocator", "qrqp"))
    build(gen)
    return gen


def test_folder_is_self_contained_and_stamped(qrqp_allocator):
    folder = qrqp_allocator.folder
    for name in (
        "cam_allocator.c",
        "cam_allocator.h",
        "cam_step.h",
        "Makefile",
        "CMakeLists.txt",
        "README.md",
        "stamp.json",
        "cam_bench.c",
        "cam_example.c",
        "cam_check.c",
        "libcam_allocator.so",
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


def test_strict_flags_at_o0_and_o3(qrqp_allocator):
    import subprocess

    for level in ("-O0", "-O3"):
        proc = subprocess.run(
            [
                "gcc",
                "-std=c99",
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                level,
                "-c",
                "cam_allocator.c",
                "-o",
                "/dev/null",
            ],
            cwd=qrqp_allocator.folder,
            capture_output=True,
            text=True,
            check=False,
        )
        assert proc.returncode == 0, proc.stderr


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
    assert report.sanitizers == "clean" and report.valgrind == "clean"
    assert report.passed
    assert report.c_step_us_median > 0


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


@pytest.mark.parametrize("solver", ["daqp", "osqp"])
def test_allocator_other_solvers_match_the_model(tmp_path, solver):
    gen = generate(tmp_path, CodegenOptions("allocator", solver))
    build(gen)
    assert max_difference(gen, random_inputs(gen, 200)) <= 1e-9


def test_controller_check_qrqp(tmp_path):
    gen = generate(tmp_path, CodegenOptions("controller", "qrqp"))
    report = check(
        gen, n_random=1000, scenarios=("peg-in-hole",), bench_iterations=3000, valgrind=False
    )
    assert report.max_abs_diff <= 1e-9
    assert report.max_abs_diff_closed_loop["peg-in-hole"] <= 1e-9
    assert report.mallocs_in_loop == 0 and report.passed


def test_float_within_stated_bound(tmp_path):
    gen = generate(tmp_path, CodegenOptions("allocator", "qrqp", use_float=True))
    build(gen)
    diff = max_difference(gen, random_inputs(gen, 300))
    assert 0 < diff <= 1e-3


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
    assert data["solver"] == "qrqp" and (out / "cam_bench").exists()
    assert main(["codegen", "--out", str(out)]) == 2  # not empty, no --force
