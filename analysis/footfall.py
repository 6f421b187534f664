"""Footfalls: feet's floor contacts per physics step -> duty factors, strides and phase lags.

Pure functions on arrays (feet.py reads the contacts from a replay). The quantities are
Hildebrand's (1965, 1989) for symmetrical and asymmetrical gaits:

- stance: a foot touches the floor. Contacts are debounced first: a lift-off or a touch
  shorter than `min_phase_s` (0.03 s) is a bounce or a scuff, not a swing or a step.
- touchdown: the first step of a stance; a leg's stride runs from one touchdown to the next.
- the analysis window: from `settle_s` (2 s, at most half the replay: the start from standing
  is not the gait) to the end; each leg's numbers are over its whole strides in it.
- stride period of a leg (s): (last touchdown - first touchdown) / strides.
- duty factor of a leg: the share of its whole strides it spends in stance.
- phase lag of a leg: its touchdown after the reference leg's, as a fraction of the reference
  leg's stride in which it falls, circular mean over its touchdowns, in [0, 1). A leg that
  does not touch down once per reference stride (1 +- `RATE_TOLERANCE`, 0.2, on average over
  the window), or whose lags scatter (mean resultant length below `CONCENTRATION_MIN`, 0.8, a
  circular standard deviation of about 0.11 stride), has no lag: it does not step with the
  reference leg.

The reference leg is the front-left one where the legs have those roles (gait_pattern.py),
else the first leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

MIN_PHASE_S = 0.03  # s, shortest swing or stance that counts (shorter: bounce or scuff)
SETTLE_S = 2.0  # s, the start from standing left out (at most half the replay)
RATE_TOLERANCE = 0.2  # a leg's touchdowns per reference stride: 1 +- this
CONCENTRATION_MIN = 0.8  # mean resultant length of a leg's lags (1: the same every stride)


@dataclass(frozen=True)
class LegStride:
    """One leg's footfall numbers over the analysis window (None: not measurable)."""

    name: str
    strides: int  # whole strides in the window
    stride_s: float | None  # s, mean stride period (None with no whole stride)
    duty: float | None  # stance share of the whole strides (None with no whole stride)
    lag: float | None  # touchdown after the reference leg's, fraction of a stride, [0, 1)
    concentration: float | None  # mean resultant length of the lags, (0, 1]
    per_stride: float | None  # touchdowns per stride of the reference leg
    note: str = ""  # why a number is missing


@dataclass(frozen=True)
class Footfall:
    """The footfall analysis of one replay: L legs, S + 1 states (start, then every step)."""

    dt: float  # s, physics step
    stance: NDArray[np.bool_]  # (S + 1, L) debounced stance of each leg after each step
    start_s: float  # s, start of the analysis window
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
    """Step indices k >= max(first, 1) where stance (S,) begins (stance[k] and not
    stance[k - 1])."""
    k = np.flatnonzero(stance[1:] & ~stance[:-1]) + 1
    return k[k >= first]


def circular_mean(fractions: NDArray[np.float64]) -> tuple[float, float]:
    """(mean in [0, 1), mean resultant length in [0, 1]) of phases given as fractions of a
    cycle (N,), N >= 1: the angle and length of mean(exp(2 pi i x))."""
    z = np.mean(np.exp(2j * np.pi * fractions))
    return float(np.angle(z) / (2 * np.pi) % 1.0), float(abs(z))


def leg_lags(leg_down: NDArray[np.int_], ref_down: NDArray[np.int_]) -> NDArray[np.float64]:
    """Lag of each of one leg's touchdowns (steps) inside the reference leg's whole strides:
    (t - ref_down[k]) / (ref_down[k + 1] - ref_down[k]) for the stride k it falls in, in
    [0, 1). ref_down: (n + 1,) the reference leg's touchdowns, sorted."""
    which = np.searchsorted(ref_down, leg_down, side="right") - 1  # stride of each touchdown
    inside = (which >= 0) & (which < len(ref_down) - 1)
    k, down = which[inside], leg_down[inside]
    return ((down - ref_down[k]) / (ref_down[k + 1] - ref_down[k])).astype(np.float64)


def analyse(contact: NDArray[np.bool_], dt: float, names: tuple[str, ...], reference: int, *,
            settle_s: float = SETTLE_S, min_phase_s: float = MIN_PHASE_S) -> Footfall:
    """Footfall numbers of contact (S + 1, L): whether each leg's foot touches the floor at
    the start and after each physics step of dt (s). names: (L,) leg names; reference: the
    leg whose touchdowns the lags are measured from."""
    contact = np.asarray(contact, dtype=bool)
    if contact.ndim != 2 or contact.shape[1] != len(names):
        raise ValueError(f"contact: expected shape (S, {len(names)}), got {contact.shape}")
    if not 0 <= reference < len(names):
        raise ValueError(f"reference: expected a leg index < {len(names)}, got {reference}")
    stance = debounce(contact, max(1, round(min_phase_s / dt)))
    first = round(min(settle_s, 0.5 * (len(stance) - 1) * dt) / dt)
    downs = [touchdowns(stance[:, leg], first) for leg in range(len(names))]
    ref_down = downs[reference]
    legs = []
    for leg, name in enumerate(names):
        down = downs[leg]
        strides = max(len(down) - 1, 0)
        if strides == 0:
            always = bool(stance[first:, leg].all())
            note = ("never lifts off" if always else
                    "never touches the floor" if not stance[first:, leg].any() else
                    "fewer than one whole stride")
            legs.append(LegStride(name, 0, None, None, None, None, None, note))
            continue
        span = stance[down[0]:down[-1], leg]
        stride_s = float((down[-1] - down[0]) * dt / strides)
        duty = float(span.mean())
        if leg == reference:
            legs.append(LegStride(name, strides, stride_s, duty, 0.0, 1.0, 1.0))
            continue
        n_ref = len(ref_down) - 1
        lags = leg_lags(down, ref_down)
        per_stride = len(lags) / n_ref if n_ref else 0.0
        lag = concentration = None
        note = ""
        if n_ref == 0:
            note = "the reference leg has no whole stride"
        elif abs(per_stride - 1.0) > RATE_TOLERANCE:
            note = (f"touches down {per_stride:.2f} times per stride of the reference leg "
                    f"(1 +- {RATE_TOLERANCE} needed)")
        else:
            lag, concentration = circular_mean(lags)
            if concentration < CONCENTRATION_MIN:
                note = (f"its lags scatter (concentration {concentration:.2f}, at least "
                        f"{CONCENTRATION_MIN} needed)")
                lag = None
        legs.append(LegStride(name, strides, stride_s, duty, lag, concentration, per_stride, note))
    return Footfall(dt=dt, stance=stance, start_s=first * dt, reference=reference,
                    legs=tuple(legs))
