"""Chunked rollout == a plain per-step mj_step loop, bitwise; divergence and falls flagged."""

import mujoco
import numpy as np
import pytest

from evogen_dist.rollout import FULLPHYSICS, FallRule, Simulator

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


def simulator(model, check_steps=125, early_stop=False):
    return Simulator(model, root_qposadr=0, fall=FallRule(min_height=0.1, min_up=0.5),
                     check_steps=check_steps, early_stop=early_stop)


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
