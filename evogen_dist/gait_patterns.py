"""The named footfall patterns and the legs' roles: what `style=NAME` asks for and what the
footfall analysis (evogen_dist.analysis.gait_pattern, whose docstring has the rules and their
sources) recognises.

Roles. A leg is left (+1) or right (-1) by the side of its hip (creatures.Leg.side), and
front, middle or hind by its hip's position along the body's forward (x) axis at the start
pose: bipeds L R; quadrupeds LF RF LH RH; hexapods LF LM LH RF RM RH (F front, M middle, H
hind). A limb on the midline (a tail) has no role and no part in a pattern; bodies with other
legs (three on one side and one on the other, two hips at the same x) have no roles.

A pattern is each role's touchdown lag after the front-left (left) leg's, as a fraction of a
stride (Hildebrand's convention).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures import Leg

# How far (circular distance, fraction of a stride) each leg may be from a template's lag,
# about Hildebrand's class width. Any two templates of a body with other lags differ by at
# least 1/4 at some leg (trot and walk; ripple and wave by 1/3 at LH), more than twice this:
# no gait is near two templates.
TOLERANCE = 0.1
GALLOP_SPLIT = 0.05  # least left-right lag in a pair that counts as split (fraction of a stride)
WALK_DUTY = 0.5  # a walk's mean duty factor is above this (Hildebrand; Alexander)

@dataclass(frozen=True)
class Template:
    """A named footfall pattern: the touchdown lag of each role after the first role's."""

    name: str
    variant: str
    lags: dict[str, float]
    min_duty: float | None = None  # mean duty factor must exceed this
    tolerance: float = TOLERANCE


def circular_distance(a: float, b: float) -> float:
    """|a - b| on a cycle of 1, in [0, 0.5]."""
    d = (a - b) % 1.0
    return min(d, 1.0 - d)


TEMPLATES: dict[int, tuple[Template, ...]] = {
    4: (
        Template("pronk", "", {"LF": 0, "RF": 0, "LH": 0, "RH": 0}),
        Template("bound", "", {"LF": 0, "RF": 0, "LH": 0.5, "RH": 0.5}),
        Template("trot", "", {"LF": 0, "RF": 0.5, "LH": 0.5, "RH": 0}),
        Template("pace", "", {"LF": 0, "RF": 0.5, "LH": 0, "RH": 0.5}),
        Template("walk", "lateral sequence", {"LF": 0, "RF": 0.5, "LH": 0.75, "RH": 0.25},
                 WALK_DUTY),
        Template("walk", "diagonal sequence", {"LF": 0, "RF": 0.5, "LH": 0.25, "RH": 0.75},
                 WALK_DUTY),
    ),
    6: tuple(
        Template(name, "", {"LF": 0, "LM": -d % 1, "LH": -2 * d % 1, "RF": 0.5,
                            "RM": (0.5 - d) % 1, "RH": (0.5 - 2 * d) % 1})
        for name, d in (("tripod", 1 / 2), ("ripple", 1 / 3), ("wave", 1 / 6))),
    2: (
        Template("walk", "", {"L": 0, "R": 0.5}, WALK_DUTY),
        Template("run", "", {"L": 0, "R": 0.5}),
        Template("hop", "", {"L": 0, "R": 0}),
    ),
}


@dataclass(frozen=True)
class LegPlace:
    """Where a leg is on the body: side and hip position."""

    name: str
    side: int  # +1 left, -1 right, 0 midline
    hip_x: float  # m, the hip along the body's forward axis (root frame) at the start pose



def leg_places(model: mujoco.MjModel, legs: Sequence[Leg], joint_names: Sequence[str],
               qpos: NDArray[np.float64]) -> list[LegPlace]:
    """(L,) each leg's side and hip x (m, in the frame of the creature's root body) at the
    pose qpos (nq,); joint_names: (J,) the names the legs' joint indices refer to."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    places = []
    for leg in legs:
        hip = model.joint(joint_names[leg.joints[0]]).id
        root = int(model.body_rootid[model.jnt_bodyid[hip]])
        offset = data.xanchor[hip] - data.xpos[root]
        x = float((data.xmat[root].reshape(3, 3).T @ offset)[0])
        places.append(LegPlace(leg.name, leg.side, x))
    return places


def leg_roles(legs: Sequence[LegPlace]) -> tuple[dict[str, int] | None, str]:
    """(role -> index into legs, "") or (None, why the legs have no roles); legs on the
    midline get none."""
    left = sorted((i for i, leg in enumerate(legs) if leg.side > 0),
                  key=lambda i: -legs[i].hip_x)
    right = sorted((i for i, leg in enumerate(legs) if leg.side < 0),
                   key=lambda i: -legs[i].hip_x)
    if len(left) != len(right) or len(left) not in (1, 2, 3):
        return None, (f"{len(left)} legs on the left and {len(right)} on the right: patterns "
                      "are defined for 2, 4 or 6 legs, half on each side")
    for side in (left, right):
        for front, hind in zip(side, side[1:]):
            if not legs[front].hip_x > legs[hind].hip_x:
                return None, (f"legs {legs[front].name} and {legs[hind].name} have their hips "
                              "at the same x: no front and hind")
    names = {1: ("",), 2: ("F", "H"), 3: ("F", "M", "H")}[len(left)]
    roles = {f"L{n}": i for n, i in zip(names, left)} | {f"R{n}": i for n, i in zip(names, right)}
    return roles, ""


# Gallops are a family (analysis.gait_pattern's rule); as styles, Hildebrand's (1977) typical
# ones: the fore and the hind pair each land 0.15 of a stride apart, half a stride between.
GALLOPS = {
    "gallop_transverse": {"LF": 0.0, "RF": 0.15, "LH": 0.5, "RH": 0.65},
    "gallop_rotary": {"LF": 0.0, "RF": 0.85, "LH": 0.5, "RH": 0.65},
}


def style_lags(name: str, n_legs: int) -> dict[str, float] | None:
    """Each role's touchdown lag (fraction of a stride) of the style `name` for a body of
    n_legs legs: a template's (walk: the lateral sequence for quadrupeds), or a gallop's; None
    if there is no such style for that many legs."""
    if n_legs == 4 and name in GALLOPS:
        return GALLOPS[name]
    return next((dict(t.lags) for t in TEMPLATES.get(n_legs, ()) if t.name == name), None)


def style_min_duty(name: str, n_legs: int) -> float | None:
    """The least mean duty factor the style `name` of a body of n_legs legs asks for (walks:
    the template's, as the classifier's), else None."""
    return next((t.min_duty for t in TEMPLATES.get(n_legs, ()) if t.name == name), None)


def style_names(n_legs: int) -> list[str]:
    """The styles defined for bodies of n_legs legs."""
    names = dict.fromkeys(t.name for t in TEMPLATES.get(n_legs, ()))
    return [*names, *(GALLOPS if n_legs == 4 else ())]


def front_left(roles: dict[str, int]) -> int:
    """The leg whose touchdown the patterns' lags are after: LF, or L for bipeds."""
    return roles["LF"] if "LF" in roles else roles["L"]
