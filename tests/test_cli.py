import json

import pytest

from casadi_am.cli import build_parser, main

EXAMPLE_1 = ["envelope", "--e0", "-1", "1", "-0.6", "--rho0", "2", "2", "1.2"]
EXAMPLE_1 += ["--rho-inf", "0.02", "0.02", "0.02", "--t-p", "5"]
"""``casadi-am envelope`` for the paper's Example 1."""


def test_envelope_json_and_plot(tmp_path, capsys):
    out = tmp_path / "env.json"
    plot = tmp_path / "env.png"
    code = main(
        [
            *EXAMPLE_1,
            "--json",
            str(out),
            "--plot",
            str(plot),
        ]
    )
    assert code == 0
    data = json.loads(out.read_text())
    for key in (
        "decay",
        "eps_p",
        "b",
        "c",
        "c_min",
        "certified",
        "worst_margin",
        "worst_margin_time",
    ):
        assert key in data
    assert data["certified"] is True
    assert plot.stat().st_size > 10_000


def test_envelope_paper_c_is_reported_uncertified(capsys):
    code = main(
        [
            "envelope",
            "--e0",
            "-1",
            "1",
            "-0.6",
            "--rho0",
            "2",
            "2",
            "1.2",
            "--rho-inf",
            "0.02",
            "0.02",
            "0.02",
            "--t-p",
            "5",
            "--c",
            "0.25",
            "0.25",
            "0.25",
            "--json",
            "-",
        ]
    )
    assert code == 3
    data = json.loads(capsys.readouterr().out)
    assert data["certified"] is False and data["satisfies_lemma"] is False
    assert min(data["c_min"]) > 1.36


def test_envelope_bad_input_is_a_clear_error(capsys):
    code = main(
        [
            "envelope",
            "--e0",
            "0",
            "-0.1",
            "-1.06",
            "--rho0",
            "0.1",
            "0.1",
            "2",
            "--rho-inf",
            "0.02",
            "0.02",
            "0.02",
            "--t-p",
            "5",
        ]
    )
    assert code == 2
    assert "smallest admissible rho0" in capsys.readouterr().err


def test_bench_step_json(tmp_path):
    out = tmp_path / "b.json"
    assert (
        main(
            [
                "bench-step",
                "--backends",
                "daqp",
                "osqp",
                "--cases",
                "16",
                "--repeats",
                "1",
                "--json",
                str(out),
            ]
        )
        == 0
    )
    data = json.loads(out.read_text())
    for name in ("daqp", "osqp"):
        r = data["backends"][name]
        assert r["median_us"] > 0 and r["p99_us"] >= r["median_us"]
        assert r["max_error"] < 1e-6
    # The DAQP call beside daqp.solve on the same arrays: the three calls, each timed.
    calls = data["daqp_call"]
    assert set(calls) == {"daqp.solve", "backend", "backend, checked"}
    assert calls["daqp.solve"]["over_bare_us"] == 0.0
    assert all(c["median_us"] > 0 for c in calls.values())


def test_unknown_backend_in_bench(capsys):
    assert main(["bench-step", "--backends", "nope", "--cases", "4"]) == 2
    assert "available backends" in capsys.readouterr().err


def test_every_subcommand_has_help():
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])


@pytest.mark.parametrize(
    "argv",
    [
        ["bench-step", "--cases", "8", "--repeats", "1"],
        ["bench-qp", "--problems", "allocation", "--sample", "8"],
    ],
    ids=["bench-step", "bench-qp"],
)
def test_json_to_stdout_parses_with_every_backend(argv, capfd):
    """``--json -`` puts nothing but the JSON on stdout, whatever a solver's C library
    prints (captured at the file-descriptor level, where HiGHS's banner went)."""
    from casadi_am import available_backends

    names = available_backends()
    assert main([*argv, "--backends", *names, "--json", "-"]) == 0
    data = json.loads(capfd.readouterr().out)
    # bench-step adds qpsolvers' solve_qp beside each solver it has, and the compiled whole
    # step beside each casadi-<solver> backend of a generated solver.
    own = [b for b in data["backends"] if ":" not in b]
    assert sorted(own) == sorted(names)
    if argv[0] == "bench-step":
        assert data["backends"]["qpsolvers:daqp"]["max_error"] < 1e-9
        compiled = {b for b in data["backends"] if b.startswith("compiled:")}
        assert compiled == {f"compiled:casadi-{s}" for s in ("daqp", "osqp", "qrqp")}
        assert data["backends"]["compiled:casadi-daqp"]["max_error"] < 1e-9


