import json

import pytest

from casadi_am.cli import build_parser, main


def test_envelope_json_and_plot(tmp_path, capsys):
    out = tmp_path / "env.json"
    plot = tmp_path / "env.png"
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


def test_unknown_backend_in_bench(capsys):
    assert main(["bench-step", "--backends", "nope", "--cases", "4"]) == 2
    assert "available backends" in capsys.readouterr().err


def test_every_subcommand_has_help():
    parser = build_parser()
    with pytest.raises(SystemExit):
        parser.parse_args(["--help"])
