"""The EvoGen periodic signal, Eq. 1-4 of the paper, and its impulse-shape regulators.

    f(t) = a N(b) [exp(b cos(w t + theta)) + C(b)],   b = beta(lambda),          (Eq. 1)
    C(b) = -cosh(b),   N(b) = 1 / sinh(b).                                        (Eq. 3, 4)

With c = cos(w t + theta) and s = sign(b) the bracket is evaluated in a form that is exact
for every b != 0:  N(b) [exp(b c) - cosh b] = s (1 - 2 expm1(b c - |b|) / expm1(-2 |b|))
(for b > 0 multiply through by exp(-b); b < 0 follows from the odd symmetry f(-b, c) =
-f(b, -c), the mirror image of the paper's Figure 3). Both expm1 terms are in
[expm1(-2|b|), 0], so the value stays in [-1, 1] with no overflow as |b| grows; b -> 0 tends
to c (a cosine, Figure 2) and is taken from the series c + b (c^2 - 1) / 2.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import ConfigError, Regulator, SignalConfig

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
    raise ConfigError(f"signal.regulator: expected one of {', '.join(Regulator)}, "
                      f"got {signal.regulator!r}")


def _cos_phase(omega: NDArray, theta: NDArray, t: NDArray) -> NDArray:
    """(..., J, T) cos(w_j t + theta_j) for omega, theta (..., J) and t (T,), evaluated as
    cos(w t) cos(theta) - sin(w t) sin(theta). When every joint shares its candidate's
    frequency (the default: one period for the whole gait) cos(w t) and sin(w t) are taken
    once per candidate. Each value depends on its own joint's parameters alone, bitwise.
    """
    if np.all(omega == omega[..., :1]):
        wt = omega[..., :1, None] * t  # (..., 1, T)
    else:
        wt = omega[..., None] * t  # (..., J, T)
    c = np.cos(theta)[..., None] * np.cos(wt)
    c -= np.sin(theta)[..., None] * np.sin(wt)
    return c


def joint_major(params: NDArray, t: NDArray, signal: SignalConfig) -> NDArray:
    """Signal values f_j(t) of every joint at every time, Eq. 1, joint-major.

    params: (..., J, 4) columns a (rad), omega (rad/s), theta (rad), lambda (-); a >= 0.
    t: (T,) times in s.
    Returns (..., J, T) in rad, row j within [-a_j, a_j] and depending on joint j alone.
    Joint-major, so that every per-joint constant is one scalar per contiguous row.
    """
    params = np.asarray(params, dtype=np.float64)
    if params.ndim < 2 or params.shape[-1] != 4:
        raise ValueError(f"params: expected shape (..., J, 4), got {params.shape}")
    a, omega, theta, lam = np.moveaxis(params, -1, 0)[..., None]  # each (..., J, 1)
    if not np.all(a >= 0):
        raise ConfigError(f"a: expected magnitudes >= 0, got {a[~(a >= 0)][:3]}")
    b = beta(lam, signal)
    f = _cos_phase(omega[..., 0], theta[..., 0], np.asarray(t, dtype=np.float64))
    small = np.abs(b[..., 0]) < _SMALL_BETA
    if small.any():  # the series a (c + b (c^2 - 1) / 2)
        c = f[small]
        f[small] = a[small] * (c + b[small] * (c * c - 1.0) / 2.0)
        f[~small] = _impulse(f[~small], a[~small], b[~small])
    else:
        _impulse(f, a, b)
    np.maximum(f, -a, out=f)  # only rounding can leave [-a, a]
    return np.minimum(f, a, out=f)


def _impulse(c: NDArray, a: NDArray, b: NDArray) -> NDArray:
    """a N(b) [exp(b c) + C(b)] of Eq. 1 in place of c (..., T), for a, b (..., 1), |b| > 0:
    a s - (2 a s / expm1(-2 |b|)) expm1(b c - |b|), s = sign(b)."""
    a_signed = a * np.sign(b)
    b_abs = np.abs(b)
    c *= b
    c -= b_abs
    np.expm1(c, out=c)
    c *= 2.0 * a_signed / np.expm1(-2.0 * b_abs)
    return np.subtract(a_signed, c, out=c)


def evaluate(params: NDArray, t: NDArray, signal: SignalConfig) -> NDArray:
    """Signal values f_j(t) of every joint at every time, Eq. 1: (..., T, J) in rad, each
    column within [-a_j, a_j]; `joint_major` transposed (params (..., J, 4), t (T,) in s)."""
    return np.swapaxes(joint_major(params, t, signal), -1, -2)


def targets(params: NDArray, t: NDArray, signal: SignalConfig, *, center: NDArray,
            lower: NDArray, upper: NDArray) -> NDArray:
    """Servo targets center_j + f_j(t) clipped to [lower_j, upper_j]: (..., T, J)
    C-contiguous, in rad, for params (..., J, 4) as in `joint_major` and center, lower,
    upper (J,) in rad."""
    f = joint_major(params, t, signal)
    f += center[:, None]
    np.maximum(f, lower[:, None], out=f)
    np.minimum(f, upper[:, None], out=f)
    return np.ascontiguousarray(np.swapaxes(f, -1, -2))


def servo_targets(params: NDArray, n_steps: int, timestep: float, signal: SignalConfig, *,
                  center: NDArray, joint_range: NDArray) -> NDArray:
    """The one path from joint parameters to servo targets, for learning, the gait choice,
    replays and videos: (..., T, J) targets of params (..., J, 4) at t = k timestep for the
    T = n_steps physics steps (the control of step k, s), center (J,) rad, clipped to
    joint_range (J, 2) rad."""
    return targets(params, np.arange(n_steps) * timestep, signal, center=center,
                   lower=joint_range[:, 0], upper=joint_range[:, 1])


def gait_period(params: NDArray) -> NDArray:
    """(...) s, the period 2 pi / omega of the slowest joint of params (..., J, >= 2) (column 1
    omega, rad/s): the gait's period when one frequency drives every joint."""
    return 2.0 * np.pi / np.asarray(params)[..., 1].min(axis=-1)
