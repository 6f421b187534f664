"""Footfalls: feet's floor contacts per physics step -> duty factors, strides and phase lags.

Pure functions on arrays (feet.py reads the contacts from a replay). The quantities are
Hildebrand's (1965, 1989) for symmetrical and asymmetrical gaits:

- stance: a foot touches the floor. Contacts are debounced first: a lift-off or a touch
  shorter than `min_phase_s` (0.03 s) is a bounce or a scuff, not a swing or a step.
- touchdown: the first step of a stance that lasts at least half (`STEP_SHARE`) the leg's
  median stance; a shorter one is a scuff (stance for the duty factor, not a step). Real
  gaits have both: a trot's hind feet stood 0.08 s a stride and scuffed for 0.03 s in one
  stride of five; a double step (two stances a stride) has stances alike.
- the stride: the gait's period T, the period of the servo targets (signals.gait_period:
  every joint is driven at one frequency), or, when not given, the median over the legs of
  each leg's mean time between touchdowns.
- the analysis window: the whole strides from `settle_s` (2 s, at most half the replay: the
  start from standing is not the gait) to the end.
- a leg's stride period (s): (last touchdown - first touchdown) / (touchdowns - 1) in the
  window, its own rhythm, reported beside T.
- duty factor of a leg: the share of the window it spends in stance.
- phase lag of a leg, a fraction of a stride in [0, 1): its touchdown after the reference
  leg's. A stance's phase is read from the first Fourier harmonic of the leg's stance signal
  s(t) at the stride frequency, per stride k: z_k = sum over the stride of s(t) exp(2 pi i
  t / T), whose angle is the phase of the stance's middle; its circular mean over the strides
  minus half the duty factor is the touchdown's phase (exact for one stance per stride; a brief
  scuff moves it little, unlike a touchdown count). The lag is the leg's touchdown phase minus
  the reference leg's. A leg that does not touch down once per stride (1 +- `RATE_TOLERANCE`,
  0.2, on average over the window), or whose stride phases scatter (mean resultant length of
  the z_k / |z_k| below `CONCENTRATION_MIN`, 0.8, a circular standard deviation of about 0.11
  stride), has no lag: it does not step with the gait.

The reference leg is the front-left one where the legs have those roles (gait_pattern.py),
else the first leg.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

MIN_PHASE_S = 0.03  # s, shortest swing or stance that counts (shorter: bounce or scuff)
SETTLE_S = 2.0  # s, the start from standing left out (at most half the replay)
STEP_SHARE = 0.5  # a step's stance lasts at least this share of the leg's median stance
RATE_TOLERANCE = 0.2  # a leg's touchdowns per stride: 1 +- this
CONCENTRATION_MIN = 0.8  # mean resultant length of a leg's stride phases (1: all alike)


@dataclass(frozen=True)
class LegStride:
    """One leg's footfall numbers over the analysis window (None: not measurable)."""

    name: str
    strides: int  # whole strides (of the gait's period) in the window
    stride_s: float | None  # s, the leg's own mean time between touchdowns
    duty: float | None  # stance share of the window (None: no stance or no whole stride)
    lag: float | None  # touchdown after the reference leg's, fraction of a stride, [0, 1)
    concentration: float | None  # mean resultant length of the stride phases, [0, 1]
    per_stride: float | None  # touchdowns per stride (of the gait's period)
    note: str = ""  # why a number is missing


@dataclass(frozen=True)
class Footfall:
    """The footfall analysis of one replay: L legs, S + 1 states (start, then every step)."""

    dt: float  # s, physics step
    stance: NDArray[np.bool_]  # (S + 1, L) debounced stance of each leg after each step
    start_s: float  # s, start of the analysis window
    period_s: float | None  # s, the stride: the gait's period (or estimated); None: no steps
    reference: int  # index of the reference leg
    legs: tuple[LegStride, ...]  # (L,)

    @property
    def lags(self) -> tuple[float | None, ...]:
        return tuple(leg.lag for leg in self.legs)

    @property
    def duties(self) -> tuple[float | None, ...]:
        return tuple(leg.duty for leg in self.legs)


def debounce(contact: NDArray[np.bool_], min_steps: int) -> NDArray[np.bool_]:
    """(S, L) contacts with interior swings, then stances, shorter than min_steps steps
    removed (a swing filled, a stance dropped): bounces and scuffs are not steps."""
    out = np.array(contact, dtype=bool, copy=True)
    for leg in range(out.shape[1]):
        for value in (False, True):  # fill short swings first, then drop short touches
            column = out[:, leg]
            edges = np.flatnonzero(np.diff(column.astype(np.int8))) + 1
            starts = np.concatenate([[0], edges])
            ends = np.concatenate([edges, [column.size]])
            for a, b in zip(starts, ends):
                interior = a > 0 and b < column.size
                if column[a] == value and interior and b - a < min_steps:
                    column[a:b] = not value
    return out


