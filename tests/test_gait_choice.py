"""Choosing the run's gait: the lowest-cost candidate that passes the 60 s test from every
perturbed start (real MuJoCo replays)."""

import math

import numpy as np
import pytest

from conftest import compose_config
from evogen_dist import signals
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluator, build_simulator
from evogen_dist.gait_choice import GaitChoice, choose_gait, ranked


def test_ranked_orders_by_cost_skips_the_diverged_and_keeps_ties_in_log_order():
    costs = np.array([[0.5, 0.2, 0.9], [0.2, 0.1, 0.7]])
    diverged = np.array([[False, False, False], [False, True, False]])
    assert ranked(costs, diverged, 3) == [(0, 1), (1, 0), (0, 0)]
    assert ranked(costs, diverged, 10) == [(0, 1), (1, 0), (0, 0), (1, 2), (0, 2)]
    assert ranked(costs, np.ones_like(diverged), 3) == []


def evaluator(*overrides):
    cfg = compose_config("creature=quadruped", "sharing=mirrored", "validation.seconds=6",
                         "feedback.law=open_loop", *overrides)  # the test replays open loop
    return Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))


def logged_run(ev, seed=4, shape=(2, 4)):
    """Genomes (G, P, D) near the middle of the box, so that some walk; random costs."""
    rng = np.random.default_rng(seed)
    genomes = np.clip(0.5 + 0.1 * rng.standard_normal((*shape, ev.genome_map.size)), 0, 1)
    return genomes, rng.random(shape), np.zeros(shape, bool)


def new_starts(ev):
    """The validation's new starts, drawn here apart from gait_choice.py: the nominal start
    with each hinge velocity + N(0, perturbation_scale), from validation.seed."""
    v, model = ev.cfg.validation, ev.model
    rng = np.random.default_rng(v.seed)
    hinges = 1 + model.nq + model.jnt_dofadr[model.actuator_trnid[:, 0]]
    starts = []
    for _ in range(v.starts):
        state = ev.episodes[0].initial_state.copy()
        state[hinges] += rng.normal(0.0, ev.cfg.sim.perturbation_scale, hinges.size)
        starts.append(state)
    return starts


def push(ev, direction):
    """{step: qvel change}: validation.push_speed m/s along world y in equal parts over the
    ticks of 0.1 s from validation.push_at."""
    v, dt = ev.cfg.validation, ev.model.opt.timestep
    tick = round(1 / (ev.cfg.feedback.rate * dt))
    first = round(v.push_at / dt / tick) * tick
    ticks = range(first, first + round(0.1 / dt), tick)
    root_y = ev.model.jnt_dofadr[0] + 1
    kick = np.zeros(ev.model.nv)
    kick[root_y] = direction * v.push_speed / len(ticks)
    return {step: kick for step in ticks}


def replays(ev, genome, v, starts=None):
    """(passed, held): how many replays pass by the rule, computed apart from gait_choice.py
    (no fall, forward at validation.min_speed_bl at least, drift and yaw in limits), and how
    many hold (the same but the speed), for seconds from every one of starts (default: the
    perturbed starts, then the new ones pushed left, right, left ...)."""
    c = ev.creature
    sim = build_simulator(ev.cfg, ev.model, root_qposadr=c.root_qposadr,
                          standing_height=c.standing_height, early_stop=False, work=False)
    dt = ev.model.opt.timestep
    times = np.arange(round(v.seconds / dt)) * dt
    ctrl = signals.targets(ev.signal_params(genome), times, ev.cfg.signal, center=c.center,
                           lower=c.joint_range[:, 0], upper=c.joint_range[:, 1])
    np.testing.assert_array_equal(ev.targets(genome, len(times)), ctrl)  # beyond 4 s too
    cases = [(start, None) for start in ev.perturbed_starts] + [
        (start, push(ev, 1 if k % 2 == 0 else -1)) for k, start in enumerate(new_starts(ev))]
    passed = held = 0
    for start, kicks in cases if starts is None else [(s, None) for s in starts]:
        ep = sim.run(start, ctrl, kicks=kicks)
        holds = not (ep.fell or ep.distance <= 0
                     or abs(ep.drift) / ep.distance > v.max_drift_ratio
                     or math.degrees(ep.max_yaw) > v.max_yaw_deg)
        held += holds
        passed += holds and ep.distance / v.seconds / c.body_length >= v.min_speed_bl
    return passed, held


