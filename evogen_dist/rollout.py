"""Episodes in MuJoCo: actuator targets (T, nu) -> trajectory summary.

The whole reference trajectory is computed with numpy before stepping; MuJoCo then steps it
with `mujoco.rollout` in chunks of `sim.check_interval` seconds, with no Python work per step.
Each chunk starts from the previous chunk's full physics state and solver warm start, so a
chunked episode equals one uninterrupted `mj_step` loop bitwise. Between chunks the episode
is stopped once the creature has fallen (if `sim.early_stop`).

Divergence is data, not an exception: MuJoCo resets a diverged simulation to its initial
pose (mjWARN_BADQACC), which would score as standing still, so a chunk whose time column
jumps back, or whose state is not finite, marks the episode as diverged.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from numpy.typing import NDArray

FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


@dataclass(frozen=True)
class FallRule:
    """When the creature counts as fallen: root below `min_height` (m) or its up axis' world
    z component below `min_up` (the cosine of the largest tilt)."""

    min_height: float
    min_up: float


@dataclass(frozen=True)
class Episode:
    """Summary of one simulated episode (SI units)."""

    distance: float  # m, root displacement along +x (at the stop, if stopped early)
    drift: float  # m, root displacement along y
    heading: float  # rad, the root's yaw at the end (0: still facing +x)
    max_height: float  # m, highest root z
    fell: bool
    fall_time: float  # s, first time the fall rule held (duration if never)
    diverged: bool
    work: float  # J, integral of sum |actuator force x actuator velocity| dt
    simulated: float  # s, simulated time (shorter than planned when stopped early)


def yaw(quat: NDArray) -> float:
    """Heading (rad) of a body with orientation quat (w, x, y, z): its x axis' angle about
    world z."""
    w, x, y, z = quat
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


class Simulator:
    """One compiled model and MjData per thread slot, reused for every episode of a rank.

    root_qposadr: qpos address of the free root joint (x y z qw qx qy qz).
    """

    def __init__(self, model: mujoco.MjModel, *, root_qposadr: int, fall: FallRule,
                 check_steps: int, early_stop: bool) -> None:
        if check_steps < 1:
            raise ValueError(f"check_steps: expected >= 1, got {check_steps}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.fall = fall
        self.check_steps = check_steps
        self.early_stop = early_stop
        self.nstate = mujoco.mj_stateSize(model, FULLPHYSICS)
        self._qpos = 1 + root_qposadr  # state column of the root x (column 0 is time)
        self._qvel = 1 + model.nq
        self._engine = mj_rollout.Rollout(nthread=0)
        self._models, self._datas = [model], [self.data]  # what rollout takes, built once
        self._no_sensors = np.empty((1, 0, model.nsensordata))
        gear = model.actuator_gear[:, 0]
        self._gain = model.actuator_gainprm[:, 0]
        self._bias = model.actuator_biasprm[:, :3]
        self._force_lo, self._force_hi = model.actuator_forcerange.T
        limited = model.actuator_forcelimited.astype(bool)
        self._force_lo = np.where(limited, self._force_lo, -np.inf)
        self._force_hi = np.where(limited, self._force_hi, np.inf)
        joints = model.actuator_trnid[:, 0]
        self._act_qpos = 1 + model.jnt_qposadr[joints]
        self._act_qvel = 1 + model.nq + model.jnt_dofadr[joints]
        self._gear = gear

    def initial_state(self, qpos: NDArray, qvel: NDArray) -> NDArray:
        """(nstate,) full physics state at time 0 with the given qpos (nq,) and qvel (nv,)."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        state = np.empty(self.nstate)
        mujoco.mj_getState(self.model, d, state, FULLPHYSICS)
        return state

    def run(self, initial_state: NDArray, ctrl: NDArray, *, states: NDArray | None = None
            ) -> Episode:
        """Simulate ctrl (T, nu) from initial_state (nstate,); fills states (T, nstate) if
        given (else an internal buffer) with the state after every step."""
        n_steps = ctrl.shape[0]
        if states is None:
            states = np.empty((n_steps, self.nstate))
        model, d = self.model, self.data
        mujoco.mj_resetData(model, d)  # clears warnings and the warm start
        start = np.ascontiguousarray(initial_state, dtype=np.float64).reshape(1, -1)
        warm = np.zeros((1, model.nv))
        ctrl = np.ascontiguousarray(ctrl, dtype=np.float64)
        dt = model.opt.timestep
        t0 = float(initial_state[0])
        fall_step = -1
        diverged = False
        done = 0
        # Without early stop nothing needs checking between chunks: one rollout call (equal
        # bitwise to chunks; only a diverged episode's `simulated` is then the full length).
        chunk_steps = self.check_steps if self.early_stop else n_steps
        while done < n_steps:
            n = min(chunk_steps, n_steps - done)
            chunk = states[done:done + n]
            self._engine.rollout(
                self._models, self._datas, start, ctrl[done:done + n].reshape(1, n, -1),
                skip_checks=True,
                nstep=n, initial_warmstart=warm, state=chunk.reshape(1, n, -1),
                sensordata=self._sensors(n))
            if self._diverged(chunk, t0 + (done + n) * dt, dt):
                diverged = True
                done += n
                break
            if fall_step < 0:
                fallen = np.flatnonzero(self._fallen(chunk))
                if fallen.size:
                    fall_step = done + int(fallen[0])
            done += n
            if fall_step >= 0 and self.early_stop:
                break
            start = chunk[-1:]
            warm = d.qacc_warmstart.reshape(1, -1).copy()
        return self._summarise(initial_state, ctrl[:done], states[:done], fall_step, diverged)

    def _sensors(self, n_steps: int) -> NDArray:
        """(1, n_steps, nsensordata) scratch output for rollout (the built-ins have none)."""
        if self._no_sensors.shape[1] < n_steps:
            self._no_sensors = np.empty((1, n_steps, self.model.nsensordata))
        return self._no_sensors[:, :n_steps]

    def _diverged(self, chunk: NDArray, end_time: float, dt: float) -> bool:
        """A chunk diverged if MuJoCo reset the simulation (its reaction to a bad qpos, qvel
        or qacc: time starts again from 0) or left a non-finite state (it would persist to
        the last row)."""
        return abs(chunk[-1, 0] - end_time) > 0.5 * dt or not np.isfinite(chunk[-1]).all()

    def _fallen(self, states: NDArray) -> NDArray:
        """(T,) whether the fall rule holds after each step of states (T, nstate)."""
        height = states[:, self._qpos + 2]
        qx, qy = states[:, self._qpos + 4], states[:, self._qpos + 5]
        up_z = 1.0 - 2.0 * (qx * qx + qy * qy)  # world z of the body's z axis
        return (height < self.fall.min_height) | (up_z < self.fall.min_up)

    def _summarise(self, initial_state: NDArray, ctrl: NDArray, states: NDArray,
                   fall_step: int, diverged: bool) -> Episode:
        dt = self.model.opt.timestep
        simulated = states.shape[0] * dt
        if diverged or states.shape[0] == 0:
            return Episode(distance=0.0, drift=0.0, heading=0.0,
                           max_height=float(initial_state[self._qpos + 2]),
                           fell=fall_step >= 0, fall_time=simulated, diverged=diverged,
                           work=0.0, simulated=simulated)
        before = np.vstack([initial_state[None], states[:-1]])  # state at each step's start
        length = self._gear * before[:, self._act_qpos]
        velocity = self._gear * before[:, self._act_qvel]
        target = np.clip(ctrl, self.model.actuator_ctrlrange[:, 0],
                         self.model.actuator_ctrlrange[:, 1])
        force = np.clip(self._gain * target + self._bias[:, 0] + self._bias[:, 1] * length
                        + self._bias[:, 2] * velocity, self._force_lo, self._force_hi)
        root = self._qpos
        return Episode(
            distance=float(states[-1, root] - initial_state[root]),
            drift=float(states[-1, root + 1] - initial_state[root + 1]),
            heading=yaw(states[-1, root + 3:root + 7]) - yaw(initial_state[root + 3:root + 7]),
            max_height=float(states[:, root + 2].max()),
            fell=fall_step >= 0,
            fall_time=(fall_step + 1) * dt if fall_step >= 0 else simulated,
            diverged=False,
            work=float(np.abs(force * velocity).sum() * dt),
            simulated=simulated,
        )
