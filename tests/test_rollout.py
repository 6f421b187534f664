"""Chunked rollout == a plain per-step mj_step loop, bitwise; divergence and falls flagged."""

import dataclasses

import mujoco
import numpy as np
import pytest

from evogen_dist.rollout import FULLPHYSICS, FallRule, Simulator, period_trend

TABLE = """
<mujoco>
  <option timestep="0.002" integrator="implicitfast"/>
  <worldbody>
    <geom type="plane" size="5 5 .1"/>
    <body name="torso" pos="0 0 .3">
      <freejoint/>
      <geom type="box" size=".2 .1 .05"/>
      {legs}
    </body>
  </worldbody>
  <actuator>{actuators}</actuator>
</mujoco>"""


def table_model(kp=20.0, forcerange='forcerange="-5 5"'):
    legs, actuators = [], []
    for i, (x, y) in enumerate([(.2, .1), (-.2, .1), (.2, -.1), (-.2, -.1)]):
        legs.append(f'<body pos="{x} {y} 0"><joint name="h{i}" axis="0 1 0" range="-1 1"/>'
                    f'<geom type="capsule" fromto="0 0 0 0 0 -.25" size=".03"/></body>')
        actuators.append(f'<position joint="h{i}" kp="{kp}" dampratio="1" ctrlrange="-1 1" '
                         f'{forcerange}/>')
    return mujoco.MjModel.from_xml_string(TABLE.format(legs="".join(legs),
                                                       actuators="".join(actuators)))


def gait(n_steps, amplitude=0.5):
    t = np.arange(n_steps) * 0.002
    return amplitude * np.sin(2 * np.pi * 2 * t[:, None] + np.arange(4) * 1.5)


def reference_loop(model, qpos, qvel, ctrl):
    """What rollout must equal: reset, set the state, one mj_step per control row."""
    d = mujoco.MjData(model)
    mujoco.mj_resetData(model, d)
    d.qpos[:], d.qvel[:] = qpos, qvel
    out = np.empty((len(ctrl), mujoco.mj_stateSize(model, FULLPHYSICS)))
    for k, row in enumerate(ctrl):
        d.ctrl[:] = row
        mujoco.mj_step(model, d)
        mujoco.mj_getState(model, d, out[k], FULLPHYSICS)
    return out


def simulator(model, check_steps=125, early_stop=False, work=True):
    return Simulator(model, root_qposadr=0, fall=FallRule(min_height=0.1, min_up=0.5),
                     check_steps=check_steps, early_stop=early_stop, work=work)


@pytest.mark.parametrize("check_steps", [1, 7, 125, 5000])
def test_chunked_rollout_equals_plain_mj_step_loop(check_steps):
    model = table_model()
    sim = simulator(model, check_steps, early_stop=True)  # chunks; this gait never falls
    qvel = np.zeros(model.nv)
    qvel[6:] = [0.3, -0.2, 0.1, 0.0]
    ctrl = gait(1000)
    states = np.empty((1000, sim.nstate))
    episode = sim.run(sim.initial_state(model.qpos0, qvel), ctrl, states=states)
    np.testing.assert_array_equal(states, reference_loop(model, model.qpos0, qvel, ctrl))
    assert episode.distance == states[-1, 1] - model.qpos0[0]
    assert not episode.diverged and episode.simulated == pytest.approx(2.0)


def test_episodes_do_not_depend_on_what_ran_before():
    model = table_model()
    sim = simulator(model)
    start = sim.initial_state(model.qpos0, np.zeros(model.nv))
    first = sim.run(start, gait(500))
    sim.run(start, gait(700, amplitude=0.9))
    assert sim.run(start, gait(500)) == first


def test_work_matches_mujoco_actuator_forces():
    model = table_model()
    sim = simulator(model)
    ctrl = gait(400)
    episode = sim.run(sim.initial_state(model.qpos0, np.zeros(model.nv)), ctrl)
    d = mujoco.MjData(model)
    work = 0.0
    for row in ctrl:
        d.ctrl[:] = row
        mujoco.mj_step(model, d)  # actuator_force and velocity are those of the step's start
        work += np.abs(d.actuator_force * d.actuator_velocity).sum() * model.opt.timestep
    assert episode.work == pytest.approx(work, rel=1e-9)