LAX = {"max_drift_ratio": 100.0, "max_yaw_deg": 180.0}  # forward without a fall


@pytest.mark.parametrize("push_speed, seed, shape, floor, validated", [
    (0.5, 4, (2, 4), 0.0, True),  # one of the 5 holds from all 4 starts, at any speed
    (1.0, 4, (2, 4), 0.0, False),  # none does (pushed harder); the 2nd cheapest holds most
    (0.5, 11, (2, 6), 0.0, False),  # the 6th cheapest holds from 3 starts, the 7th from 1
    (0.5, 11, (2, 6), 0.3, False),  # ... but only the 7th keeps the floor (from 1): it wins
])
def test_the_gait_is_the_cheapest_candidate_that_replays_stable(push_speed, seed, shape, floor,
                                                                validated):
    """6 s replays from the 2 perturbed starts and 2 new ones, pushed at 3 s; the speed floor
    validation.min_speed_bl in body lengths/s."""
    ev = evaluator(*(f"validation.{k}={v}" for k, v in LAX.items()), "validation.candidates=8",
                   "validation.starts=2", "validation.push_at=3",
                   f"validation.push_speed={push_speed}", f"validation.min_speed_bl={floor}")
    genomes, costs, diverged = logged_run(ev, seed, shape)
    gait = choose_gait(ev, genomes, costs, diverged)
    order = ranked(costs, diverged, 8)
    scores = [replays(ev, genomes[g, i], ev.cfg.validation) for g, i in order]
    assert (max(scores)[0] == 4) == validated
    best = scores.index(max(scores))  # the most passed, then held; ties: the cheaper
    assert best > 0, "the cheapest holds most: the order would not be tested"
    assert gait == GaitChoice(*order[best], validated=validated,
                              tried=best + 1 if validated else len(order),
                              passed=max(scores)[0], replays=4)
    if floor:  # the floor decides: without it another candidate would be the gait
        held = [h for _, h in scores]
        assert held.index(max(held)) != best
    # replayed 3 at a time, as 3 ranks do (each cut only against earlier waves): the same
    assert choose_gait(ev, genomes, costs, diverged, wave=3) == gait


def test_the_pushes_act():
    """Pushed, the same candidates hold from other starts than unpushed (the rule's own
    replays, computed apart from gait_choice.py, agree with it in the test above)."""
    held = {}
    for speed in (1.0, 0.0):
        ev = evaluator(*(f"validation.{k}={v}" for k, v in LAX.items()), "validation.starts=2",
                       "validation.push_at=3", f"validation.push_speed={speed}")
        genomes, costs, diverged = logged_run(ev, 4)
        held[speed] = [replays(ev, genomes[g, i], ev.cfg.validation)[1]
                       for g, i in ranked(costs, diverged, 5)]
    assert held[1.0] != held[0.0]


def test_no_validation_or_no_candidate():
    ev = evaluator("validation.candidates=0")
    genomes, costs, diverged = logged_run(ev)
    g, i = np.unravel_index(np.argmin(costs), costs.shape)
    assert choose_gait(ev, genomes, costs, diverged) == GaitChoice(int(g), int(i), False, 0)
    assert choose_gait(ev, genomes, costs, np.ones_like(diverged)) is None


def test_without_perturbed_starts_the_nominal_start_is_replayed():
    ev = evaluator("sim.perturbations=0", "validation.candidates=3", "validation.starts=0",
                   "validation.max_drift_ratio=100", "validation.max_yaw_deg=180")
    assert ev.perturbed_starts == []
    genomes, costs, diverged = logged_run(ev)
    gait = choose_gait(ev, genomes, costs, diverged)
    nominal = [ev.episodes[0].initial_state]  # what the rule replays instead
    order = ranked(costs, diverged, 3)
    scores = [replays(ev, genomes[g, i], ev.cfg.validation, nominal) for g, i in order]
    best = scores.index(max(scores))
    validated = scores[best][0] == 1
    assert gait == GaitChoice(*order[best], validated, best + 1 if validated else 3,
                              scores[best][0], 1)


