"""The flight controller's hover-thrust estimator (casadi_am.sim.flight_controller), on both
plants."""

from dataclasses import replace

import numpy as np
import pytest

from casadi_am import ConfigurationError
from casadi_am.model.platform import PlatformParameters
from casadi_am.sim.flight_controller import FlightControllerGains
from casadi_am.sim.plant import ServoParameters
from casadi_am.sim.plant_base import PlantInput
from casadi_am.sim.plants import make_plant
from casadi_am.sim.runner import default_robot

PAYLOAD = 0.3
"""An object grasped [kg]: what the estimator has to find."""


def _hover(plant, gains, start_payload, payload, seconds):
    """Hover at the start's trim for ``start_payload``, carrying ``payload``: the mass
    estimate and the base's height error at each period."""
    robot = default_robot()
    p = make_plant(plant, robot, PlatformParameters(), ServoParameters(), gains, 0.01, 5)
    theta = robot.arm.servos_from_joints(robot.arm.ik(robot.arm.centre()))
    p_B = np.array([0.0, 0.0, -2.0])
    x = p.initial_state(p_B, theta, start_payload)
    z = np.zeros(3)
    u = PlantInput(p_B, z, z, 0.0, theta, z, z, z, z, payload)
    m_hat, dz = [], []
    for _ in range(int(seconds / 0.01)):
        x = p.step(x, u)
        out = p.outputs(x)
        m_hat.append(out.mass_estimate)
        dz.append(out.p_B[2] - p_B[2])
    return np.array(m_hat), np.array(dz)


@pytest.mark.parametrize("plant", ["casadi", "mujoco"])
def test_the_estimate_finds_a_payload_attached_in_flight(plant):
    """Trimmed without the payload, then carrying 0.3 kg: the estimate goes from the nominal
    mass to the true one at about its rate (1 / s here: within 5 % of the step after 3 s),
    and the base comes back to its height. With PX4's hand-over the sag is the integrator's
    alone (9.2 against 9.3 cm without an estimator, both plants); without it the estimate's
    integral acts too and the sag is smaller. Off, the estimate stays the nominal mass."""
    nominal = PlatformParameters().total_mass
    gains = FlightControllerGains(hover_thrust_gain=1.0)
    m_hat, dz = _hover(plant, gains, 0.0, PAYLOAD, 12.0)
    assert m_hat[0] == pytest.approx(nominal, abs=0.01)
    assert abs(m_hat[300] - (nominal + PAYLOAD)) < 0.05 * PAYLOAD
    assert m_hat[-1] == pytest.approx(nominal + PAYLOAD, abs=0.01 * PAYLOAD)
    assert abs(dz[-1]) < 3e-3
    off, dz_off = _hover(plant, FlightControllerGains(), 0.0, PAYLOAD, 12.0)
    np.testing.assert_array_equal(off, nominal)
    assert np.max(dz) == pytest.approx(np.max(dz_off), abs=2e-3)
    _, dz_added = _hover(plant, replace(gains, hover_thrust_handover=False), 0.0, PAYLOAD, 3.0)
    assert np.max(dz_added) < 0.8 * np.max(dz_off)


@pytest.mark.parametrize("plant", ["casadi", "mujoco"])
def test_a_trimmed_start_with_the_estimator_is_at_rest(plant):
    """After a long hover the estimate holds the payload's weight and the integrator nothing
    (``hover_estimate``): the vehicle stays put and the estimate where it was (on MuJoCo to
    4 g, 0.1 %: its first periods settle the distributed arm)."""
    gains = FlightControllerGains(hover_thrust_gain=1.0)
    m_hat, dz = _hover(plant, gains, PAYLOAD, PAYLOAD, 2.0)
    np.testing.assert_allclose(m_hat, PlatformParameters().total_mass + PAYLOAD, atol=5e-3)
    assert np.max(np.abs(dz)) < 2e-3


@pytest.mark.parametrize("bad", [-0.5, float("inf"), True])
def test_a_bad_gain_is_refused(bad):
    with pytest.raises(ConfigurationError, match="hover_thrust_gain"):
        FlightControllerGains(hover_thrust_gain=bad)
    with pytest.raises(ConfigurationError, match="hover_thrust_handover"):
        FlightControllerGains(hover_thrust_handover=1)
