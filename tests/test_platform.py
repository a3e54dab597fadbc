import pytest

from casadi_am import PlatformParameters


def test_paper_values():
    p = PlatformParameters()
    assert p.motor_to_motor == 0.65
    assert p.quad_mass == 3.60
    assert p.arm_base_mass == 0.56
    assert p.arm_moving_mass == 0.44
    assert p.total_mass == pytest.approx(4.60)
    # Enough thrust to hover with margin.
    assert 4 * p.max_thrust_per_motor > 1.5 * p.total_mass * p.gravity
