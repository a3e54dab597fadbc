"""``casadi-am pareto`` (casadi_am.studies.pareto): fronts of known points, a small sweep end
to end with its files, and the command's argument checks."""

from dataclasses import replace

import pytest

from casadi_am.studies.pareto import front, pareto, write_results


def _p(error, tilt):
    return {"mean_error_m": error, "peak_tilt_deg": tilt}


def test_the_front_is_the_points_nothing_beats_on_both():
    pts = [_p(0.10, 30.0), _p(0.08, 38.0), _p(0.12, 25.0), _p(0.11, 32.0), _p(None, 20.0)]
    # 0.11 at 32 deg is beaten by 0.10 at 30 deg; the undefined point is on no front
    assert front(pts, "mean_error_m", "peak_tilt_deg") == [2, 0, 1]
    assert front([], "mean_error_m", "peak_tilt_deg") == []


def test_a_small_sweep_writes_its_points_fronts_and_figure(tmp_path):
    from casadi_am.sim import load_scenario

    sc = replace(load_scenario("static-point"), duration=6.0)
    grids = {
        "clik": {"Kp": [1.0, 2.0], "Kd": [0.0]},
        "preset": {"t_p": [4.0], "rho0_scale": [1.0, 1.5]},
    }
    result = pareto(sc, ("clik", "preset"), seeds=(0,), jobs=1, grids=grids)
    methods = [p["method"] for p in result["points"]]
    assert methods == ["clik"] * 2 + ["preset"] * 4  # the preset's own t_p added
    # A looser start (rho0 x 1.5) lowers Lemma 1's c: a slower schedule, a larger mean error
    by = {(p["options"]["t_p"], p["options"]["rho0_scale"]): p for p in result["points"][2:]}
    assert by[(5.0, 1.5)]["mean_error_m"] > by[(5.0, 1.0)]["mean_error_m"]
    for p in result["points"]:
        assert p["peak_tilt_deg"] > 0 and p["runs"] == 1
        assert p["kept_envelope"] == (p["runs_inside_envelope"] == 1)
    f = result["fronts"]["clik"]["mean_error_m:peak_tilt_deg"]
    assert f and all(0 <= i < 2 for i in f)
    paths = write_results(result, tmp_path)
    assert [p.name for p in paths] == ["pareto.json", "pareto.csv", "pareto.png"]
    rows = (tmp_path / "pareto.csv").read_text().splitlines()
    assert rows[0].startswith("method,options,mean_error_m") and len(rows) == 7
    assert "Kp=1.0 Kd=0.0" in rows[1]


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["--methods", "lqr"], "invalid choice: 'lqr'"),
        (["--seeds", "0"], "--seeds"),
    ],
)
def test_the_command_refuses_bad_arguments(argv, match, capsys):
    from casadi_am.cli import main

    with pytest.raises(SystemExit) as exc:
        main(["pareto", *argv])
    assert exc.value.code == 2 and match in capsys.readouterr().err
