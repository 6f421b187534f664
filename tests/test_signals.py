"""The EvoGen signal, Eq. 1-4: range, limits, symmetry, periodicity, finiteness."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from evogen_dist import signals
from evogen_dist.config import ConfigError, SignalConfig

ATANH = SignalConfig(regulator="atanh")
lambdas = st.floats(min_value=-(1 - 1e-12), max_value=1 - 1e-12, allow_nan=False)
amplitudes = st.floats(min_value=0.0, max_value=3.0)
omegas = st.floats(min_value=0.1, max_value=40.0)
phases = st.floats(min_value=-math.pi, max_value=math.pi)
regulators = st.sampled_from([SignalConfig(regulator=r) for r in ("atanh", "asinh", "power")])
T = np.linspace(0.0, 3.0, 301)


def params(a, omega, theta, lam):
    return np.array([[a, omega, theta, lam]])


def naive(a, omega, theta, lam, t):
    """Eq. 1 written as in the paper (fine away from lambda = 0 and |lambda| = 1)."""
    b = np.arctanh(lam)
    c = -0.5 * (np.exp(b) + np.exp(-b))
    n = 2.0 / (np.exp(b) - np.exp(-b))
    return a * n * (np.exp(b * np.cos(omega * t + theta)) + c)


@settings(max_examples=300, deadline=None)
@given(amplitudes, omegas, phases, lambdas, regulators)
def test_values_finite_and_within_magnitude(a, omega, theta, lam, regulator):
    f = signals.evaluate(params(a, omega, theta, lam), T, regulator)
    assert f.shape == (len(T), 1)
    assert np.all(np.isfinite(f))
    assert np.all(np.abs(f) <= a)


@settings(max_examples=200, deadline=None)
@given(amplitudes, omegas, phases, st.floats(min_value=0.05, max_value=0.95))
def test_matches_the_paper_formula(a, omega, theta, lam):
    for sign in (1.0, -1.0):
        f = signals.evaluate(params(a, omega, theta, sign * lam), T, ATANH)[:, 0]
        np.testing.assert_allclose(f, naive(a, omega, theta, sign * lam, T), atol=1e-9 * (1 + a))


@settings(max_examples=200, deadline=None)
@given(amplitudes, omegas, phases, st.floats(min_value=-1e-7, max_value=1e-7))
def test_lambda_to_zero_is_a_cosine(a, omega, theta, lam):
    f = signals.evaluate(params(a, omega, theta, lam), T, ATANH)[:, 0]
    np.testing.assert_allclose(f, a * np.cos(omega * T + theta), atol=1e-6 * (1 + a))


def test_exact_zero_lambda_is_a_cosine():
    f = signals.evaluate(params(1.0, 2.0, 0.3, 0.0), T, ATANH)[:, 0]
    np.testing.assert_allclose(f, np.cos(2.0 * T + 0.3), rtol=0, atol=1e-15)
    assert np.all(np.abs(f) <= 1.0)


def test_impulse_limits_and_their_symmetry():
    """|lambda| -> 1: a unit impulse at phase 0 on a baseline of -1 (lambda > 0), and its
    mirror, a negative impulse at phase pi on a baseline of +1 (lambda < 0)."""
    phase = np.linspace(-math.pi, math.pi, 4001)  # omega = 1, theta = 0: t is the phase
    widths = []
    for lam in (1 - 1e-6, 1 - 1e-8, 1 - 1e-10, 1 - 1e-12):
        up = signals.evaluate(params(1.0, 1.0, 0.0, lam), phase, ATANH)[:, 0]
        down = signals.evaluate(params(1.0, 1.0, 0.0, -lam), phase, ATANH)[:, 0]
        assert up[len(phase) // 2] == pytest.approx(1.0)
        assert down[0] == pytest.approx(-1.0)
        assert np.all(up[np.abs(phase) > 1.5] < -0.99)
        assert np.all(down[np.abs(phase) < math.pi - 1.5] > 0.99)
        widths.append(np.mean(up > 0))
    assert widths == sorted(widths, reverse=True) and widths[-1] < 0.8 * widths[0]


@settings(max_examples=100, deadline=None)
@given(amplitudes, omegas, phases, lambdas, regulators)
def test_periodic(a, omega, theta, lam, regulator):
    p = params(a, omega, theta, lam)
    period = 2 * math.pi / omega
    np.testing.assert_allclose(signals.evaluate(p, T + period, regulator),
                               signals.evaluate(p, T, regulator), atol=1e-9 * (1 + a))


@settings(max_examples=100, deadline=None)
@given(lambdas, regulators)
def test_odd_symmetry_in_lambda(lam, regulator):
    """f(-lambda, t) = -f(lambda, t + half a period): the symmetry of Figure 3."""
    up = signals.evaluate(params(1.0, 1.0, 0.0, lam), T, regulator)
    down = signals.evaluate(params(1.0, 1.0, math.pi, -lam), T, regulator)
    np.testing.assert_allclose(down, -up, atol=1e-12)


def test_vectorised_over_joints_and_candidates():
    """Each value depends on its own joint's parameters alone, bitwise: one candidate whose
    joints share a frequency (cos and sin of w t taken once) and one whose joints do not."""
    shared = np.array([[0.5, 3.0, 0.0, 0.2], [0.1, 3.0, 1.0, -0.7], [0.0, 3.0, 0.0, 0.9]])
    distinct = shared.copy()
    distinct[:, 1] = [3.0, 5.5, 0.7]
    batch = np.stack([shared, distinct])
    f = signals.evaluate(batch, T, ATANH)
    assert f.shape == (2, len(T), 3)
    for p, params in enumerate(batch):
        np.testing.assert_array_equal(f[p], signals.evaluate(params, T, ATANH))
        for j in range(3):
            np.testing.assert_array_equal(f[p, :, j],
                                          signals.evaluate(params[j:j + 1], T, ATANH)[:, 0])


@pytest.mark.parametrize("lam", [1.0, -1.0, 1.5, float("nan")])
def test_lambda_outside_the_open_interval_is_refused(lam):
    with pytest.raises(ConfigError, match="lambda: expected values in \\(-1, 1\\)"):
        signals.evaluate(params(1.0, 1.0, 0.0, lam), T, ATANH)


def test_negative_magnitude_is_refused():
    with pytest.raises(ConfigError, match="a: expected magnitudes >= 0"):
        signals.evaluate(params(-0.1, 1.0, 0.0, 0.0), T, ATANH)


def test_unknown_regulator_is_refused():
    with pytest.raises(ConfigError, match="signal.regulator: expected one of atanh, asinh, power"):
        signals.evaluate(params(1.0, 1.0, 0.0, 0.0), T, SignalConfig(regulator="tanh"))


def test_bounded_regulators_reach_beta_max():
    for name in ("asinh", "power"):
        cfg = SignalConfig(regulator=name, beta_max=8.0)
        assert signals.beta(np.array([1 - 1e-12]), cfg)[0] == pytest.approx(8.0, rel=1e-9)
        assert signals.beta(np.array([0.0]), cfg)[0] == 0.0
