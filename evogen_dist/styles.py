"""Styles by name: `style=trot` sets the legs' phase offsets to a footfall pattern.

The style's pattern (evogen_dist.gait_patterns: each role's touchdown lag L, a fraction of a
stride, after the front-left leg's) becomes the per-leg phase offsets of the copied legs of
the mirrored genome (sharing.py): a copied leg's signals are the reference leg's with theta +
phi, so they run phi / omega ahead of it, and its touchdown lags the reference leg's by
-phi / (2 pi) of a stride. Hence

    phi_leg = -2 pi (L_role(leg) - L_role(reference leg))    (rad, wrapped into [-pi, pi))

The roles (LF, RH, ...) come from the creature's geometry at its standing pose, so the built-in
bodies and the bring-your-own ones alike get them. `style.mode`:

- prior: the phase offsets stay learned; the CMA-ES mean starts at the style's
  (sharing.phase_prior). The search may leave the pattern where that pays. Needs learned
  phase offsets: sharing=mirrored, or per_joint with its default sharing.prior=mirrored.
- constraint: the offsets are fixed at the style's (sharing.phase=fixed,
  sharing.phase_offsets); the search never leaves the pattern of the signals (the feet may
  still fall out of it, if the body does not follow them). Needs sharing=mirrored, since
  per_joint's deviations would free the phases again.

Either way the signals' lags are not the feet's: a leg that swings through the vertical twice
a stride touches down twice, and the body's compliance moves touchdowns. So a styled run also
scores what the feet do, the footfall term (stance.py, weight cost.w_footfall; 0: none): one
touchdown per stride at the style's lags (and a walk's duty factor above its floor). Under
style.mode=prior the search may still leave the pattern, where what it gains pays that term.

The style is resolved once, on rank 0 before the run starts; the run file's config holds the
resulting offsets, so replays and resumes need no style.
"""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco

from evogen_dist.config import Config, ConfigError
from evogen_dist.creatures import Creature, build_creature
from evogen_dist.gait_patterns import leg_places, leg_roles, style_lags, style_names


def role_lags(creature: Creature, model: mujoco.MjModel, name: str
              ) -> tuple[dict[str, int], dict[str, float]]:
    """(role -> index into creature.legs, role -> touchdown lag of the style `name`, a
    fraction of a stride), from the creature's compiled model; ConfigError if the creature's
    legs have no roles or no such style."""
    places = leg_places(model, creature.legs, creature.joint_names, creature.init_qpos)
    roles, why = leg_roles(places)
    if roles is None:
        raise ConfigError(f"style.name={name}: the creature's legs have no roles: {why}")
    lags = style_lags(name, len(roles))
    if lags is None:
        raise ConfigError(f"style.name: expected one of {', '.join(style_names(len(roles)))} "
                          f"for a creature with {len(roles)} legs, got {name!r}")
    return roles, lags


def phase_offsets(creature: Creature, name: str, reference: str | None) -> dict[str, float]:
    """leg -> rad, the phase offset of every leg but `reference` (None: the first leg) that
    gives the style `name`; ConfigError if the creature's legs have no roles or no such style."""
    roles, lags = role_lags(creature, creature.model(), name)
    role_of = {creature.legs[i].name: role for role, i in roles.items()}
    reference = reference or creature.legs[0].name
    if reference not in role_of:
        raise ConfigError(f"sharing.reference_leg: expected one of {', '.join(role_of)}, got "
                          f"{reference!r}")
    offsets = {}
    for leg, role in role_of.items():
        if leg != reference:
            lag = lags[role] - lags[role_of[reference]]
            offsets[leg] = (-2 * math.pi * lag + math.pi) % (2 * math.pi) - math.pi
    return offsets


def resolve(cfg: Config) -> Config:
    """cfg with its style (cfg.style) written into cfg.sharing: phase_prior (mode prior) or
    phase=fixed and phase_offsets (mode constraint); cfg itself for style none."""
    style, sharing = cfg.style, cfg.sharing
    if style.name == "none":
        return cfg
    mirrored_prior = sharing.mode == "per_joint" and sharing.prior == "mirrored"
    if style.mode == "constraint" and sharing.mode != "mirrored":
        raise ConfigError("style.mode=constraint: needs sharing=mirrored (per_joint's "
                          "deviations would free the phases); use style.mode=prior")
    if style.mode == "prior" and not (sharing.mode == "mirrored" or mirrored_prior):
        raise ConfigError("style: needs learned phase offsets, expected sharing=mirrored or "
                          "per_joint with sharing.prior=mirrored")
    if sharing.phase == "fixed" or sharing.phase_offsets or sharing.phase_prior:
        raise ConfigError(f"style.name={style.name}: sets the phase offsets itself, expected "
                          "no sharing.phase=fixed, sharing.phase_offsets or sharing.phase_prior")
    creature = build_creature(cfg.creature, timestep=cfg.sim.timestep)
    offsets = phase_offsets(creature, style.name, sharing.reference_leg)
    if style.mode == "constraint":
        sharing = replace(sharing, phase="fixed", phase_offsets=offsets)
    else:
        sharing = replace(sharing, phase_prior=offsets)
    return replace(cfg, sharing=sharing)
