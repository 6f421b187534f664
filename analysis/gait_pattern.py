"""Which gait: the footfall pattern the legs' lags and duty factors make.

Roles (evogen_dist.gait_patterns, where the templates below are kept, one table for this
classifier and for `style=NAME`): a leg is left or right by its hip's side, front, middle or
hind by its hip's x along the body at the start pose; patterns are defined for 2, 4 and 6
legs, half on each side (bipeds L R; quadrupeds LF RF LH RH; hexapods LF LM LH RF RM RH).
A limb on the midline (a tail) takes no part; other bodies (3 legs left and 1 right, hips at
the same x) get no pattern.

Patterns, from each leg's touchdown lag after the front-left foot (a fraction of a stride,
footfall.py) and its duty factor (Hildebrand 1965, 1976, 1989; Alexander 1984, "The gaits
of bipedal and quadrupedal animals"; for hexapods Wilson 1966, "Insect walking"). A pattern
is a template of lags; the gait is the template whose lags every leg is within 0.1 of
(`TOLERANCE`, circular distance, fraction of a stride; any two templates differ by more than
twice that at some leg, so no gait is near two):

    quadruped (tolerance 0.1)     LF   RF   LH    RH    also
      pronk (all in phase)        0    0    0     0
      bound (pairs in phase)      0    0    0.5   0.5
      trot (diagonals in phase)   0    0.5  0.5   0
      pace (ipsilaterals)         0    0.5  0     0.5
      walk, lateral sequence      0    0.5  0.75  0.25  mean duty > 0.5
      walk, diagonal sequence     0    0.5  0.25  0.75  mean duty > 0.5
    hexapod (tolerance 0.1)       LF   LM   LH    RF   RM   RH
      tripod                      0    1/2  0     1/2  0    1/2
      ripple                      0    2/3  1/3   1/2  1/6  5/6
      wave                        0    5/6  2/3   1/2  1/3  1/6
    biped (tolerance 0.1)         L    R
      walk (alternating)          0    0.5              mean duty > 0.5
      run (alternating)           0    0.5              otherwise
      hop (in phase)              0    0

A walk's lateral lag (the fore foot's touchdown after the hind foot's on the same side) of
0.25 is Hildebrand's singlefoot; with the tolerance the walk covers lateral lags 0.15-0.35
(and 0.65-0.85 for the diagonal sequence), trot 0.4-0.6 and pace 0.9-0.1. The hexapods'
templates are metachronal waves (Wilson 1966): on each side the legs step hind to front, each
a lag d before the one behind it (tripod d = 1/2, ripple 1/3, wave 1/6), and the two sides
alternate (1/2).

Asymmetrical quadruped gaits (Hildebrand 1977): when no template fits, a gait whose left and
right feet land apart by more than `GALLOP_SPLIT` (0.05) and less than 0.5 - 0.1 of a stride
in both the fore and the hind pair is a gallop: transverse when the same side leads in both
pairs (LH RH LF RF), rotary when the lead changes sides (LH RH RF LF).

"unclassified" comes with its reason: no roles, a leg without a lag (it does not step once
per stride with the others), or the nearest template and how far it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from evogen_dist.gait_patterns import (GALLOP_SPLIT, TOLERANCE, TEMPLATES, LegPlace,
                                       circular_distance, front_left, leg_roles)


@dataclass(frozen=True)
class Pattern:
    """The classified gait: a template's name ("trot"), or "unclassified" with the reason."""

    name: str
    variant: str = ""  # "lateral sequence", "transverse", ...
    reason: str = ""  # why it is this pattern, or why none

    @property
    def label(self) -> str:
        return f"{self.name} ({self.variant})" if self.variant else self.name


def reference_leg(legs: Sequence[LegPlace]) -> int:
    """The leg lags are measured from: front-left (left, for bipeds), else the first."""
    roles, _ = leg_roles(legs)
    return 0 if roles is None else front_left(roles)


def _signed(x: float) -> float:
    """x on a cycle of 1, in [-0.5, 0.5)."""
    return (x + 0.5) % 1.0 - 0.5


def classify(legs: Sequence[LegPlace], lags: Sequence[float | None],
             duties: Sequence[float | None], notes: Sequence[str] = ()) -> Pattern:
    """The pattern of legs (L,) with touchdown lags (L,) after any one reference leg
    (fractions of a stride) and duty factors (L,); None where a leg has none, notes (L,)
    saying why. Legs on the midline are left out, with their numbers."""
    roles, why = leg_roles(legs)
    if roles is None:
        return Pattern("unclassified", reason=why)
    for i in sorted(roles.values()):
        if lags[i] is None or duties[i] is None:
            note = notes[i] if i < len(notes) and notes[i] else "no lag"
            return Pattern("unclassified", reason=f"leg {legs[i].name}: {note}")
    first = front_left(roles)
    phase = {role: (lags[i] - lags[first]) % 1.0 for role, i in roles.items()}
    duty = sum(duties[i] for i in roles.values()) / len(roles)
    misses = []
    for template in TEMPLATES[len(roles)]:
        worst = max(phase, key=lambda r: circular_distance(phase[r], template.lags[r]))
        off = circular_distance(phase[worst], template.lags[worst])
        if off > template.tolerance:
            misses.append((off, template, f"off by {off:.3f} at {legs[roles[worst]].name}"))
        elif template.min_duty is not None and not duty > template.min_duty:
            misses.append((off, template, f"mean duty {duty:.2f} <= {template.min_duty}"))
        else:
            return Pattern(template.name, template.variant,
                           f"lags within {off:.3f} of the {template.name} template "
                           f"(tolerance {template.tolerance:.3g}), mean duty {duty:.2f}")
    if len(roles) == 4:
        gallop = _gallop(phase)
        if gallop is not None:
            return gallop
    _, template, miss = min(misses, key=lambda m: m[0])
    variant = f" ({template.variant})" if template.variant else ""
    return Pattern("unclassified", reason=f"nearest: {template.name}{variant}, {miss} "
                   f"(tolerance {template.tolerance:.3g})")


def _gallop(phase: dict[str, float]) -> Pattern | None:
    """A gallop, if the fore and the hind pair both land split (see the module docstring)."""
    fore = _signed(phase["RF"] - phase["LF"])
    hind = _signed(phase["RH"] - phase["LH"])
    split = [GALLOP_SPLIT < abs(x) < 0.5 - TOLERANCE for x in (fore, hind)]
    if not all(split):
        return None
    variant = "transverse" if (fore > 0) == (hind > 0) else "rotary"
    return Pattern("gallop", variant, f"left-right lags {abs(fore):.2f} (fore) and "
                   f"{abs(hind):.2f} (hind) of a stride, leads on "
                   f"{'the same side' if variant == 'transverse' else 'opposite sides'}")
