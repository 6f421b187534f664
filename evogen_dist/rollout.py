"""Episodes in MuJoCo: actuator targets (T, nu) -> trajectory summary.

The whole reference trajectory is computed with numpy before stepping; MuJoCo then steps it
with `mujoco.rollout` in chunks of `sim.check_interval` seconds, with no Python work per step.
Each chunk starts from the previous chunk's full physics state and solver warm start, so a
chunked episode equals one uninterrupted `mj_step` loop bitwise.

An episode ends at the first step where the creature has fallen, or at its planned length:
its summary is taken there. With `sim.early_stop` the stepping stops after the first chunk
whose last state is fallen; the chunk size only trades wasted steps after a fall against
Python work between chunks, and never changes the Episode (only `simulated`).

Divergence is data, not an exception: MuJoCo resets a diverged simulation to its initial
pose (mjWARN_BADQACC), which would score as standing still, so a state whose time is not
its step's, or that is not finite, marks the episode as diverged, unless it fell before.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout
from numpy.typing import NDArray

if TYPE_CHECKING:
    from evogen_dist.stance import FootfallTarget

FULLPHYSICS = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
_YAW_MARGIN = 1e-6  # rad beyond yaw_limit before an episode stops (see Simulator._turned)


@dataclass(frozen=True)
class FallRule:
    """When the creature counts as fallen: root below `min_height` (m) or its up axis' world
    z component below `min_up` (the cosine of the largest tilt)."""

    min_height: float
    min_up: float


@dataclass(frozen=True)
class Episode:
    """Summary of one simulated episode (SI units)."""

    distance: float  # m, root displacement along +x at the episode's end (the fall, or T)
    drift: float  # m, root displacement along y at the end
    heading: float  # rad, change of the root's yaw at the end, unwrapped (+: turned left)
    max_yaw: float  # rad, largest |change of the root's yaw| until the end
    turn_rate: float  # rad/s, the yaw's trend over the episode's second half (period_trend)
    steady_speed: float  # m/s, the forward displacement's trend over the same whole periods
    max_height: float  # m, highest root z until the end
    fell: bool
    fall_time: float  # s, when the fall rule first held; else the end (planned, or divergence)
    diverged: bool
    work: float  # J, integral of sum |actuator force x actuator velocity| dt until the end
    # (NaN if the Simulator was built with work=False)
    simulated: float  # s, simulated time (shorter than planned when stopped early)
    # footfall error (stance.FootfallTarget.error) until the end, if the Simulator has feet;
    # else NaN
    footfall: float = math.nan


def yaw(quats: NDArray) -> NDArray:
    """(...,) heading (rad, in [-pi, pi]) of bodies with orientations quats (..., 4) as
    (w, x, y, z): the body x axis' angle about world z."""
    w, x, y, z = np.moveaxis(quats, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap(angles: NDArray) -> NDArray:
    """angles (...,) rad, wrapped into [-pi, pi] (a new array)."""
    return angles - 2.0 * np.pi * np.round(angles / (2.0 * np.pi))


def whole_periods(steps: int, dt: float, period: float | None) -> tuple[int, float]:
    """(k, steps per period): the most whole gait periods of `period` s that fit in the
    second half of an episode of `steps` steps of dt s (k = 0 without a period, or with one
    shorter than a step)."""
    per = 0.0 if period is None else period / dt
    return (int(0.5 * steps // per) if per >= 1 else 0), per


def period_trend(values: NDArray, dt: float, period: float | None) -> float:
    """Units of values per s: the trend of values (S,) (a change from the start, after each
    step of dt s) without the swing within a stride: the mean over the last gait period minus
    the mean over the period k whole periods before, over k periods, for the largest k that
    fits in the second half of the episode. A periodic swing cancels and a start-up transient
    is left out; a steady turn (yaw) or a steady speed (forward displacement) remains. Without
    a period, or with less than one period in that half, it is the end's value over the
    episode's length.
    """
    steps = len(values)
    k, per = whole_periods(steps, dt, period)
    if k == 0:
        return float(values[-1] / (steps * dt))
    window, shift = round(per), round(k * per)
    late = values[steps - window:].mean()
    early = values[steps - window - shift:steps - shift].mean()
    return float((late - early) / (shift * dt))


class BatchLaw(Protocol):
    """A control law over a batch of episodes, for Simulator.run_batch."""

    def targets(self, step: int, current: NDArray) -> NDArray:
        """(b, tick, nu) contiguous, the actuator targets of the tick's steps from `step` on,
        of the b episodes still stepping, from their states at the tick's start current
        (b, nstate) (rows in the batch's order)."""

    def keep(self, rows: NDArray) -> None:
        """Some episodes stopped: rows (b,) bool, True for those that step on (the next
        targets call's rows)."""


def _limits(ranges: NDArray, limited: NDArray) -> tuple[NDArray, NDArray]:
    """(lower, upper), each (n, 1), of an actuator range (n, 2); unbounded where not limited."""
    on = limited.astype(bool)[:, None]
    return np.where(on, ranges[:, :1], -np.inf), np.where(on, ranges[:, 1:], np.inf)


class Simulator:
    """One compiled model and MjData per thread slot, reused for every episode of a rank.

    root_qposadr: qpos address of the free root joint (x y z qw qx qy qz).
    work: whether episodes sum the actuators' mechanical work (else Episode.work is NaN).
    yaw_limit: rad; if given, an episode also stops at a check (every check_steps steps)
    once its yaw has turned more than this from its start's: the 60 s test's heading check
    (judge.py) then fails it whatever would follow, so its verdict is decided.
    feet: the feet's contact sensors and a style's pattern (model compiled by
    stance.footfall_target); episodes then score Episode.footfall.
    """

    def __init__(self, model: mujoco.MjModel, *, root_qposadr: int, fall: FallRule,
                 check_steps: int, early_stop: bool, work: bool = True,
                 yaw_limit: float | None = None, feet: FootfallTarget | None = None) -> None:
        if check_steps < 1:
            raise ValueError(f"check_steps: expected >= 1, got {check_steps}")
        self.model = model
        self.data = mujoco.MjData(model)
        self.fall = fall
        self.check_steps = check_steps
        self.early_stop = early_stop
        self.work = work
        self.yaw_limit = yaw_limit
        self.feet = feet
        self.nstate = mujoco.mj_stateSize(model, FULLPHYSICS)
        self._dt = model.opt.timestep
        self._qpos = 1 + root_qposadr  # state column of the root x (column 0 is time)
        self._engine = mj_rollout.Rollout(nthread=0)
        self._models, self._datas = [model], [self.data]  # what rollout takes, built once
        self._no_sensors = np.empty((1, 0, model.nsensordata))
        # Per-actuator constants of the work, as (nu, 1) columns (see _work).
        self._gain = model.actuator_gainprm[:, :1].copy()
        self._bias = model.actuator_biasprm[:, :3].T.copy()[:, :, None]  # (3, nu, 1)
        self._force_lo, self._force_hi = _limits(model.actuator_forcerange,
                                                 model.actuator_forcelimited)
        self._ctrl_lo, self._ctrl_hi = _limits(model.actuator_ctrlrange,
                                               model.actuator_ctrllimited)
        joints = model.actuator_trnid[:, 0]
        self._act_state = np.concatenate([1 + model.jnt_qposadr[joints],  # state columns
                                          1 + model.nq + model.jnt_dofadr[joints]])
        self._gear = np.tile(model.actuator_gear[:, :1], (2, 1))  # (2 nu, 1)
        self._zero_warmstart = np.zeros((1, model.nv))

    def initial_state(self, qpos: NDArray, qvel: NDArray) -> NDArray:
        """(nstate,) full physics state at time 0 with the given qpos (nq,) and qvel (nv,)."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[:] = qpos
        d.qvel[:] = qvel
        state = np.empty(self.nstate)
        mujoco.mj_getState(self.model, d, state, FULLPHYSICS)
        return state

    def run(self, initial_state: NDArray, ctrl: NDArray, *, states: NDArray | None = None,
            period: float | None = None, kicks: dict[int, NDArray] | None = None,
            progress: Callable[[int], object] | None = None) -> Episode:
        """Simulate ctrl (T, nu) from initial_state (nstate,); fills states (T, nstate) if
        given (else an internal buffer) with the state after every simulated step.
        period: s, the gait's period, over whose multiples Episode.turn_rate and
        steady_speed are measured.
        `progress(n)` is called after each chunk of n steps. kicks: {step: (nv,) qvel
        change} added to the state before that step (a push; the chunks split there).

        Stepping stops after a chunk whose last state is diverged, (early stop) fallen, or
        turned past yaw_limit; a fall that the chunks' last states miss is still found by the
        summary.
        """
        n_steps = ctrl.shape[0]
        if states is None:
            states = np.empty((n_steps, self.nstate))
        ctrl = np.ascontiguousarray(ctrl, dtype=np.float64)
        start = np.ascontiguousarray(initial_state, dtype=np.float64).reshape(1, -1)
        warm = self._zero_warmstart
        t0, dt = float(initial_state[0]), self._dt
        # Without early stop or a yaw limit nothing is checked between chunks: one call.
        checked = self.early_stop or self.yaw_limit is not None
        chunk_steps = self.check_steps if checked else n_steps
        start_yaw = self._start_yaws(start)
        done, diverged = 0, False
        kick_steps = sorted(k for k in (kicks or {}) if 0 <= k < n_steps)
        qvel = slice(1 + self.model.nq, 1 + self.model.nq + self.model.nv)
        feet = self.feet
        contact = None if feet is None else np.empty((n_steps, len(feet.sensors)), dtype=bool)
        while done < n_steps:
            if kick_steps and kick_steps[0] == done:
                start = start.copy()
                start[0, qvel] += kicks[kick_steps.pop(0)]
            n = min(chunk_steps, n_steps - done, *(k - done for k in kick_steps[:1]))
            chunk = states[done:done + n]
            sensors = self._sensors(n)
            # rollout sets the full physics state, the warm start and ctrl, and clears the
            # warnings: nothing of the previous episode carries over.
            self._engine.rollout(
                self._models, self._datas, start, ctrl[done:done + n].reshape(1, n, -1),
                skip_checks=True, nstep=n, initial_warmstart=warm,
                state=chunk.reshape(1, n, -1), sensordata=sensors)
            if contact is not None:
                contact[done:done + n] = feet.contacts(sensors[0])
            done += n
            if progress is not None:
                progress(n)
            diverged = self._diverged_at(chunk[-1], t0 + done * dt)
            if diverged or (self.early_stop and self._fallen_at(chunk[-1])) \
                    or (self.yaw_limit is not None and self._turned(chunk[-1:], start_yaw)[0]):
                break
            start = chunk[-1:]
            warm = self.data.qacc_warmstart.reshape(1, -1).copy()
        return self._summarise(initial_state, ctrl[:done], states[:done], diverged, period,
                               contact=None if contact is None else contact[:done])

    def run_batch(self, starts: NDArray, n_steps: NDArray, tick: int, law: BatchLaw, *,
                  states: NDArray | None = None, periods: NDArray | None = None,
                  heading_cmd: NDArray | None = None,
                  kicks: dict[int, NDArray] | None = None,
                  progress: Callable[[int], object] | None = None) -> list[Episode]:
        """Closed-loop episodes, stepped together with one rollout call per control tick.

        starts: (B, nstate) start states; n_steps: (B,) planned steps of each.
        law: the targets of each tick's steps from the states at its start (BatchLaw). Every
        tick starts MuJoCo's solver cold (zero warm start), so that an episode's steps
        depend on its own inputs alone, whatever else is in the batch.
        states: (B, >= max n_steps, nstate) buffer for the states after every step.
        periods: (B,) s, the gaits' periods for the turn rate. heading_cmd: (B,) rad, the
        heading each episode is judged in (see _summarise; default 0).
        kicks: {step: (B, nv) qvel change of each episode} added at that step's tick start
        (step a multiple of tick): pushes.
        An episode stops at its planned length, when diverged, or (early stop) fallen at a
        tick's end, or turned past yaw_limit at the first tick's end after each check_steps;
        the tick grid is the same for every episode (a last partial tick is stepped in full
        and cut).
        """
        n_batch, longest = len(starts), int(np.max(n_steps))
        nu, nv = self.model.nu, self.model.nv
        if states is None:
            states = np.empty((n_batch, longest, self.nstate))
        applied = np.empty((n_batch, longest, nu)) if self.work else None  # for the work
        feet = self.feet
        contact = (None if feet is None else
                   np.empty((n_batch, longest, len(feet.sensors)), dtype=bool))
        steps_of = np.zeros(n_batch, dtype=int)
        diverged = np.zeros(n_batch, dtype=bool)
        # The episodes still stepping, and what the tick needs of them, row-aligned: their
        # states, start times and planned steps; compacted when some stop.
        active = np.arange(n_batch)
        now = np.array(starts, dtype=np.float64)
        t0, planned = now[:, 0].copy(), np.asarray(n_steps)
        start_yaw = self._start_yaws(now)
        next_end = int(planned.min())  # the first planned end among them
        out = np.empty((n_batch, tick, self.nstate))
        sensors = np.empty((n_batch, tick, self.model.nsensordata))
        zeros = np.zeros((n_batch, nv))
        models = self._models * n_batch
        qvel = 1 + self.model.nq  # state column of qvel[0]
        done = 0
        while active.size:
            b = active.size
            if kicks and done in kicks:
                now[:, qvel:qvel + nv] += kicks[done][active]
            ctrl = law.targets(done, now)
            self._engine.rollout(
                models[:b], self._datas, now, ctrl, skip_checks=True, nstep=tick,
                initial_warmstart=zeros[:b], state=out[:b], sensordata=sensors[:b])
            take = min(tick, longest - done)
            rows = slice(None) if b == n_batch else active
            states[rows, done:done + take] = out[:b, :take]
            if applied is not None:
                applied[rows, done:done + take] = ctrl[:, :take]
            if contact is not None:
                contact[rows, done:done + take] = feet.contacts(sensors[:b, :take])
            done += tick
            if progress is not None:
                progress(take)
            last = out[:b, tick - 1]
            due = t0 + done * self._dt
            turned = (self._turned(last, start_yaw)
                      if start_yaw is not None and done % self.check_steps < tick else None)
            if done < next_end and not self._may_stop(last, due) \
                    and (turned is None or not turned.any()):
                now = last.copy()
                continue
            bad = self._diverged(last, due)
            stop = bad | self._fallen(last) if self.early_stop else bad
            stop = stop | (planned <= done)
            if turned is not None:
                stop |= turned
            if not stop.any():
                now = last.copy()
                continue
            ended = active[stop]
            diverged[ended] = bad[stop]
            steps_of[ended] = np.minimum(done, n_steps[ended])
            going = ~stop
            active, now, t0, planned = active[going], last[going], t0[going], planned[going]
            if start_yaw is not None:
                start_yaw = start_yaw[going]
            if active.size:
                next_end = int(planned.min())
                law.keep(going)
        return [self._summarise(starts[e], None if applied is None else applied[e, :steps_of[e]],
                                states[e, :steps_of[e]], bool(diverged[e]),
                                None if periods is None else periods[e],
                                0.0 if heading_cmd is None else float(heading_cmd[e]),
                                contact=None if contact is None else contact[e, :steps_of[e]])
                for e in range(n_batch)]

    def _start_yaws(self, starts: NDArray) -> NDArray | None:
        """(B,) rad, the yaws of start states (B, nstate), if episodes stop at yaw_limit."""
        if self.yaw_limit is None:
            return None
        quats = self._qpos + 3
        return yaw(starts[:, quats:quats + 4])

    def _turned(self, states: NDArray, start_yaw: NDArray) -> NDArray:
        """(b,) whether each of states (b, nstate) has turned more than yaw_limit from its
        start's yaw start_yaw (b,). The wrapped difference is at most the unwrapped one that
        the summary reads, and a step or check turns the body far less than pi, so the first
        check past the limit is the first the summary sees; the margin covers the rounding
        of the summary's sum of steps."""
        quats = self._qpos + 3
        change = wrap(yaw(states[:, quats:quats + 4]) - start_yaw)
        return np.abs(change) > self.yaw_limit + _YAW_MARGIN

    def _sensors(self, n_steps: int) -> NDArray:
        """(1, n_steps, nsensordata) scratch output for rollout (the built-ins have none)."""
        if self._no_sensors.shape[1] < n_steps:
            self._no_sensors = np.empty((1, n_steps, self.model.nsensordata))
        return self._no_sensors[:, :n_steps]

    def _diverged_at(self, state: NDArray, time: float) -> bool:
        """Whether the run that reached state (nstate,), due at `time`, diverged on the way:
        MuJoCo's reaction to a bad qpos, qvel or qacc is a reset (time starts again from 0,
        and rollout repeats that state to the end of the chunk), and a non-finite state
        persists."""
        return not (abs(state[0] - time) <= 0.5 * self._dt and math.isfinite(state.sum()))

    def _diverged(self, states: NDArray, due: NDArray) -> NDArray:
        """(b,) whether each of states (b, nstate), due at times due (b,) s, shows a
        divergence (see _diverged_at)."""
        return ~((np.abs(states[:, 0] - due) <= 0.5 * self._dt)
                 & np.isfinite(states).all(axis=1))

    def _may_stop(self, states: NDArray, due: NDArray) -> bool:
        """False only if none of states (b, nstate), due at times due (b,) s, is diverged
        (_diverged) or, under early stop, fallen (_fallen): a few reductions over the batch
        instead of the rules' row-wise arithmetic (this runs every control tick). Each bound
        is conservative: a sum is finite only if every term is, and rounding is monotonic."""
        if not (np.maximum.reduce(np.abs(states[:, 0] - due)) <= 0.5 * self._dt
                and math.isfinite(np.add.reduce(states, axis=None))):
            return True
        if not self.early_stop:
            return False
        qx, qy = states[:, self._qpos + 4], states[:, self._qpos + 5]
        tilt = float(np.maximum.reduce(qx * qx + qy * qy))
        return bool(np.minimum.reduce(states[:, self._qpos + 2]) < self.fall.min_height
                    or 1.0 - 2.0 * tilt < self.fall.min_up)

    def _fallen_at(self, state: NDArray) -> bool:
        """Whether the fall rule holds in state (nstate,): `_fallen` for one state, in scalar
        arithmetic (it runs after every chunk, where numpy calls cost more than the rule)."""
        root = self._qpos
        qx, qy = state[root + 4], state[root + 5]
        return bool(state[root + 2] < self.fall.min_height
                    or 1.0 - 2.0 * (qx * qx + qy * qy) < self.fall.min_up)

    def _fallen(self, states: NDArray) -> NDArray:
        """(T,) whether the fall rule holds after each step of states (T, nstate)."""
        height = states[:, self._qpos + 2]
        qx, qy = states[:, self._qpos + 4], states[:, self._qpos + 5]
        up_z = 1.0 - 2.0 * (qx * qx + qy * qy)  # world z of the body's z axis
        return (height < self.fall.min_height) | (up_z < self.fall.min_up)

    def _first_diverged(self, initial_state: NDArray, states: NDArray) -> int:
        """Index of the first of states (S, nstate) that shows the divergence the last one
        shows: its time is not the step's, or it is not finite."""
        dt = self._dt
        due = initial_state[0] + np.arange(1, len(states) + 1) * dt
        bad = ~(np.abs(states[:, 0] - due) <= 0.5 * dt) | ~np.isfinite(states).all(axis=1)
        return int(np.argmax(bad))

    def _summarise(self, initial_state: NDArray, ctrl: NDArray | None, states: NDArray,
                   diverged: bool, period: float | None, heading_cmd: float = 0.0, *,
                   contact: NDArray | None = None) -> Episode:
        """The Episode of ctrl (S, nu) stepped from initial_state into states (S, nstate),
        whose last state is diverged if `diverged`, of a gait with `period` s (ctrl is read
        for the work only: None if the Simulator has work=False); contact (S, F): the feet's
        floor contacts at each step, if the Simulator has feet.

        heading_cmd != 0 (rad, an episode commanded to turn): distance and drift are taken
        along and across that heading, `heading` is the end's heading error and `max_yaw`
        its absolute value (the heading from the start is the command's to change)."""
        dt = self._dt
        simulated = len(states) * dt
        healthy = self._first_diverged(initial_state, states) if diverged else len(states)
        fallen = self._fallen(states[:healthy])
        end = int(np.argmax(fallen)) + 1 if healthy and fallen.any() else 0
        root = self._qpos
        if diverged and not end:  # diverged before any fall
            return Episode(distance=0.0, drift=0.0, heading=0.0, max_yaw=0.0, turn_rate=0.0,
                           steady_speed=0.0, max_height=float(initial_state[root + 2]), fell=False,
                           fall_time=healthy * dt, diverged=True, work=0.0, simulated=simulated)
        fell = end > 0
        end = end or len(states)
        final = states[end - 1]
        turned = self._yaw_change(initial_state, states[:end])
        forward = states[:end, root] - initial_state[root]  # (S,) m
        dx, dy = final[root] - initial_state[root], final[root + 1] - initial_state[root + 1]
        max_yaw = float(np.abs(turned).max())
        if heading_cmd:
            c, s = math.cos(heading_cmd), math.sin(heading_cmd)
            dx, dy = dx * c + dy * s, dy * c - dx * s
            forward = forward * c + (states[:end, root + 1] - initial_state[root + 1]) * s
            turned = turned - heading_cmd
            max_yaw = abs(float(turned[-1]))
        return Episode(
            distance=float(dx),
            drift=float(dy),
            heading=float(turned[-1]),
            max_yaw=max_yaw,
            turn_rate=period_trend(turned, dt, period),
            steady_speed=period_trend(forward, dt, period),
            max_height=float(states[:end, root + 2].max()),
            fell=fell,
            fall_time=end * dt if fell else simulated,
            diverged=False,
            work=self._work(initial_state, ctrl[:end], states[:end]) if self.work else math.nan,
            simulated=simulated,
            footfall=(math.nan if contact is None else
                      self.feet.error(contact[:end], dt, period)),
        )

    def _yaw_change(self, initial_state: NDArray, states: NDArray) -> NDArray:
        """(S,) rad, the root's yaw after each of states (S, nstate) minus at initial_state,
        unwrapped (steps turn the body far less than pi)."""
        quats = self._qpos + 3
        headings = yaw(np.vstack([initial_state[None, quats:quats + 4],
                                  states[:, quats:quats + 4]]))
        return np.cumsum(wrap(np.diff(headings)))

    def _work(self, initial_state: NDArray, ctrl: NDArray, states: NDArray) -> float:
        """J, sum over steps and actuators of |force x velocity| dt, with MuJoCo's actuator
        force (gain target + bias, clipped to forcerange) and velocity at each step's start.
        Computed actuator-major, (nu, S), so the per-actuator constants are row scalars."""
        nu = self.model.nu
        before = np.empty((2 * nu, len(states)))  # actuator length; velocity
        before[:, 0] = initial_state[self._act_state]
        before[:, 1:] = states[:-1, self._act_state].T
        before *= self._gear
        length, velocity = before[:nu], before[nu:]
        force = np.maximum(ctrl.T, self._ctrl_lo)
        np.minimum(force, self._ctrl_hi, out=force)  # MuJoCo clamps ctrl to ctrlrange
        force *= self._gain
        force += self._bias[0]
        length *= self._bias[1]
        force += length
        np.multiply(velocity, self._bias[2], out=length)
        force += length
        np.maximum(force, self._force_lo, out=force)
        np.minimum(force, self._force_hi, out=force)
        force *= velocity
        return float(np.abs(force, out=force).sum() * self._dt)
