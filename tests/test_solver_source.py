"""DAQP compiled from its C sources in the generated folder (``codegen --solver-source``)."""

import json
import shutil
import subprocess
import sys

import pytest

from casadi_am.codegen import CodegenOptions, build, check, generate
from casadi_am.codegen.mcu import check_mcu, require_mcu_target
from casadi_am.exceptions import ConfigurationError
from casadi_am.native.solver_source import DAQP_VERSION, PYPI, daqp_files

from .factories import MCU


def _example(folder, *make_args):
    subprocess.run(["make", "-s", *make_args, "example"], cwd=folder, check=True, timeout=300)
    run = subprocess.run([str(folder / "example")], capture_output=True, text=True, check=True)
    return run.stdout


def test_folder_builds_with_a_c_compiler_alone_and_equals_the_linked_build(tmp_path):
    """With DAQP's sources in ``daqp/`` the folder builds where no Python can import casadi
    (``PYTHON=/bin/false``, which makes the linked build stop), and its example prints what
    the build linking CasADi's DAQP prints, digit for digit: the same DAQP."""
    gen = generate(tmp_path / "src", CodegenOptions("controller", "daqp", solver_source=PYPI))
    for name in daqp_files():
        assert (gen.folder / name).is_file(), name
    assert "MIT" in (gen.folder / "daqp" / "LICENSE").read_text()
    stamp = json.loads((gen.folder / "stamp.json").read_text())
    assert stamp["solver_source"] == f"daqp {DAQP_VERSION}"
    assert set(daqp_files()) <= set(stamp["files"])
    copy = tmp_path / "elsewhere"
    shutil.copytree(gen.folder, copy)
    ours = _example(copy, "PYTHON=/bin/false")
    assert ours.startswith("status 0")
    linked = generate(tmp_path / "linked", CodegenOptions("controller", "daqp"))
    assert _example(linked.folder, f"PYTHON={sys.executable}") == ours


def test_allocator_from_source_matches_the_model_without_allocating(tmp_path):
    gen = generate(tmp_path, CodegenOptions("allocator", "daqp", solver_source=PYPI))
    report = check(
        gen, n_random=300, scenarios=("static-point",), bench_iterations=2000, valgrind=False
    )
    assert report.tolerance == 1e-9
    assert report.max_abs_diff <= 1e-9
    assert report.max_abs_diff_closed_loop["static-point"] <= 1e-9
    assert report.mallocs_in_loop == 0 and report.sanitizers == "clean" and report.passed
    # DAQP 0.5.1 (the source release) rebuilds x from its least-distance solution, so an
    # active bound is met to the gradient's round-off: about 1e-10 where a corrupted input
    # puts 1e6 into it (the "huge" fifth of the flight inputs). With the acceptance at the
    # tolerance asked alone, all 30 fell back; the rule's round-off term (ROUNDOFF
    # max(1, |g|)) accepts them, and nothing else.
    assert sum(report.fallbacks.values()) == 0 and report.limit_excess <= 1e-9


def test_cmake_builds_the_solver_from_its_sources(tmp_path):
    gen = generate(tmp_path / "src", CodegenOptions("allocator", "daqp", solver_source=PYPI))
    build_dir = tmp_path / "build"
    subprocess.run(
        ["cmake", "-S", str(gen.folder), "-B", str(build_dir)], check=True, capture_output=True
    )
    subprocess.run(["cmake", "--build", str(build_dir)], check=True, capture_output=True)
    run = subprocess.run([str(build_dir / "example")], capture_output=True, text=True, check=True)
    assert run.stdout.startswith("status 0")


@MCU
@pytest.mark.parametrize(("target", "horizon"), [("controller", 10), ("mpc", 4)])
def test_daqp_step_runs_on_an_emulated_cortex_m7(tmp_path, target, horizon):
    """The controller, and the MPC, with DAQP from its sources: built for a Cortex-M7, run on
    QEMU, the host's outputs and the model's to the double bounds; ``init``'s heap
    reported (DAQP's workspace), no static state."""
    opts = CodegenOptions(target, "daqp", horizon=horizon, solver_source=PYPI)
    gen = generate(tmp_path, opts)
    report = check_mcu(gen, n_random=100)
    assert report.passed, report
    assert report.static_data_bytes == 0 and report.heap_bytes > 0
    assert report.max_abs_diff_model <= report.model_tolerance == 1e-9
    readme = (gen.folder / "README.md").read_text()
    assert "## Measured on a Cortex-M7" in readme and "heap allocated by `init`" in readme


