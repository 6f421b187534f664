"""The footfall of a replay: contacts (feet.py) -> numbers (footfall.py) -> pattern
(gait_pattern.py), as `evogen-analyze test` prints it and stores it in --json."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from evogen_dist import gait_patterns
from evogen_dist.analysis import feet, footfall, gait_pattern
from evogen_dist.analysis.gait_pattern import Pattern
from evogen_dist.gait_patterns import LegPlace


@dataclass(frozen=True)
class FootfallReport:
    """A replay's footfall numbers, the legs' places and roles, and the pattern."""

    footfall: footfall.Footfall
    places: tuple[LegPlace, ...]  # (L,)
    roles: dict[str, int] | None  # role (LF, RH, ...) -> leg index; None without roles
    pattern: Pattern

    def role_of(self, leg: int) -> str:
        return next((r for r, i in (self.roles or {}).items() if i == leg), "")

    def as_dict(self) -> dict:
        """The JSON form: pattern, reference leg, and per leg role, side, hip x (m), duty,
        stride period (s), lag (fraction of a stride) and why a number is missing."""
        f = self.footfall
        duties = [d for d in f.duties if d is not None]
        return {
            "pattern": self.pattern.name, "variant": self.pattern.variant,
            "reason": self.pattern.reason, "reference_leg": f.legs[f.reference].name,
            "start_s": f.start_s, "mean_duty": float(np.mean(duties)) if duties else None,
            "stride_s": f.period_s,
            "legs": [{"name": leg.name, "role": self.role_of(i), "side": place.side,
                      "hip_x_m": place.hip_x, "duty": leg.duty, "stride_s": leg.stride_s,
                      "strides": leg.strides, "lag": leg.lag,
                      "concentration": leg.concentration, "per_stride": leg.per_stride,
                      "note": leg.note}
                     for i, (leg, place) in enumerate(zip(f.legs, self.places))],
        }


def footfall_report(body, states: NDArray[np.float64], qpos: NDArray[np.float64],
                    period_s: float) -> FootfallReport:
    """The footfall of a replay of `body` (analysis.body.Body) with states (S + 1, nstate)
    (the start, then after each step) of a gait of period_s (s); the legs' places are read
    at the pose qpos (nq,)."""
    model, legs, names = body.model, body.legs, body.joint_names
    places = tuple(gait_patterns.leg_places(model, legs, names, qpos))
    reference = gait_pattern.reference_leg(places)
    contacts = feet.floor_contacts(model, feet.foot_geoms(model, legs, names), states)
    numbers = footfall.analyse(contacts, body.timestep, tuple(p.name for p in places),
                               reference, period_s=period_s)
    roles, _ = gait_patterns.leg_roles(places)
    pattern = gait_pattern.classify(places, numbers.lags, numbers.duties,
                                    [leg.note for leg in numbers.legs])
    return FootfallReport(numbers, places, roles, pattern)


def format_footfall(report: dict) -> list[str]:
    """The test's footfall lines from FootfallReport.as_dict()."""
    def num(value: float | None, fmt: str) -> str:
        return "   -" if value is None else f"{value:{fmt}}"

    r = report
    stride = "" if r["stride_s"] is None else f", stride {r['stride_s']:.3f} s"
    duty = "" if r["mean_duty"] is None else f", mean duty {r['mean_duty']:.2f}"
    label = f"{r['pattern']} ({r['variant']})" if r["variant"] else r["pattern"]
    lines = [f"  footfall         {label}{stride}{duty} (from {r['start_s']:.1f} s; lags "
             f"after {r['reference_leg']}'s touchdown, fraction of a stride)",
             f"                   {r['reason']}"]
    for leg in r["legs"]:
        note = f"  {leg['note']}" if leg["note"] else ""
        lines.append(f"    {leg['name']:14s} {leg['role'] or '-':3s} duty {num(leg['duty'], '.2f')}"
                     f"  stride {num(leg['stride_s'], '.3f')} s  lag {num(leg['lag'], '.2f')}"
                     f"{note}")
    return lines
