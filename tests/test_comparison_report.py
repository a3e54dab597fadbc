"""The comparison's report (casadi_am.studies.comparison_report): every sentence follows the
numbers it is given."""

from casadi_am.studies.comparison_report import (
    example_1_section,
    ordering,
    paper_order,
    pareto_section,
)
from casadi_am.studies.tuning import TILT_LIMIT_DEG


def _stats(mean, conv, tilt_max):
    return {
        "mean_error_m": {"median": mean, "std": 0.001, "n": 3},
        "convergence_time_s": {"median": conv, "std": 0.1, "n": 3},
        "first_entry_s": {"median": conv, "std": 0.1, "n": 3},
        "terminal_error_m": {"median": 0.01, "std": 0.001, "n": 3},
        "peak_tilt_deg": {"median": tilt_max - 0.5, "std": 0.1, "n": 3},
        "peak_base_acceleration_m_s2": {"median": 5.0, "std": 0.1, "n": 3},
        "peak_tilt_max_deg": tilt_max,
        "runs_within_tilt_limit": 3 if tilt_max <= TILT_LIMIT_DEG else 0,
        "runs_inside_envelope": 3,
        "runs": 3,
    }


def test_an_ordering_is_tested_against_the_paper_s():
    assert paper_order("mean_error_m") == ["preset", "mpc", "clik"]
    ours = {
        "preset": _stats(0.09, 2.4, 34),
        "mpc": _stats(0.10, 2.9, 34),
        "clik": _stats(0.11, 3.8, 34),
    }
    text = ordering(ours, "mean_error_m")
    assert "preset 9.00 < mpc 10.00 < clik 11.00" in text and text.endswith("holds.")
    ours["clik"] = _stats(0.08, 2.0, 38)
    assert ordering(ours, "mean_error_m").endswith("does not hold.")
    assert "clik 2.00 < preset 2.40" in ordering(ours, "convergence_time_s")


def test_example_1_shows_both_rules_and_who_flew_past_the_tilt_limit():
    shipped = {
        "preset": _stats(0.112, 3.3, 32),
        "clik": _stats(0.11, 3.8, 34),
        "mpc": _stats(0.10, 2.9, 34),
    }
    free = {"clik": _stats(0.08, 2.1, 38.5), "mpc": _stats(0.076, 1.7, 38.2)}
    r = {
        "example_1": {"runs": 3, "methods": shipped},
        "example_1_unconstrained": {"runs": 3, "methods": free},
        "gains": {"constrained": {"clik": {"Kp": 1.0, "Kd": 0.0}}, "unconstrained": {}},
        "preset_tuned": {
            "constrained": {
                "t_p": 4.0,
                "summary": _stats(0.089, 2.4, 34),
                "verdict": {"feasible": False},
            },
        },
    }
    text = "\n".join(example_1_section(r))
    assert "### Constrained rule" in text and "### Unconstrained rule" in text
    assert "| clik | Kp = 1, Kd = 0 |" in text
    limit, beyond = text.split("### Unconstrained rule")
    assert "tilt limit (35 deg) in some run: no method." in limit
    assert "clik (38.5 deg), mpc (38.2 deg)" in beyond
    # The preset method both ways: at the task's t_p the paper's order fails, tuned it holds
    assert "| preset (tuned t_p) | t_p = 4 |" in limit
    given, tuned = limit.split("at its tuned t_p = 4 s (the designer refuses it)")
    assert "mpc 10.00 < clik 11.00 < preset 11.20; the paper's order" in given
    assert (
        "preset 8.90 < mpc 10.00 < clik 11.00; the paper's order (preset < mpc < clik) holds"
        in tuned
    )
    assert "relaxation" not in text  # nothing recorded as relaxed
    relaxed = "\n".join(example_1_section({**r, "tuning_relaxed": ["clik", "mpc"]}))
    assert "No grid point of clik, mpc kept the tilt limit" in relaxed


def test_the_pareto_section_names_each_method_s_best_point_within_the_limit():
    def point(method, mean, tilt, kept=True, **opts):
        return {
            "method": method,
            "options": opts,
            "mean_error_m": mean,
            "convergence_time_s": 2.0,
            "peak_tilt_deg": tilt,
            "kept_envelope": kept,
        }

    points = [
        point("clik", 0.07, 38.0, Kp=2.0),  # lower, but past the limit
        point("clik", 0.11, 34.0, Kp=1.0),
        point("clik", 0.09, 34.5, kept=False, Kp=1.5),  # lost the envelope
        point("mpc", 0.08, 40.0, horizon=20),
    ]
    r = {"pareto": {"seeds": [0, 1], "points": points, "fronts": {"clik": {}, "mpc": {}}}}
    text = "\n".join(pareto_section(r))
    assert "| clik | 11.00 | Kp = 1 |" in text and "| mpc | none |" in text
    assert pareto_section({"pareto": None}) == []


def test_the_unconstrained_sentence_says_where_the_tilt_went():
    """Past the tilt limit only where a baseline's largest peak passed it."""
    from casadi_am.studies.reproduce import _orderings

    def report(clik_tilt):
        methods = {
            "preset": _stats(0.11, 3.1, 28),
            "mpc": _stats(0.08, 1.9, 34),
            "clik": _stats(0.085, 2.2, clik_tilt),
        }
        return "\n".join(
            _orderings(
                {"example_1": {"methods": methods}, "example_1_unconstrained": {"methods": methods}}
            )
        )

    within = report(34.1)
    assert "clik 8.50 cm (largest peak tilt 34.1 deg" in within
    assert "within the flight controller's 35 deg" in within and "past" not in within
    assert "past the flight controller's 35 deg in clik." in report(38.0)