@pytest.mark.parametrize("early_stop", [True, False])
def test_absurd_gains_diverge_and_are_flagged(early_stop):
    model = table_model(kp=1e12, forcerange="")
    sim = simulator(model, early_stop=early_stop)
    episode = sim.run(sim.initial_state(model.qpos0, np.zeros(model.nv)), gait(1000, 3.0))
    assert episode.diverged and episode.distance == 0.0
    assert episode.simulated < 2.0 if early_stop else episode.simulated == pytest.approx(2.0)


def test_fall_detected_and_episode_stopped_early():
    model = table_model()
    qpos = model.qpos0.copy()
    qpos[3:7] = [np.cos(0.6), np.sin(0.6), 0, 0]  # start tilted by 69 degrees about x
    qpos[2] = 0.5
    for early_stop, simulated in ((True, 0.25), (False, 2.0)):
        sim = simulator(model, early_stop=early_stop)
        episode = sim.run(sim.initial_state(qpos, np.zeros(model.nv)), gait(1000))
        assert episode.fell and episode.fall_time <= 0.25
        assert episode.simulated == pytest.approx(simulated)


def tipping_start(model):
    """A start that topples the table over after about 0.3 s: raised, tilted, spinning."""
    qpos, qvel = model.qpos0.copy(), np.zeros(model.nv)
    qpos[2] = 0.45
    qpos[3:7] = [np.cos(0.3), np.sin(0.3), 0, 0]  # 34 degrees about x
    qvel[3] = 6.0  # rad/s about x: it lands on its side
    return qpos, qvel


def without_simulated(episode):
    return dataclasses.replace(episode, simulated=0.0)


@pytest.mark.parametrize("ctrl, start", [
    (gait(1000, 0.8), "tipping"),  # falls mid-chunk
    (gait(1000, 3.0), "absurd"),  # diverges
    (gait(1000, 0.5), "rest"),  # neither
])
def test_episode_does_not_depend_on_chunks_or_early_stop(ctrl, start):
    """The episode ends at the first fall however it is stepped: chunk sizes and early stop
    change only how much is simulated."""
    model = table_model(kp=1e12, forcerange="") if start == "absurd" else table_model()
    qpos, qvel = tipping_start(model) if start == "tipping" else (model.qpos0, np.zeros(model.nv))
    episodes = {}
    for check_steps in (1, 7, 125, 400, 1000):
        for early_stop in (True, False):
            sim = simulator(model, check_steps, early_stop)
            episodes[check_steps, early_stop] = sim.run(sim.initial_state(qpos, qvel), ctrl)
    reference = episodes[1000, False]
    assert reference.fell == (start == "tipping") and reference.diverged == (start == "absurd")
    if start == "tipping":
        assert 0.05 < reference.fall_time < 1.0 and reference.simulated == pytest.approx(2.0)
        assert episodes[7, True].simulated < 1.1
    for key, episode in episodes.items():
        assert without_simulated(episode) == without_simulated(reference), key


def test_work_can_be_left_out():
    model = table_model()
    ctrl = gait(400)
    with_work, without = simulator(model), simulator(model, work=False)
    start = with_work.initial_state(model.qpos0, np.zeros(model.nv))
    episode = without.run(start, ctrl)
    assert np.isnan(episode.work)
    assert dataclasses.replace(episode, work=0.0) == dataclasses.replace(
        with_work.run(start, ctrl), work=0.0)