def test_the_steering_replays_turn_each_way_from_the_nominal_start():
    """Under the reflex law with validation.steer_deg, each candidate has 2 more replays: from
    the nominal start, commanded +steer_deg and then -steer_deg at steer_at, passed when the
    turn is reached and held (judge.steering); here replayed one at a time, apart from the
    batch of 2 that gait_choice.py steps. The hexapod, whose random gaits stay up."""
    from evogen_dist.feedback import run_closed_loop
    from evogen_dist.gait_choice import Validation
    from evogen_dist.judge import steering

    def validation(*steer, seconds=4):
        cfg = compose_config("creature=hexapod", "sharing=mirrored",
                             f"validation.seconds={seconds}",
                             *(f"validation.{k}={v}" for k, v in LAX.items()),
                             "feedback.law=reflex", "validation.starts=0", *steer)
        return Validation(Evaluator(cfg, build_creature(cfg.creature,
                                                        timestep=cfg.sim.timestep)))

    steer = ("validation.steer_deg=20", "validation.steer_at=1")
    plain, steered = validation("validation.steer_deg=0"), validation(*steer)
    assert steered.replays == plain.replays + 2
    ev = steered.evaluator
    genomes, _, _ = logged_run(ev, seed=5, shape=(1, 6))
    dt, start, n = ev.model.opt.timestep, ev.episodes[0].initial_state, steered.plans[0].n_steps
    counts = []
    for genome in genomes[0]:
        period = float(signals.gait_period(ev.signal_params(genome[None]))[0])
        turned = 0
        for psi in (math.radians(20), -math.radians(20)):
            states = np.empty((1, n + 1, steered.steer_sim.nstate))
            states[0, 0] = start
            (episode,), = run_closed_loop(
                steered.steer_sim, ev.reflex, ev.signal_values(genome[None], n),
                ev.genome_map.to_gains(genome[None]), start[None], np.array([n]),
                np.zeros(1), schedules=[((1.0, psi),)], states=states[:, 1:])
            done = round(episode.simulated / dt)
            (verdict,) = steering(states[0, :done + 1], ev.creature.root_qposadr, dt, period,
                                  ((1.0, psi),))
            turned += verdict["passed"] and not episode.fell
        without = plain.tally(genome)
        assert steered.tally(genome) == (without[0] + turned, without[1] + turned)
        counts.append(turned)
    assert len(set(counts)) > 1, "every candidate turns alike: the test would not tell"


@pytest.mark.parametrize("law", ["open_loop", "reflex"])
def test_a_replay_stops_once_it_turns_past_the_heading_limit_and_keeps_its_verdict(law):
    """A straight validation replay stops at the first check after its yaw passes
    max_yaw_deg (the heading check then fails it whatever follows): the tallies equal those
    of whole replays, and turning candidates are simulated for less."""
    from evogen_dist.gait_choice import Validation, _long_episodes

    cfg = compose_config("creature=quadruped", "sharing=mirrored", "validation.seconds=8",
                         "validation.max_yaw_deg=20", "validation.steer_deg=0",
                         f"feedback.law={law}")
    ev = Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))
    stopping, whole = Validation(ev), Validation(ev)
    whole.sim = whole.steer_sim  # the same replays without the limit
    genomes, _, _ = logged_run(ev, seed=3, shape=(1, 8))
    stopped = 0
    for genome in genomes[0]:
        assert stopping.tally(genome) == whole.tally(genome)
        short = _long_episodes(ev, stopping.sim, genome, stopping.plans, stopping.kicks)
        full = _long_episodes(ev, whole.sim, genome, whole.plans, whole.kicks)
        for cut, episode in zip(short, full, strict=True):
            assert cut.simulated <= episode.simulated
            if cut.simulated < episode.simulated and not episode.fell:
                assert math.degrees(cut.max_yaw) > 20 and math.degrees(episode.max_yaw) > 20
                stopped += 1
    assert stopped, "no replay turned past the limit: the test would not tell"
