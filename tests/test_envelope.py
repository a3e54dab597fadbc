import numpy as np
import pytest

from casadi_am import Envelope, EnvelopeError

RHO0 = [2.0, 2.0, 1.2]


def test_design_matches_erratum_3():
    env = Envelope.design(RHO0, 0.02, 5.0, eps_ratio=0.1)
    eps_p = 0.1 * np.linalg.norm([0.02] * 3)
    gap = np.linalg.norm(RHO0) - np.linalg.norm([0.02] * 3)
    assert env.decay == pytest.approx(np.log(gap / eps_p) / 5.0)
    assert env.eps_p(5.0) == pytest.approx(eps_p)


def test_rho_and_derivative():
    env = Envelope.design(RHO0, 0.02, 5.0)
    np.testing.assert_allclose(env.rho(0.0), RHO0)
    np.testing.assert_allclose(env.rho(1e3), [0.02] * 3)
    t = np.linspace(0, 8, 50)
    h = 1e-6
    np.testing.assert_allclose(
        env.rho_dot(t), (env.rho(t + h) - env.rho(t - h)) / (2 * h), atol=1e-7
    )
    assert env.rho(t).shape == (50, 3)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"rho0": RHO0, "rho_inf": -0.02, "t_p": 5}, "rho_inf"),
        ({"rho0": [0.01, 2, 2], "rho_inf": 0.02, "t_p": 5}, "rho0"),
        ({"rho0": RHO0, "rho_inf": 0.02, "t_p": 0}, "t_p"),
        ({"rho0": RHO0, "rho_inf": 0.02, "t_p": 5, "eps_ratio": -1}, "eps_ratio"),
        ({"rho0": [0.021] * 3, "rho_inf": 0.02, "t_p": 5, "eps_ratio": 0.1}, "eps_ratio"),
        ({"rho0": [1, 2], "rho_inf": 0.02, "t_p": 5}, "shape"),
    ],
)
def test_invalid_design(kwargs, match):
    with pytest.raises(EnvelopeError, match=match):
        Envelope.design(**kwargs)


def test_invalid_direct():
    with pytest.raises(EnvelopeError, match="decay"):
        Envelope(RHO0, 0.02, decay=0.0)