def test_heading_is_unwrapped_past_a_half_turn():
    """Spinning at 2 rad/s about z for 2 s (no gravity, no contact): the yaw change is 4 rad,
    beyond pi, and its largest value is at the end."""
    model = table_model()
    model.opt.gravity[:] = 0.0
    qvel = np.zeros(model.nv)
    qvel[5] = 2.0
    sim = simulator(model)
    states = np.empty((1000, sim.nstate))
    episode = sim.run(sim.initial_state(model.qpos0, qvel), np.zeros((1000, model.nu)),
                      states=states)
    w, x, y, z = states[:, 4:8].T
    yaw = np.unwrap(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
    assert episode.heading == pytest.approx(yaw[-1], abs=1e-12)
    assert episode.max_yaw == pytest.approx(np.abs(yaw).max(), abs=1e-12)
    assert episode.heading == pytest.approx(4.0, rel=0.01)


@pytest.mark.parametrize("period", [0.37, 0.5, 1.3])
def test_turn_rate_keeps_a_steady_turn_and_drops_the_stride_twist(period):
    """Yaw = a 0.01 rad/s turn + a 0.2 rad twist at the gait's period (20x the turn over a
    period): the trend is the turn, while the end's yaw over the length is far from it."""
    dt, n = 0.004, 1000
    t = np.arange(1, n + 1) * dt
    turned = 0.01 * t + 0.2 * np.sin(2 * np.pi * t / period + 0.3)
    assert period_trend(turned, dt, period) == pytest.approx(0.01, abs=2e-4)
    assert abs(turned[-1] / t[-1] - 0.01) > 2e-3
    assert period_trend(0.2 * np.sin(2 * np.pi * t / period), dt, period) == pytest.approx(
        0.0, abs=2e-4)


def test_steady_speed_leaves_out_a_start_up_lunge_and_the_stride_sway():
    """Forward = a 0.4 m lunge settling in 0.2 s + 0.3 m/s + a 2 cm sway at the period: the
    trend is the steady 0.3 m/s; the end's distance over the length is well above it."""
    dt, n, period = 0.004, 1000, 0.45
    t = np.arange(1, n + 1) * dt
    forward = 0.4 * (1 - np.exp(-t / 0.2)) + 0.3 * t + 0.02 * np.sin(2 * np.pi * t / period)
    assert period_trend(forward, dt, period) == pytest.approx(0.3, abs=2e-3)
    assert forward[-1] / t[-1] > 0.38


def test_turn_rate_without_a_whole_period_in_the_second_half_is_the_mean_rate():
    turned = np.linspace(0.001, 0.1, 100)
    assert period_trend(turned, 0.01, None) == pytest.approx(0.1)
    assert period_trend(turned, 0.01, 0.6) == pytest.approx(0.1)  # half the episode is 0.5 s


@pytest.mark.parametrize("dof, speed, trend, rel", [
    (5, 2.0, "turn_rate", 0.01),  # 2 rad/s about z
    (0, 0.7, "steady_speed", 1e-3),  # 0.7 m/s along x
])
def test_the_trends_of_a_body_moving_freely_are_its_velocity(dof, speed, trend, rel):
    """No gravity, so nothing touches the floor: every window measures the start velocity."""
    model = table_model()
    model.opt.gravity[:] = 0.0
    qvel = np.zeros(model.nv)
    qvel[dof] = speed
    sim = simulator(model)
    episode = sim.run(sim.initial_state(model.qpos0, qvel), np.zeros((1000, model.nu)),
                      period=0.3)
    assert getattr(episode, trend) == pytest.approx(speed, rel=rel)


@pytest.mark.parametrize("early_stop", [True, False])
def test_the_tick_checks_over_a_batch_miss_no_stop(early_stop):
    """EpisodeStream's check per control tick (_may_stop, reductions over the batch) says no
    episode stops only when the row-wise rules (_diverged, and _fallen under early stop) hold
    for none: on real states after 0.1 s, standing, tipped, with a time or a value gone."""
    model = table_model()
    sim = simulator(model, early_stop=early_stop)
    states = np.empty((40, 50, sim.nstate))
    sim.run(sim.initial_state(model.qpos0, np.zeros(model.nv)), gait(50),
            states=states[0])
    qpos, qvel = tipping_start(model)
    for k in range(1, 40):  # a real state at 0.1 s after a start from the tipping family
        start = sim.initial_state(qpos, qvel * (k / 20.0))
        sim.run(start, gait(50, 0.8), states=states[k])
    last, due = states[:, -1].copy(), np.full(40, 0.1)
    rng = np.random.default_rng(0)
    cases = [last[:8]]  # a standing batch and one with real falls among the tipping starts
    cases.append(last[rng.permutation(40)])
    for col, value in ((0, 0.0), (5, np.nan), (9, np.inf)):  # a reset's time; NaN; inf
        bad = last[:6].copy()
        bad[3, col] = value
        cases.append(bad)
    for batch in cases:
        row_rule = sim._diverged(batch, due[:len(batch)])
        if early_stop:
            row_rule = row_rule | sim._fallen(batch)
        assert sim._may_stop(batch, due[:len(batch)]) == bool(row_rule.any())
    assert any(sim._fallen(batch).any() for batch in cases)  # the test has falls to find
    assert not sim._may_stop(last[:1], due[:1])  # and a batch where none stops