def test_bench_qp_sample_must_be_positive(capsys):
    assert main(["bench-qp", "--sample", "0"]) == 2
    assert "at least 1" in capsys.readouterr().err


def test_default_backend_needs_no_extra():
    """The default backend is a core dependency: its package is in ``dependencies``, not
    in an extra (what a fresh ``pip install casadi-am`` brings)."""
    import tomllib
    from pathlib import Path

    from casadi_am import DEFAULT_BACKEND, make_backend
    from casadi_am.backends.registry import backend_class

    cls = backend_class(DEFAULT_BACKEND)
    assert cls.extra == ""
    meta = tomllib.loads((Path(__file__).parents[1] / "pyproject.toml").read_text())
    core = {d.split(">")[0].split("=")[0].strip() for d in meta["project"]["dependencies"]}
    assert cls.package in core
    assert make_backend(DEFAULT_BACKEND).name == DEFAULT_BACKEND


def test_error_lines_keep_their_brackets(monkeypatch, capsys):
    """Rich would read "[solvers]" as markup and drop it from the install hint (the hint
    then read ``pip install 'casadi-am'``, which installs nothing new)."""
    import importlib.util

    from casadi_am.backends.registry import _installed

    real = importlib.util.find_spec
    _installed.cache_clear()
    monkeypatch.setattr(
        "importlib.util.find_spec", lambda name: None if name == "quadprog" else real(name)
    )
    try:
        code = main(["simulate", "--backend", "quadprog"])
    finally:
        monkeypatch.undo()
        _installed.cache_clear()
    assert code == 2
    assert "pip install 'casadi-am[solvers]'" in capsys.readouterr().err


def test_benchmarks_run_on_a_core_install(monkeypatch):
    """Without the solvers extra the references come from DAQP, a core dependency."""
    from casadi_am.bench import problems
    from casadi_am.bench.step import bench_step

    core = [b for b in problems.available_backends() if b not in ("quadprog", "proxqp")]
    monkeypatch.setattr(problems, "available_backends", lambda: core)
    assert problems.reference_backend() == "daqp"
    result = bench_step(["daqp", "osqp"], n_cases=8, repeats=1)
    assert result["reference"] == "daqp"
    assert result["backends"]["osqp"]["max_error"] < 1e-6


def test_bench_step_swaps_only_the_solve_call():
    """The ``qpsolvers:<solver>`` row is the allocator's own step with ``solve_qp`` as its
    backend (it used to add a clip, a Solution and three finiteness checks of its own, which
    made the project's adapter look 1.85x faster instead of 1.5x): the same commands as the
    project's row of that solver; and the first call of each case, reported beside the
    minimum of the repeats, is never below it."""
    from casadi_am.bench.step import _rows, bench_step

    rows = _rows(["daqp"])
    assert type(rows["qpsolvers:daqp"].backend).__name__ == "SolveQp"
    result = bench_step(["daqp", "osqp"], n_cases=12, repeats=3)
    for name in ("daqp", "qpsolvers:daqp", "osqp", "qpsolvers:osqp"):
        r = result["backends"][name]
        assert r["first_call_median_us"] >= r["median_us"] > 0
        assert r["max_error"] < 1e-6 and r["fallbacks"] == 0


def test_output_files_honour_the_umask(tmp_path):
    """Results are meant to be shared: a written file has 0666 less the umask, not mkstemp's
    private 0600."""
    import os
    import stat

    from casadi_am.io import write_text

    old = os.umask(0o022)
    try:
        path = write_text(tmp_path / "r.json", "{}")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


