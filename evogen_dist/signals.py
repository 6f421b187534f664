"""The EvoGen periodic signal, Eq. 1-4 of the paper, and its impulse-shape regulators.

    f(t) = a N(b) [exp(b cos(w t + theta)) + C(b)],   b = beta(lambda),          (Eq. 1)
    C(b) = -cosh(b),   N(b) = 1 / sinh(b).                                        (Eq. 3, 4)

With c = cos(w t + theta) the bracket is evaluated in a form that is exact for every b:
for b > 0,  N(b) [exp(b c) - cosh b] = 1 - 2 expm1(b (c - 1)) / expm1(-2 b), and the odd
symmetry f(-b, c) = -f(b, -c) gives b < 0 (the mirror image of the paper's Figure 3).
Both expm1 terms are in [expm1(-2b), 0], so the value stays in [-1, 1] with no overflow as
b grows; b -> 0 tends to c (a cosine, Figure 2) and is taken from the series c + b (c^2 - 1)/2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import REGULATORS, ConfigError, SignalConfig

_SMALL_BETA = 1e-8  # below this the first-order series is exact to double precision


def beta(lam: NDArray, signal: SignalConfig) -> NDArray:
    """Impulse-shape regulator beta(lambda), Eq. 2 and the paper's alternatives.

    atanh (Eq. 2): beta = atanh(lambda), unbounded at |lambda| -> 1: a perfect impulse.
    asinh: beta = beta_max asinh(k lambda) / asinh(k) with k = sinh(1): bounded, more uniform.
    power: beta = beta_max sign(lambda) |lambda|^power: bounded, tunable sensitivity.

    lam: any shape, each in (-1, 1). Returns the same shape.
    """
    lam = np.asarray(lam, dtype=np.float64)
    outside = ~(np.abs(lam) < 1.0)
    if np.any(outside):
        raise ConfigError(f"lambda: expected values in (-1, 1), got {lam[outside][:3].tolist()}")
    if signal.regulator == "atanh":
        return np.arctanh(lam)
    if signal.regulator == "asinh":
        k = np.sinh(1.0)
        return signal.beta_max * np.arcsinh(k * lam) / np.arcsinh(k)
    if signal.regulator == "power":
        return signal.beta_max * np.sign(lam) * np.abs(lam) ** signal.power
    raise ConfigError(f"signal.regulator: expected one of {', '.join(REGULATORS)}, "
                      f"got {signal.regulator!r}")


def unit_shape(b: NDArray, cos_phase: NDArray) -> NDArray:
    """N(b) [exp(b c) + C(b)] of Eq. 1 for broadcastable b and c = cos(phase); in [-1, 1]."""
    b = np.asarray(b, dtype=np.float64)
    c = np.asarray(cos_phase, dtype=np.float64)
    sign = np.where(b < 0, -1.0, 1.0)
    b_abs = np.abs(b)
    c_signed = sign * c
    small = b_abs < _SMALL_BETA
    if small.any():
        b_safe = np.where(small, 1.0, b_abs)  # keeps the unused branch free of 0/0
        large = 1.0 - np.expm1(b_safe * (c_signed - 1.0)) * (2.0 / np.expm1(-2.0 * b_safe))
        series = c_signed + b_abs * (c_signed * c_signed - 1.0) / 2.0
        value = np.where(small, series, large)
    else:  # the common case: no joint near lambda = 0
        value = 1.0 - np.expm1(b_abs * (c_signed - 1.0)) * (2.0 / np.expm1(-2.0 * b_abs))
    return np.clip(sign * value, -1.0, 1.0)


def evaluate(params: NDArray, t: NDArray, signal: SignalConfig) -> NDArray:
    """Signal values f_j(t) of every joint at every time, Eq. 1.

    params: (J, 4) columns a (rad), omega (rad/s), theta (rad), lambda (-); a >= 0.
    t: (T,) times in s.
    Returns (T, J) in rad, each column within [-a_j, a_j].
    """
    params = np.asarray(params, dtype=np.float64)
    if params.ndim != 2 or params.shape[1] != 4:
        raise ValueError(f"params: expected shape (J, 4), got {params.shape}")
    a, omega, theta, lam = params.T
    if np.any(a < 0):
        raise ConfigError(f"a: expected magnitudes >= 0, got {a[a < 0][:3]}")
    phase = np.outer(np.asarray(t, dtype=np.float64), omega) + theta
    return a * unit_shape(beta(lam, signal), np.cos(phase))
