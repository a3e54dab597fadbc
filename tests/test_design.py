import numpy as np
import pytest

from casadi_am import EnvelopeError, TrackingGains, design_from_metrics


def test_paper_gains_delta_z():
    g = TrackingGains()
    assert g.delta_z == pytest.approx((0.2 + 0.2) * 0.01 / (0.2 * 1.2))


def test_design_example_1():
    rep = design_from_metrics([-1.0, 1.0, -0.6], 0.02, 5.0)
    assert rep.theorem_holds
    assert rep.certificate.certified
    np.testing.assert_allclose(rep.trajectory.eps, rep.delta_z)
    np.testing.assert_allclose(rep.envelope.rho0, [2.0, 2.0, 1.2])
    assert rep.speed_ok and rep.min_t_p is None


def test_speed_limit_reports_shortest_t_p():
    rep = design_from_metrics([-1.0, 1.0, -0.6], 0.02, 5.0, v_max=0.8)
    assert not rep.speed_ok
    assert rep.min_t_p is not None and rep.min_t_p > 5.0
    assert any("too short" in m for m in rep.messages)
    again = design_from_metrics([-1.0, 1.0, -0.6], 0.02, rep.min_t_p * 1.001, v_max=0.8)
    assert again.speed_ok


def test_theorem_fails_with_weak_gains():
    rep = design_from_metrics(
        [-1.0, 1.0, -0.6], 0.02, 5.0, gains=TrackingGains(Lambda=0.2, K=0.5, delta_E=0.02)
    )
    assert not rep.theorem_holds
    assert any("does NOT hold" in m for m in rep.messages)


def test_design_refuses_bad_rho0():
    with pytest.raises(EnvelopeError, match="rho0"):
        design_from_metrics([0.0, -0.1, -1.06], 0.02, 5.0, rho0=[0.1, 0.1, 2.0])
