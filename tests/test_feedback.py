"""The reflex law (evogen_dist/feedback.py): its genome, its inputs, batched closed-loop
stepping, pushes, and the analysis commands that use it, on real MuJoCo creatures."""

import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import BIN, TINY, compose_config, run_cli
from evogen_dist import signals
from evogen_dist.config import GAIN_KINDS
from evogen_dist.creatures import build_creature
from evogen_dist.evaluate import Evaluator

DATA = Path(__file__).parent / "data"


def evaluator(*overrides, law="reflex"):
    cfg = compose_config("sim.duration=0.6", f"feedback.law={law}", *overrides)
    return Evaluator(cfg, build_creature(cfg.creature, timestep=cfg.sim.timestep))


@pytest.fixture(scope="module")
def mirrored():
    return evaluator("sharing=mirrored")


def gain_entries(ev):
    return np.unique(ev.genome_map.gain_source[ev.genome_map.gain_source >= 0])


def population(ev, n=5, seed=0, spread=0.3):
    rng = np.random.default_rng(seed)
    return np.clip(0.5 + spread * (rng.random((n, ev.genome_map.size)) - 0.5), 0, 1)


def test_open_loop_genome_is_a_prefix_of_the_reflex_genome():
    for sharing in ("per_joint", "mirrored"):
        closed = evaluator(f"sharing={sharing}").genome_map
        open_ = evaluator(f"sharing={sharing}", law="open_loop").genome_map
        assert closed.names[:open_.size] == open_.names
        gains = closed.names[open_.size:]
        assert len(gains) % len(GAIN_KINDS) == 0 and gains
        assert all(name.rsplit(".", 1)[1] in {f"k_{k}" for k in GAIN_KINDS} for name in gains)
        assert not open_.has_feedback and closed.has_feedback


@pytest.mark.parametrize("creature, flipped", [
    (["creature=quadruped"], 0),  # built with mirror-image axes on the right
    # hips all about z (the right legs' flip); the knees that bend down towards negative
    # angles, FrontRightKnee and BackLeftKnee (sharing.flips=motion)
    (["creature=mjcf", f"creature.path={DATA / 'ant_like.xml'}"], 4),
])
def test_copied_legs_share_gains_negated_where_the_axis_is_not_mirrored(creature, flipped):
    ev = evaluator(*creature, "sharing=mirrored")
    gm = ev.genome_map
    gains = gm.to_gains(population(ev, n=1, spread=1.0)[0])
    legs = {leg.name: leg.joints for leg in ev.creature.legs}
    for leg in gm.copied_legs:
        for j_ref, j in zip(legs[gm.reference_leg], legs[leg]):
            np.testing.assert_array_equal(gains[j], gm.gain_sign[j] * gains[j_ref])
            assert (gm.gain_sign[j] == -1) == gm.flip[j]
    assert (gm.gain_sign == -1).sum() == flipped


def test_zero_gains_give_the_open_loop_targets_bitwise(mirrored):
    """The law's targets with every gain zero are clip(center + f), as open loop's."""
    ev = mirrored
    zero = population(ev, n=1, spread=1.0)[0]
    zero[gain_entries(ev)] = 0.5  # every gain zero, the signal's entries as drawn
    assert not ev.genome_map.to_gains(zero).any()
    r = ev.reflex
    steps = 3 * r.tick
    signal = ev.signal_values(zero[None], steps)
    start = ev.episodes[1].initial_state[None]
    law = r.targets(signal[:, :steps], ev.genome_map.to_gains(zero)[None], start,
                    r.reference(start), np.zeros(1))
    open_loop = signals.servo_targets(ev.signal_params(zero), steps, ev.model.opt.timestep,
                                      ev.cfg.signal, center=ev.creature.center,
                                      joint_range=ev.creature.joint_range)
    np.testing.assert_array_equal(law[0], open_loop)