def touchdowns(stance: NDArray[np.bool_], first: int) -> NDArray[np.int_]:
    """Step indices k >= max(first, 1) where a step begins in stance (S,): a stance (stance[k]
    and not stance[k - 1]) at least `STEP_SHARE` of the median stance from `first` on long.
    Shorter ones are scuffs: stance for the duty factor, not steps."""
    k = np.flatnonzero(stance[1:] & ~stance[:-1]) + 1
    k = k[k >= first]
    if len(k) == 0:
        return k
    ends = np.append(np.flatnonzero(stance[:-1] & ~stance[1:]) + 1, len(stance))
    lengths = ends[np.searchsorted(ends, k)] - k  # to the first swing step after each
    return k[lengths >= STEP_SHARE * np.median(lengths)]


def circular_mean(fractions: NDArray[np.float64]) -> tuple[float, float]:
    """(mean in [0, 1), mean resultant length in [0, 1]) of phases given as fractions of a
    cycle (N,), N >= 1: the angle and length of mean(exp(2 pi i x))."""
    z = np.mean(np.exp(2j * np.pi * fractions))
    return float(np.angle(z) / (2 * np.pi) % 1.0), float(abs(z))


def stance_phases(stance: NDArray[np.bool_], first: int, steps_per_stride: float,
                  n_strides: int) -> NDArray[np.complex128]:
    """(n_strides,) z_k = sum of stance (S,) * exp(2 pi i k' / steps_per_stride) over the
    steps k' of stride k, the strides starting at step `first`: the angle of z_k is the phase
    (rad) of the middle of the stride's stance (0 where the leg never touches in it)."""
    end = first + round(n_strides * steps_per_stride)
    steps = np.arange(first, end)
    weights = stance[first:end] * np.exp(2j * np.pi * steps / steps_per_stride)
    stride_of = np.minimum(((steps - first) / steps_per_stride).astype(int), n_strides - 1)
    return np.bincount(stride_of, weights.real, n_strides) + 1j * np.bincount(
        stride_of, weights.imag, n_strides)


def analyse(contact: NDArray[np.bool_], dt: float, names: tuple[str, ...], reference: int, *,
            period_s: float | None = None, settle_s: float = SETTLE_S,
            min_phase_s: float = MIN_PHASE_S) -> Footfall:
    """Footfall numbers of contact (S + 1, L): whether each leg's foot touches the floor at
    the start and after each physics step of dt (s). names: (L,) leg names; reference: the
    leg whose touchdown the lags are measured from; period_s: the stride (s), the gait's
    period (None: estimated from the touchdowns)."""
    contact = np.asarray(contact, dtype=bool)
    if contact.ndim != 2 or contact.shape[1] != len(names):
        raise ValueError(f"contact: expected shape (S, {len(names)}), got {contact.shape}")
    if not 0 <= reference < len(names):
        raise ValueError(f"reference: expected a leg index < {len(names)}, got {reference}")
    stance = debounce(contact, max(1, round(min_phase_s / dt)))
    first = round(min(settle_s, 0.5 * (len(stance) - 1) * dt) / dt)
    downs = [touchdowns(stance[:, leg], first) for leg in range(len(names))]
    own = [(d[-1] - d[0]) * dt / (len(d) - 1) if len(d) > 1 else None for d in downs]
    if period_s is None:
        known = [p for p in own if p is not None]
        period_s = float(np.median(known)) if known else None
    per = None if period_s is None else period_s / dt  # steps per stride
    n_strides = 0 if per is None else int((len(stance) - first) // per)
    legs = []
    touchdown_phase = []
    for leg, name in enumerate(names):
        down = downs[leg]
        window = stance[first:first + round(n_strides * per)] if n_strides else stance[:0]
        in_window = down[down < first + n_strides * per] if n_strides else down[:0]
        if n_strides == 0 or len(in_window) == 0:
            note = ("never lifts off" if stance[first:, leg].all() else
                    "never touches the floor" if not stance[first:, leg].any() else
                    "fewer than one whole stride")
            legs.append(LegStride(name, n_strides, own[leg], None, None, None, None, note))
            touchdown_phase.append(None)
            continue
        duty = float(window[:, leg].mean())
        per_stride = len(in_window) / n_strides
        z = stance_phases(stance[:, leg], first, per, n_strides)
        middle, concentration = circular_mean(np.angle(z[z != 0]) / (2 * np.pi))
        concentration *= np.count_nonzero(z) / n_strides  # a stride without stance: 0
        note = ""
        if abs(per_stride - 1.0) > RATE_TOLERANCE:
            note = (f"touches down {per_stride:.2f} times per stride (1 +- {RATE_TOLERANCE} "
                    "needed)")
        elif concentration < CONCENTRATION_MIN:
            note = (f"its stride phases scatter (concentration {concentration:.2f}, at least "
                    f"{CONCENTRATION_MIN} needed)")
        touchdown_phase.append(None if note else (middle - duty / 2) % 1.0)
        legs.append(LegStride(name, n_strides, own[leg], duty, None, concentration, per_stride,
                              note))
    ref = touchdown_phase[reference]
    legs = [replace(leg, lag=None if ref is None or phase is None else (phase - ref) % 1.0,
                    note=leg.note or ("" if phase is None or ref is not None else
                                      "the reference leg has no lag"))
            for leg, phase in zip(legs, touchdown_phase)]
    return Footfall(dt=dt, stance=stance, start_s=first * dt, period_s=period_s,
                    reference=reference, legs=tuple(legs))
