"""Styles by name: the phase offsets a style writes make each leg's signals lag the reference
leg's by the pattern's touchdown lag, as a constraint or as the search's start; wrong
combinations are one-line config errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from conftest import compose_config, run_cli
from evogen_dist import signals, styles
from evogen_dist.config import ConfigError, from_yaml, to_yaml
from evogen_dist.creatures import build_creature
from evogen_dist.gait_patterns import front_left, leg_places, leg_roles, style_lags
from evogen_dist.sharing import build_genome_map


def creature_of(cfg):
    return build_creature(cfg.creature, timestep=cfg.sim.timestep)


def signal_lags(cfg, genome_of) -> dict[str, float]:
    """role -> the fraction of a period by which each leg's hip signal lags the front-left
    (left) leg's, measured on the signals of genome_of(genome map) by cross-correlation."""
    creature = creature_of(cfg)
    gmap = build_genome_map(creature, cfg.sharing)
    params = gmap.to_params(genome_of(gmap))
    period = float(signals.gait_period(params))
    t = np.arange(0.0, 4 * period, period / 400)
    f = signals.evaluate(params, t, cfg.signal)  # (T, J)
    roles, _ = leg_roles(leg_places(creature.model(), creature.legs, creature.joint_names,
                                    creature.init_qpos))
    first = front_left(roles)
    hip_ref = creature.legs[first].joints[0]
    ref = f[:400, hip_ref]
    lags = {}
    for role, leg in roles.items():
        hip = creature.legs[leg].joints[0]
        sign = -1.0 if gmap.flip[hip] != gmap.flip[hip_ref] else 1.0
        # f_leg(t) = sign f_ref(t - lag T): f_leg(t + k dt) = sign f_ref(t) at k = 400 lag
        errors = [np.abs(sign * f[k:k + 400, hip] - ref).max() for k in range(400)]
        lags[role] = int(np.argmin(errors)) / 400
    return lags


CASES = [("quadruped", "trot"), ("quadruped", "walk"), ("quadruped", "gallop_rotary"),
         ("quadruped", "bound"), ("hexapod", "ripple"), ("hexapod", "wave"),
         ("biped_ball", "walk")]


@pytest.mark.parametrize("creature, style", CASES, ids=[f"{c}-{s}" for c, s in CASES])
def test_a_constrained_style_makes_the_signals_lag_as_the_pattern(creature, style):
    cfg = styles.resolve(compose_config(f"creature={creature}", "sharing=mirrored",
                                        f"style={style}", "style.mode=constraint"))
    assert cfg.sharing.phase == "fixed" and cfg.sharing.phase_offsets
    rng = np.random.default_rng(0)
    lags = signal_lags(cfg, lambda gmap: rng.uniform(0.2, 0.8, gmap.size))
    expected = style_lags(style, len(lags))
    for role, lag in lags.items():
        off = abs(lag - (expected[role] - expected["LF" if "LF" in lags else "L"]) % 1.0)
        assert min(off, 1 - off) <= 1 / 400 + 1e-9, (role, lag, expected)


def test_a_style_as_prior_is_the_search_start_and_stays_learned():
    base = compose_config("creature=quadruped", "style=trot")  # per_joint, mirrored prior
    cfg = styles.resolve(base)
    assert cfg.sharing.phase == "learned" and not cfg.sharing.phase_offsets
    gmap = build_genome_map(creature_of(cfg), cfg.sharing)
    assert any(name.startswith("phase.") for name in gmap.names)
    lags = signal_lags(cfg, lambda gmap: gmap.start_mean(0.5))
    assert lags == {"LF": 0.0, "RF": 0.5, "LH": 0.5, "RH": 0.0}
    plain = build_genome_map(creature_of(base), base.sharing)
    assert plain.names == gmap.names  # the same genome; only the start differs
    differs = np.flatnonzero(plain.start_mean(0.5) != gmap.start_mean(0.5))
    assert {gmap.names[d] for d in differs} <= {f"phase.{leg}" for leg in
                                                cfg.sharing.phase_prior}
    assert from_yaml(to_yaml(cfg)).sharing == cfg.sharing  # the run file keeps the start


def test_no_style_changes_nothing():
    cfg = compose_config("sharing=mirrored")
    assert styles.resolve(cfg) is cfg and cfg.style.name == "none"


@pytest.mark.parametrize("overrides, message", [
    (["style=tripod"], "style.name: expected one of pronk, bound, trot, pace, walk, "
     "gallop_transverse, gallop_rotary for a creature with 4 legs, got 'tripod'"),
    (["style=trot", "style.mode=constraint"], "style.mode=constraint: needs sharing=mirrored"),
    (["style=trot", "sharing.prior=none"], "style: needs learned phase offsets"),
    (["style=trot", "sharing=mirrored", "sharing.phase=fixed",
      "+sharing.phase_offsets.leg_fr=1.0"], "style.name=trot: sets the phase offsets itself"),
])
def test_wrong_combinations_are_config_errors(overrides, message):
    with pytest.raises(ConfigError, match=f"^{message.replace('(', '.').replace(')', '.')}"):
        styles.resolve(compose_config(*overrides))


def test_phase_offsets_wrap_into_one_turn():
    cfg = compose_config("creature=quadruped", "sharing=mirrored")
    offsets = styles.phase_offsets(creature_of(cfg), "walk", "leg_fl")
    assert set(offsets) == {"leg_fr", "leg_hl", "leg_hr"}
    assert all(-math.pi <= v < math.pi for v in offsets.values())
    assert offsets["leg_hl"] == pytest.approx(0.5 * math.pi)  # -2 pi 0.75, one turn up


@pytest.mark.integration
def test_an_unknown_style_for_the_creature_is_one_line_and_exit_2(tmp_path):
    proc = run_cli(["style=tripod", f"run.path={tmp_path / 'r.h5'}"], cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith(
        "evogen-dist: error: style.name: expected one of pronk")
    assert "Traceback" not in proc.stderr and not (tmp_path / "r.h5").exists()


def test_an_imported_model_with_a_tail_gets_its_legs_roles():
    walker = Path(__file__).resolve().parent / "data" / "keyed_walker.xml"
    cfg = styles.resolve(compose_config("creature=mjcf", f"creature.path={walker}",
                                        "sharing=mirrored", "style=trot",
                                        "style.mode=constraint"))
    # FL is the reference leg; the Tail (on the midline) takes no part.
    assert cfg.sharing.phase_offsets == pytest.approx({"FR": -math.pi, "HL": -math.pi,
                                                       "HR": 0.0})