def test_inputs_are_mirror_images_for_left_and_right_legs(mirrored):
    """A roll to one side gives the left legs what the opposite roll gives the right legs;
    a heading error steers with the leg's side."""
    r, creature = mirrored.reflex, mirrored.creature
    start = mirrored.episodes[0].initial_state
    q = 1 + creature.root_qposadr + 3
    legs = {leg.name: leg.joints[0] for leg in creature.legs}

    def tilted(roll, yaw_rate=0.0):
        state = start.copy()
        state[q:q + 4] = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]
        state[1 + mirrored.model.nq + r.root_qveladr + 5] = yaw_rate
        return state[None]

    h_left, _, _ = r.inputs(tilted(0.1), r.reference(start[None]), np.zeros(1))
    h_right, _, _ = r.inputs(tilted(-0.1), r.reference(start[None]), np.zeros(1))
    assert h_left[0, legs["leg_fl"]] == pytest.approx(h_right[0, legs["leg_fr"]], rel=1e-12)
    assert h_left[0, legs["leg_fl"]] > 0 > h_left[0, legs["leg_fr"]]  # roll right-down
    _, _, steer = r.inputs(start[None], r.reference(start[None]), np.array([0.2]))
    assert steer[0, legs["leg_fl"]] == pytest.approx(0.2)
    assert steer[0, legs["leg_fr"]] == pytest.approx(-0.2)
    _, _, clipped = r.inputs(start[None], r.reference(start[None]), np.array([3.0]))
    assert clipped[0, legs["leg_fl"]] == pytest.approx(r.heading_clip)


def test_closed_loop_evaluation_is_pure_whatever_the_batch(mirrored):
    genomes = population(mirrored, n=5, seed=2)
    whole = mirrored.evaluate(genomes)
    for i in (0, 4):
        alone = mirrored.evaluate(genomes[i:i + 1])
        np.testing.assert_array_equal(alone.terms[0], whole.terms[i])
    np.testing.assert_array_equal(mirrored.evaluate(genomes[::-1]).costs[::-1], whole.costs)
    fresh = evaluator("sharing=mirrored")  # another rank
    np.testing.assert_array_equal(fresh.evaluate(genomes).costs, whole.costs)


def test_closed_loop_batches_of_a_rank_give_the_same_costs(mirrored, monkeypatch):
    """A rank's candidates are stepped together as far as evaluate.CLOSED_BATCH_FLOATS
    allows; split into batches of two, the costs are the same bits."""
    import evogen_dist.evaluate as evaluate

    genomes = population(mirrored, n=5, seed=3)
    whole = mirrored.evaluate(genomes)
    per_candidate = (len(mirrored.episodes) * mirrored.max_steps
                     * mirrored.simulators[0].nstate)
    monkeypatch.setattr(evaluate, "CLOSED_BATCH_FLOATS", 2 * per_candidate)
    split = mirrored.evaluate(genomes)
    np.testing.assert_array_equal(split.terms, whole.terms)
    np.testing.assert_array_equal(split.fell, whole.fell)


def test_a_stream_fed_as_a_worker_feeds_it_gives_the_same_costs():
    """Candidates added to a CandidateStream one at a time as it has room for their episodes,
    in another order, with one slot more than two candidates' episodes, so that episodes
    start while others step and in slots others left: each candidate's results are the same
    bits as Evaluator.evaluate's of the whole population, pushes included."""
    mirrored = evaluator("sharing=mirrored", "feedback.train_push_at=0.2")
    assert mirrored.training_kicks  # the perturbed episodes are pushed
    genomes = population(mirrored, n=5, seed=5)
    whole = mirrored.evaluate(genomes)
    stream = mirrored.stream(capacity=2 * len(mirrored.episodes) + 1)
    todo, results, most = [3, 0, 4, 1, 2], {}, 0
    while todo or stream.busy:
        while todo and (stream.hungry or not stream.busy):
            i = todo.pop(0)
            stream.add(i, genomes[i:i + 1])
        most = max(most, len(stream._chunks))
        results.update(stream.step())
    assert most >= 2  # episodes of two candidates stepped together
    assert sorted(results) == list(range(5)) and stream.hungry and not stream.busy
    for i, result in results.items():
        np.testing.assert_array_equal(result.terms[0], whole.terms[i])
        np.testing.assert_array_equal(result.costs[0], whole.costs[i])
        assert result.fell[0] == whole.fell[i] and result.distance[0] == whole.distance[i]
        assert result.eval_time_s[0] > 0