def test_force_with_another_solver_removes_the_sources(tmp_path):
    generate(tmp_path, CodegenOptions("allocator", "daqp", solver_source=PYPI))
    (tmp_path / "notes.txt").write_text("mine")
    build(generate(tmp_path, CodegenOptions("allocator", "daqp", solver_source=PYPI), force=True))
    assert (tmp_path / "libcam_qp.a").exists() and (tmp_path / "daqp" / "api.host.o").exists()
    generate(tmp_path, CodegenOptions("allocator", "qrqp"), force=True)
    assert not (tmp_path / "daqp").exists() and not (tmp_path / "libcam_qp.a").exists()
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_bad_sources_are_refused_with_what_is_accepted(tmp_path):
    with pytest.raises(ConfigurationError, match="only daqp"):
        CodegenOptions("allocator", "osqp", solver_source=PYPI)
    with pytest.raises(ConfigurationError, match="no such file"):
        generate(tmp_path / "a", CodegenOptions(solver_source=str(tmp_path / "missing.tar.gz")))
    assert not (tmp_path / "a").exists()  # refused before anything is written
    fake = tmp_path / "daqp-0.6.0"
    fake.mkdir()
    (fake / "PKG-INFO").write_text("Metadata-Version: 2.1\nName: daqp\nVersion: 0.6.0\n")
    with pytest.raises(ConfigurationError, match=f"written against DAQP {DAQP_VERSION}"):
        generate(tmp_path / "b", CodegenOptions(solver_source=str(fake)))
    (tmp_path / "junk.tar.gz").write_bytes(b"not a tarball")
    with pytest.raises(ConfigurationError, match="not a readable"):
        generate(tmp_path / "c", CodegenOptions(solver_source=str(tmp_path / "junk.tar.gz")))
    with pytest.raises(ConfigurationError, match="--solver-source pypi"):
        require_mcu_target("cortex-m7", CodegenOptions("mpc", "daqp"))
    require_mcu_target("cortex-m7", CodegenOptions("mpc", "daqp", solver_source=PYPI))


def test_codegen_cli_takes_the_source(tmp_path, capsys):
    from casadi_am.cli import main

    out = tmp_path / "gen"
    args = ["codegen", "--out", str(out), "--solver", "daqp", "--solver-source", PYPI]
    assert main([*args, "--compile", "--json", "-"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["solver_source"] == f"daqp {DAQP_VERSION}" and (out / "libcam_qp.a").exists()
    assert (
        main(["codegen", "--out", str(tmp_path / "x"), "--solver", "osqp", "--solver-source", PYPI])
        == 2
    )


def test_pypi_sources_arrive_in_an_empty_cache_checked(tmp_path, monkeypatch):
    """``--solver-source pypi`` on a machine with empty pip and compile caches: the sdist comes
    from the index's JSON API, is checked against its SHA-256, kept in the compile cache;
    a damaged copy there is fetched again."""
    import hashlib

    from casadi_am.exceptions import CacheWarning
    from casadi_am.native import solver_source

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path))
    monkeypatch.setenv("PIP_NO_CACHE_DIR", "1")
    tarball = solver_source._download()
    assert tarball.is_relative_to(tmp_path) and tarball.name == solver_source.SDIST
    assert hashlib.sha256(tarball.read_bytes()).hexdigest() == solver_source.DAQP_SHA256
    tarball.write_bytes(b"truncated")
    with pytest.warns(CacheWarning, match="damaged"):
        again = solver_source._download()
    assert hashlib.sha256(again.read_bytes()).hexdigest() == solver_source.DAQP_SHA256


def test_the_pip_command_the_errors_name_downloads_the_sources(tmp_path, monkeypatch):
    """Where the index's JSON API is not reachable, ``pip download`` fetches the sdist with
    DAQP alone from its sources (its build requirements as wheels, not built: with
    ``--no-binary :all:`` pip built Cython from source and ran past 300 s); this is also the
    command the error messages name (:data:`PIP_COMMAND`, which the fallback runs)."""
    from casadi_am.native import solver_source

    monkeypatch.setenv("CASADI_AM_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("PIP_NO_CACHE_DIR", "1")

    def unreachable(part):
        raise OSError("index not reachable (test)")

    monkeypatch.setattr(solver_source, "_from_index", unreachable)
    calls = []
    real_run = subprocess.run

    def recorded(cmd, **kw):
        calls.append(cmd)
        return real_run(cmd, **kw)

    monkeypatch.setattr(subprocess, "run", recorded)
    tarball = solver_source._download()
    assert tarball.stat().st_size > 100_000  # and its SHA-256 was checked
    (pip_call,) = [c for c in calls if "download" in c]
    words = [w if i == 0 or pip_call[i - 1] != "-d" else "DIR" for i, w in enumerate(pip_call)]
    assert words == [sys.executable, "-m", *solver_source.PIP_COMMAND.split(), "-q"]
