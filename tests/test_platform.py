import pytest

from casadi_am import ConfigurationError, PlatformParameters


def test_paper_values():
    p = PlatformParameters()
    assert p.motor_to_motor == 0.65
    assert p.quad_mass == 3.60
    assert p.arm_base_mass == 0.56
    assert p.arm_moving_mass == 0.44
    assert p.total_mass == pytest.approx(4.60)
    # Enough thrust to hover with margin.
    assert 4 * p.max_thrust_per_motor > 1.5 * p.total_mass * p.gravity


def test_the_lift_capacity_is_the_payload_full_thrust_just_holds():
    p = PlatformParameters()
    assert p.lift_capacity == pytest.approx(4 * 25.0 / 9.81 - 4.60)  # 5.59 kg
    p.check_lift(0.0)
    p.check_lift(p.lift_capacity - 1e-3)
    with pytest.raises(ConfigurationError, match=r"hover; expected a payload below 5\.59 kg"):
        p.check_lift(p.lift_capacity)
    heavy = r"payload = 50 kg: .* weighs 535\.6 N, .* at most 100 N"
    with pytest.raises(ConfigurationError, match=heavy):
        p.check_lift(50.0)
    stronger = PlatformParameters(max_thrust_per_motor=50.0)
    stronger.check_lift(10.0)  # the capacity is the platform's, not a constant


@pytest.mark.parametrize("payload", [float("nan"), -0.1, float("inf")])
def test_a_payload_that_is_not_a_mass_is_refused(payload):
    with pytest.raises(ConfigurationError, match="expected a mass >= 0"):
        PlatformParameters().check_lift(payload)