def test_early_stop_only_saves_time_in_closed_loop(mirrored):
    """Without early stop an episode runs to its planned end and is not called diverged
    there; a candidate that stays up gets the same bits either way."""
    genomes = population(mirrored, n=6, seed=4)
    stopped = mirrored.evaluate(genomes)
    full = evaluator("sharing=mirrored", "sim.early_stop=false").evaluate(genomes)
    assert not stopped.diverged.any() and not full.diverged.any()
    up = ~stopped.fell
    assert up.any() and stopped.fell.any()  # both kinds are compared
    np.testing.assert_array_equal(full.terms[up], stopped.terms[up])
    np.testing.assert_array_equal(full.fell, stopped.fell)


def test_gains_change_the_episode(mirrored):
    genomes = population(mirrored, n=1, seed=3)
    zero = genomes.copy()
    zero[:, gain_entries(mirrored)] = 0.5
    assert not np.array_equal(mirrored.evaluate(genomes).terms, mirrored.evaluate(zero).terms)


def test_turn_episodes_are_judged_along_their_command():
    """With the perturbed episodes commanded to turn, their distance is along the command:
    a straight walker scores the same episode differently than with no command."""
    turning = evaluator("sharing=mirrored", "feedback.train_turn_deg=90")
    straight = evaluator("sharing=mirrored", "feedback.train_turn_deg=0")
    assert [p.heading for p in turning.episodes] == [0.0, math.pi / 2, -math.pi / 2]
    genome = population(turning, n=1, seed=4)
    sim = turning.simulators[0]
    turn_ep = turning.closed_loop(sim, genome, turning.episodes, kicks=turning.training_kicks)[0]
    plain_ep = straight.closed_loop(sim, genome, straight.episodes,
                                    kicks=straight.training_kicks)[0]
    np.testing.assert_array_equal(turn_ep[0].distance, plain_ep[0].distance)  # no command
    # the same motion (the law's command differs, so only roughly): along +90 deg the
    # forward distance becomes the leftward drift
    assert turn_ep[1].distance != plain_ep[1].distance


def test_a_kick_at_the_start_equals_a_changed_start_bitwise():
    ev = evaluator("sharing=mirrored", law="open_loop")
    sim, start = ev.simulators[0], ev.episodes[0].initial_state
    ctrl = ev.targets(population(ev, n=1)[0], 300)
    kick = np.zeros(ev.model.nv)
    kick[ev.creature.root_qveladr + 1] = 0.4
    kicked = sim.run(start, ctrl, kicks={0: kick})
    changed = start.copy()
    changed[1 + ev.model.nq:1 + ev.model.nq + ev.model.nv] += kick
    assert kicked == sim.run(changed, ctrl)
    later = sim.run(start, ctrl, kicks={100: kick})
    assert later.drift > sim.run(start, ctrl).drift + 1e-3  # pushed to the left


@pytest.fixture(scope="module")
def reflex_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("reflex") / "reflex.h5"
    proc = run_cli([*TINY, "sharing=mirrored", "feedback.law=reflex",
                    "validation.candidates=2", "validation.seconds=2",
                    f"run.path={path}"], ranks=2)
    assert proc.returncode == 0, proc.stderr
    return path


