"""The extended-state observer of ``Delta`` (casadi_am.tracking.observer) and the law that
compensates its estimate."""

import numpy as np
import pytest

from casadi_am import (
    ConfigurationError,
    Envelope,
    PresetTrackingLaw,
    PresetTrajectory,
    TrackingGains,
)
from casadi_am.tracking.observer import observer_gains, observer_initial


def _task():
    p_O = np.array([1.0, -1.0, -1.5])
    p_E0 = np.array([0.0, 0.0, -2.1])
    return p_O, p_E0, PresetTrajectory(Envelope.design([2, 2, 1.2], 0.02, 5.0), p_E0 - p_O)


def _fly(gains, delta, seconds=15.0, dt=0.01):
    """The law on the paper's model ``pdot_E = u + Delta`` with a constant ``Delta``; the
    worst ``|z|`` and the last step."""
    p_O, p_E, tr = _task()
    law = PresetTrackingLaw(gains, dt=dt)
    law.reset(tr)
    worst, late, st = 0.0, 0.0, None
    for k in range(int(seconds / dt)):
        st = law.step(k * dt, p_E, p_O)
        worst = max(worst, float(np.max(np.abs(st.z))))
        if k * dt > 10.0:
            late = max(late, float(np.max(np.abs(st.z))))
        p_E = p_E + dt * (st.pdot_Ed + delta)
    return worst, late, st


def test_without_bandwidth_the_law_is_the_papers_to_the_bit():
    p_O, p_E, tr = _task()
    paper = PresetTrackingLaw(TrackingGains(), 0.01)
    off = PresetTrackingLaw(TrackingGains(observer_bandwidth=0.0), 0.01)
    for law in (paper, off):
        law.reset(tr)
    for k in range(50):
        a = paper.step(k * 0.01, p_E + 0.001 * k, p_O)
        b = off.step(k * 0.01, p_E + 0.001 * k, p_O)
        np.testing.assert_array_equal(a.pdot_Ed, b.pdot_Ed)
        np.testing.assert_array_equal(b.delta_hat, np.zeros(3))


def test_observer_estimates_a_constant_delta_and_the_law_removes_it():
    """A constant ``Delta`` drives ``z`` in the paper's law until the integral absorbs it;
    with the observer the estimate converges to ``Delta`` and only the estimation error's
    transient reaches ``z``: at 2 rad/s its peak is about half the paper law's (measured 16.8
    against 30.2 mm) and after 10 s a quarter (1.6 against 6.7 mm)."""
    delta = np.array([0.05, -0.03, 0.02])
    worst_paper, late_paper, _ = _fly(TrackingGains(), delta)
    worst_eso, late_eso, st = _fly(TrackingGains(observer_bandwidth=2.0), delta)
    np.testing.assert_allclose(st.delta_hat, delta, atol=1e-6)
    assert worst_eso < 0.7 * worst_paper
    assert late_eso < 0.3 * late_paper


def test_observer_starts_at_the_initial_error_and_steps_as_written():
    p_O, p_E0, tr = _task()
    law = PresetTrackingLaw(TrackingGains(observer_bandwidth=1.5), 0.01)
    law.reset(tr)
    np.testing.assert_array_equal(law.eso, observer_initial(tr.e0))
    p_E = p_E0 + np.array([0.002, 0.0, -0.001])
    before = law.eso.copy()
    st = law.step(0.0, p_E, p_O)
    l1, l2 = observer_gains(1.5, 0.01)
    r = (p_E - p_O) - before[:3]
    np.testing.assert_allclose(law.eso[:3], before[:3] + 0.01 * (st.pdot_Ed + l1 * r), atol=1e-15)
    np.testing.assert_allclose(law.eso[3:], 0.01 * l2 * r, atol=1e-15)


@pytest.mark.parametrize("bad", [-1.0, float("nan"), True])
def test_bad_bandwidth_is_refused(bad):
    with pytest.raises(ConfigurationError, match="observer_bandwidth"):
        TrackingGains(observer_bandwidth=bad)


def test_bandwidth_beyond_the_period_is_refused_with_the_bound():
    with pytest.raises(ConfigurationError, match="below 100 rad/s"):
        PresetTrackingLaw(TrackingGains(observer_bandwidth=100.0), 0.01)