@pytest.mark.parametrize(
    "argv",
    [
        ["compare", "--runs", "0"],
        ["sweep-tp", "--runs", "-2"],
        ["reproduce", "--out", "x", "--peg-trials", "0"],
        ["reproduce", "--out", "x", "--pareto-seeds", "-1"],
        ["bench-step", "--cases", "0"],
        ["bench-step", "--repeats", "0"],
        ["simulate", "--seed", "-1"],
        ["compare", "--jobs", "-3"],
    ],
)
def test_bad_counts_are_one_line_and_exit_2(argv, capsys):
    """Counts and seeds are checked before any work starts (reproduce would otherwise leave
    a half-written folder)."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("casadi-am ") and "at least" in err[-1]


def test_version(capsys):
    from casadi_am import __version__

    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0 and __version__ in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["simulate", "--out", "{file}"], "is a file; expected a folder"),
        (["demo", "--out", "{file}"], "is a file; expected a folder"),
        (["reproduce", "--out", "{file}"], "is a file; expected a folder"),
        (["compare", "--out", "{file}"], "is a file; expected a folder"),
        (["bench-qp", "--out", "{file}"], "is a file; expected a folder"),
        (["codegen", "--out", "{file}"], "is a file; expected a folder"),
        (["simulate", "--json", "{dir}"], "is a folder; expected a file path"),
        (["simulate", "--animate", "{dir}/run.mp4"], "is written as .gif"),
        (["bench-step", "--json", "{dir}"], "is a folder; expected a file path"),
        (
            [
                *EXAMPLE_1,
                "--plot",
                "{dir}/x.xyz",
            ],
            "unknown figure format",
        ),
    ],
)
def test_unusable_outputs_fail_before_any_work(tmp_path, capsys, argv, match):
    file = tmp_path / "a-file"
    file.write_text("mine")
    argv = [a.format(file=file, dir=tmp_path) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr()
    assert match in err.err and err.out == ""
    assert file.read_text() == "mine" and sorted(p.name for p in tmp_path.iterdir()) == ["a-file"]


def test_every_option_has_help_and_shows_its_default():
    import argparse

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    for name, sp in sub.choices.items():
        formatter = sp._get_formatter()
        for action in sp._actions:
            if not action.option_strings or action.dest == "help":
                continue
            assert action.help, f"{name} {action.option_strings[0]} has no help line"
            shown = formatter._get_help_string(action)
            if action.default not in (None, False):
                assert "(default: %(default)s)" in shown, (name, action.option_strings)


def test_long_jobs_report_progress_off_a_terminal(capsys):
    """Off a terminal the progress bar is replaced by plain lines on stderr (a log or CI
    would otherwise see nothing for minutes); the results stay on stdout."""
    assert main(["compare", "--runs", "2", "--methods", "preset", "--jobs", "1"]) == 0
    captured = capsys.readouterr()
    assert "compare: 2/2 runs" in captured.err
    assert "medians of 2 runs" in captured.out


def test_envelope_results_go_to_stdout(capsys):
    assert main(EXAMPLE_1) == 0
    captured = capsys.readouterr()
    assert "certified" in captured.out and "certified" not in captured.err


def test_user_text_with_brackets_is_shown_as_written(tmp_path, capsys):
    """A scenario named with brackets keeps them in the table title (Rich markup)."""
    path = tmp_path / "b.toml"
    path.write_text(
        'name = "trial [v2]"\nstart = [0.0, 0.0, -2.1]\ntarget = [0.05, 0.0, -2.0]\n'
        "duration = 7.0\n[envelope]\nt_p = 2.0\nrho0 = [0.2, 0.2, 0.3]\n"
        "rho_inf = [0.02, 0.02, 0.02]\n"
    )
    assert main(["simulate", "--scenario", str(path)]) == 0
    assert "trial [v2]: preset" in capsys.readouterr().out


def test_codegen_target_cpu_refuses_a_linked_solver_before_writing(tmp_path, capsys):
    out = tmp_path / "c"
    assert (
        main(["codegen", "--out", str(out), "--solver", "daqp", "--target-cpu", "cortex-m7"]) == 2
    )
    assert "--solver-source pypi" in capsys.readouterr().err and not out.exists()
    args = ["codegen", "--out", str(out), "--solver", "osqp", "--target-cpu", "cortex-m7"]
    assert main(args) == 2
    assert "--solver qrqp, or --solver daqp --solver-source" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "--json", "/proc/casadi-am.json"],
        ["simulate", "--out", "/proc/casadi-am/run"],
        ["compare", "--runs", "1", "--out", "/proc/casadi-am"],
        ["envelope", "--plot", "/proc/envelope.png"],
        ["simulate", "--t-p", "1e9"],
    ],
)
def test_unusable_outputs_and_runs_are_one_line_before_any_work(argv, capsys):
    """A place that cannot be written (``/proc``: no file can be made there) and a run of a
    billion seconds: one line on stderr and exit 2, before anything runs (compare used to
    simulate every run and then lose them all on the write; simulate --t-p 1e9 asked for
    1.07 TiB)."""
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:"), err
    assert ("cannot write in /proc" in err[0]) != ("t_p = 1e+09" in err[0])


def test_too_many_runs_are_refused_by_the_parser(capsys):
    """``compare --runs 1000000000`` used to grow in memory without output."""
    with pytest.raises(SystemExit) as info:
        main(["compare", "--runs", "1000000000"])
    assert info.value.code == 2
    assert "at most 10000" in capsys.readouterr().err.strip().splitlines()[-1]


@pytest.mark.parametrize("command", ["compare", "sweep-tp", "reproduce", "robustness", "tune"])
def test_studies_take_the_compiled_path_by_default_where_gcc_is(command, monkeypatch, capsys):
    """The studies run on the compiled path wherever gcc is found; ``--python`` (or a
    deadline, which needs the Python loop's clock) chooses the Python path; without gcc they
    say once, on stderr, that they run the slower Python path; the two flags exclude each
    other."""
    from casadi_am.cli import build_parser, common

    extra = {"robustness": ["--x", "wind", "1"], "reproduce": ["--out", "r"]}.get(command, [])

    def path(*flags: str) -> bool:
        return common.compiled_path(build_parser().parse_args([command, *extra, *flags]))

    assert common.compiler_available()  # the test environment has gcc (the suite needs it)
    assert path() is True and path("--compiled") is True
    assert path("--python") is False and path("--deadline-ms", "5") is False
    assert capsys.readouterr().err == ""
    monkeypatch.setattr(common, "compiler_available", lambda: False)
    assert path() is False
    assert "no C compiler (gcc) found: running the Python path" in capsys.readouterr().err
    assert path("--python") is False and capsys.readouterr().err == ""
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args([command, *extra, "--compiled", "--python"])
    assert exit_.value.code == 2


@pytest.mark.parametrize(
    ("argv", "target", "expected"),
    [
        (["tune", "--methods", "clik"], "tune", tuple(range(1000, 1010))),
        (["tune", "--allocation"], "tune_allocation", (1000, 1001, 1002)),
        (["tune", "--seeds", "7", "8"], "tune", (7, 8)),
    ],
)
def test_each_tuning_protocol_has_its_own_default_seeds(monkeypatch, argv, target, expected):
    """The baselines' rule bounds a largest value over its seeds (ten by default), the
    allocation's a median (three); ``--seeds`` replaces either."""
    from casadi_am.cli import studies

    seen = {}

    def fake(*args, **kwargs):
        seen["seeds"] = tuple(kwargs["seeds"] if "seeds" in kwargs else args[2])
        raise SystemExit(0)

    monkeypatch.setattr(studies, target, fake)
    with pytest.raises(SystemExit):
        main(argv)
    assert seen["seeds"] == expected