def analyze(*args):
    return subprocess.run([str(BIN / "evogen-analyze"), *map(str, args)], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.integration
def test_reflex_runs_are_the_same_on_two_and_three_ranks(reflex_run, tmp_path):
    from evogen_dist.runlog import open_run

    other = tmp_path / "n3.h5"
    proc = run_cli([*TINY, "sharing=mirrored", "feedback.law=reflex", "validation.candidates=2",
                    "validation.seconds=2", f"run.path={other}"], ranks=3)
    assert proc.returncode == 0, proc.stderr
    with open_run(reflex_run) as a, open_run(other) as b:
        np.testing.assert_array_equal(a.genomes, b.genomes)
        np.testing.assert_array_equal(a.costs, b.costs)


@pytest.mark.integration
def test_robust_reports_every_replay_and_draws_the_paths(reflex_run, tmp_path):
    figure = tmp_path / "paths.png"
    proc = analyze("robust", reflex_run, "--seed", 5, "--starts", 3, "--seconds", 2,
                   "--push-at", 1, "--json", "-o", figure)
    assert proc.returncode in (0, 1), proc.stderr
    report = json.loads(proc.stdout)
    assert [r["label"] for r in report["replays"]] == [
        "start 0", "start 1", "start 2", "push left", "push right"]
    assert report["pass_rate"] == report["passed"] / 5
    assert (proc.returncode == 0) == (report["passed"] == 5)
    assert figure.stat().st_size > 10_000
    lax = json.loads(analyze("robust", reflex_run, "--seed", 5, "--starts", 3, "--seconds", 2,
                             "--push-at", 1, "--json", "--min-speed-bl", 0).stdout)
    assert [r["checks"]["speed"] for r in lax["replays"]] == [
        r["speed_bl_s"] >= 0 for r in report["replays"]]


@pytest.mark.integration
def test_a_heading_command_is_a_steering_test(reflex_run):
    proc = analyze("test", reflex_run, "--seconds", 3, "--heading", "30@1", "--json",
                   "--no-progress")
    assert proc.returncode in (0, 1), proc.stderr
    report = json.loads(proc.stdout)
    (steer,) = report["steering"]
    assert steer["command_deg"] == pytest.approx(30.0) and steer["at_s"] == 1.0
    assert "steer to +30 deg at 1 s" in report["checks"]
    assert "speed" not in report["checks"]


@pytest.mark.integration
@pytest.mark.parametrize("args, expected", [
    (["robust", "{run}", "--seed", "1"], "--seed: 1 is the run's sim.perturbation_seed"),
    (["robust", "{run}", "--seed", "2"], "--seed: 2 is the run's validation.seed"),
    (["robust", "{run}", "--seed", "5", "-o", "paths.txt"], "-o: expected a .png or .pdf"),
    (["test", "{run}", "--heading", "90at20"], "--heading: expected DEG@T"),
])
def test_bad_input_is_one_line(args, expected, reflex_run):
    proc = analyze(*(a.format(run=reflex_run) for a in args))
    assert proc.returncode == 2
    assert expected in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.integration
def test_steering_an_open_loop_gait_is_refused(tmp_path):
    path = tmp_path / "open.h5"
    proc = run_cli([*TINY, "feedback.law=open_loop", "validation.candidates=0",
                    f"run.path={path}"])
    assert proc.returncode == 0, proc.stderr
    proc = analyze("test", path, "--heading", "90@1")
    assert proc.returncode == 2 and "open-loop gait" in proc.stderr



@pytest.mark.integration
def test_a_steered_video_draws_the_path(reflex_run, tmp_path):
    import imageio.v3 as iio

    from evogen_dist.analysis.render import TRAIL_RGBA

    plain, steered = tmp_path / "plain.mp4", tmp_path / "steered.mp4"
    for path, extra in ((plain, []), (steered, ["--heading", "30@0.1"])):
        proc = analyze("video", reflex_run, "-o", path, "--seconds", 1, "--fps", 5,
                       "--width", 320, "--height", 180, "--no-progress", *extra)
        assert proc.returncode == 0, proc.stderr
    assert TRAIL_RGBA[0] > 0.9 and TRAIL_RGBA[1] < 0.2 and TRAIL_RGBA[2] > 0.5

    def trail_pixels(frame):  # lit or shaded, the path's magenta: red and blue over green
        r, g, b = (frame[..., k].astype(int) for k in range(3))
        return int(((r > 120) & (b > 60) & (g < 0.4 * r) & (b > 1.5 * g)).sum())

    last_plain, last_steered = iio.imread(plain)[-1], iio.imread(steered)[-1]
    assert trail_pixels(last_steered) > trail_pixels(last_plain) + 50


def test_the_reference_heading_turns_like_a_steering_wheel():
    from evogen_dist.feedback import reference_headings

    tick_s, rate = 0.02, math.radians(20.0)
    ref = reference_headings(((1.0, math.radians(90.0)), (8.0, 0.0)), 700, tick_s, rate)
    t = np.arange(700) * tick_s
    assert np.all(ref[t < 1.0] == 0.0)
    assert np.all(np.abs(np.diff(ref)) <= rate * tick_s + 1e-15)  # never faster than the rate
    assert ref[np.searchsorted(t, 6.0)] == pytest.approx(math.radians(90.0))  # 4.5 s later
    assert ref[-1] == pytest.approx(0.0)  # and back within 4.5 s of the second command


def test_gains_not_learned_are_zero():
    ev = evaluator("sharing=mirrored", "feedback.gains=[tilt,tilt_rate]")
    gains = ev.genome_map.to_gains(population(ev, n=1, spread=1.0)[0])
    assert np.all(gains[:, 2:] == 0) and np.any(gains[:, :2] != 0)
    assert not any(n.endswith((".k_heading", ".k_stride")) for n in ev.genome_map.names)


@pytest.mark.integration
def test_the_gait_record_holds_the_law(reflex_run):
    from evogen_dist.analysis import body, runs
    from evogen_dist.runlog import open_run

    with open_run(reflex_run) as run:
        gait, cfg = run.gait, runs.config(run)
        b = body.body_of(run, cfg)
        gmap = body.genome_map(run, cfg, b)
        assert gait.controller_law == "reflex"
        np.testing.assert_array_equal(gait.controller["gains"], gmap.to_gains(gait.genome))
        assert gait.controller["attach"].shape == (len(b.joint_names), 3)
        assert gait.controller["tick_steps"] == round(1 / (50 * cfg.sim.timestep))


def test_the_default_law_by_creature_and_in_configs_logged_before_it():
    """The default law is reflex for the quadruped and the biped, open loop for the hexapod
    and an MJCF file, and the typed config holds the law it resolved to; a run file whose
    logged config has no `feedback` (an earlier version's) is read as what it ran: open
    loop."""
    from omegaconf import OmegaConf

    from evogen_dist.config import FeedbackLaw, from_yaml, to_yaml

    mjcf = compose_config("creature=mjcf", f"creature.path={DATA / 'robot_dog.xml'}")
    assert mjcf.feedback.law == FeedbackLaw.open_loop
    assert compose_config("creature=hexapod").feedback.law == FeedbackLaw.open_loop
    assert compose_config("creature=biped_ball").feedback.law == FeedbackLaw.reflex
    assert compose_config("creature=hexapod", "feedback.law=reflex").feedback.law == \
        FeedbackLaw.reflex
    assert compose_config("feedback.law=open_loop").feedback.law == FeedbackLaw.open_loop
    cfg = compose_config()
    assert cfg.feedback.law == FeedbackLaw.reflex
    assert "by_creature" not in to_yaml(cfg)
    logged = OmegaConf.to_container(OmegaConf.create(to_yaml(cfg)))
    del logged["feedback"]
    assert from_yaml(OmegaConf.to_yaml(logged)).feedback.law == FeedbackLaw.open_loop
    # the gait choice asks for turns since validation.steer_deg existed, not before it
    assert cfg.validation.steer_deg == 90.0
    del logged["validation"]["steer_deg"]
    assert from_yaml(OmegaConf.to_yaml(logged)).validation.steer_deg == 0.0
    assert from_yaml(to_yaml(cfg)).feedback.law == FeedbackLaw.reflex
