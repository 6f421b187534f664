"""Feet on the floor in the learning episodes, and how far their pattern is from a style's.

With a style (style=NAME) the phase offsets of the signals are the style's, but the feet need
not follow them: a foot whose leg swings through the vertical twice per stride touches down
twice (a double step, no footfall pattern at all), and a compliant body can pull the
touchdowns away from the signals' lags. The footfall term (cost.py, weight cost.w_footfall)
scores what the feet do, with the quantities the footfall analysis (analysis/footfall.py)
classifies by:

- stance s_l(t) of leg l: its foot (every geom on its last joint's body subtree) touches the
  floor (a world-body geom) at a distance of at most the contact's margin less its gap (<= 0
  with zero margins; analysis/feet.py). MuJoCo's contact sensor reports it at every physics
  step (the smallest distance of the contacts it finds), so stepping needs no Python;
  the sensors do not change the physics (bitwise), and a step's reading is of the state
  before that step.
- the window: the whole gait periods T (the signals' common period) of the episode's second
  half, ending at its end (as rollout.period_trend's trends); the start from standing is no
  gait.
- each leg's first harmonic over the window, z_l = mean_t s_l(t) exp(2 pi i t / T), and its
  duty factor D_l = mean_t s_l(t). One stance per stride at the same phase in every stride
  gives |z_l| = sin(pi D_l) / pi, its largest value for that duty; two stances per stride
  half a stride apart give z_l = 0. Hence
      u_l = z_l pi / sin(pi D_l) exp(-2 pi i (D_l / 2 + L_l)),   |u_l| <= 1,
  whose angle is the leg's touchdown phase (the stance's middle less half the stance) minus
  the style's lag L_l for the leg's role (gait_patterns: after the front-left leg's), and
  whose length is 1 only for one stance per stride at one phase (0 for a foot that never
  touches or never lifts).
- the error  e = 1 - |mean_l u_l|  in [0, 1]: 0 when every leg steps once per stride, at the
  style's lag from the others; plus, for a style with a least mean duty factor (walks),
  max(0, min_duty + DUTY_MARGIN - mean_l D_l).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.creatures import Creature, subtree_geoms
from evogen_dist.creatures.geometry import can_collide
from evogen_dist.gait_patterns import style_min_duty
from evogen_dist.rollout import whole_periods
from evogen_dist.styles import role_lags

DUTY_MARGIN = 0.05  # a walk's mean duty factor is asked to exceed its floor by this much
_FOUND = 1 << int(mujoco.mjtConDataField.mjCONDATA_FOUND)
_DIST = 1 << int(mujoco.mjtConDataField.mjCONDATA_DIST)
_MIN_DIST = 1  # the contact sensor's reduce mode: the contact of the smallest distance


@dataclass(frozen=True)
class FootfallTarget:
    """What the footfall term measures: F feet and the style's pattern for them.

    sensors: (F,) sensordata address of each foot's contact sensor (found, then distance).
    reach: (F,) m, the distance up to which each foot's contacts count (`contact_reach`).
    lags: (F,) the style's touchdown lag of each foot's leg (fraction of a stride, after the
        front-left leg's); legs without a role (on the midline) are not among the F.
    min_duty: the least mean duty factor the style asks for (walks), or None.
    """

    sensors: NDArray[np.int_]
    reach: NDArray[np.float64]
    lags: NDArray[np.float64]
    min_duty: float | None

    def contacts(self, sensordata: NDArray) -> NDArray[np.bool_]:
        """(..., F) whether each foot touches the floor, from sensordata (..., nsensordata)."""
        found = sensordata[..., self.sensors]
        return (found > 0) & (sensordata[..., self.sensors + 1] <= self.reach)

    def error(self, contact: NDArray[np.bool_], dt: float, period: float | None) -> float:
        """e in [0, 1] (plus a walk's duty shortfall; module docstring) of contact (S, F): each
        foot's floor contact at S physics steps of dt s, of a gait with `period` s. 1 when the
        episode's second half holds no whole period."""
        steps = len(contact)
        k, per = whole_periods(steps, dt, period)
        if k == 0:
            return 1.0
        window = contact[steps - round(k * per):]
        t = np.arange(steps - len(window), steps) * (2.0 * math.pi / per)  # rad of the stride
        duty = window.mean(axis=0)  # (F,)
        z = np.exp(1j * t) @ window / len(window)  # (F,) first harmonics
        stepping = (duty > 0.0) & (duty < 1.0)
        u = np.zeros(len(duty), dtype=np.complex128)
        d = duty[stepping]
        u[stepping] = (z[stepping] * math.pi / np.sin(math.pi * d)
                       * np.exp(-2j * math.pi * (d / 2 + self.lags[stepping])))
        error = 1.0 - float(abs(u.mean()))
        if self.min_duty is not None:
            error += max(0.0, self.min_duty + DUTY_MARGIN - float(duty.mean()))
        return error


def footfall_target(creature: Creature, model: mujoco.MjModel, style: str
                    ) -> tuple[mujoco.MjModel, FootfallTarget]:
    """The creature's model (compiled: `model`) with a contact sensor on each foot of a leg
    with a role, and the pattern of style `style` (a name of gait_patterns) for those feet;
    ConfigError as styles.role_lags."""
    roles, lags = role_lags(creature, model, style)
    spec = mujoco.MjSpec.from_string(creature.xml, assets=creature.assets)
    spec.assets = creature.assets
    legs = sorted(roles.values())
    for leg in legs:
        hinge = model.joint(creature.joint_names[creature.legs[leg].joints[-1]]).id
        sensor = spec.add_sensor(name=f"evogen_foot_{creature.legs[leg].name}",
                                 type=mujoco.mjtSensor.mjSENS_CONTACT,
                                 objtype=mujoco.mjtObj.mjOBJ_XBODY,  # the body's subtree
                                 objname=model.body(model.jnt_bodyid[hinge]).name,
                                 reftype=mujoco.mjtObj.mjOBJ_BODY, refname="world")
        sensor.intprm[0], sensor.intprm[1], sensor.intprm[2] = _FOUND | _DIST, _MIN_DIST, 1
    sensed = spec.compile()
    first = model.nsensor
    sensors = sensed.sensor_adr[first:first + len(legs)].astype(np.int_)
    role_of = {i: role for role, i in roles.items()}
    reach = np.array([contact_reach(sensed, int(sensed.sensor_objid[first + k]))
                      for k in range(len(legs))])
    return sensed, FootfallTarget(sensors=sensors, reach=reach,
                                  lags=np.array([lags[role_of[leg]] for leg in legs]),
                                  min_duty=style_min_duty(style, len(roles)))


def contact_reach(model: mujoco.MjModel, body: int) -> float:
    """m, the largest margin less gap (mjContact.includemargin) of the pairs of a geom on
    `body`'s subtree and a world-body geom that can collide: a foot sensor's smallest distance
    within it is a contact the solver acts on (exact where the gaps are 0, as in every model
    we know; explicit <pair> margins are not read)."""
    foot = subtree_geoms(model, body)
    floor = np.flatnonzero(model.geom_bodyid == 0)
    reach = [max(model.geom_margin[g], model.geom_margin[f])
             - max(model.geom_gap[g], model.geom_gap[f])
             for g in foot for f in floor if can_collide(model, g, f)]
    return float(max(reach, default=0.0))
