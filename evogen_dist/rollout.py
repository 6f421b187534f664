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
import time
from collections import deque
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


class StreamLaw(Protocol):
    """A control law over the episodes of an EpisodeStream, whose constants are kept per slot."""

    def load(self, slot: int, constants: object) -> None:
        """An episode starts in `slot`: its constants (EpisodeSpec.law)."""

    def select(self, slots: NDArray, ticks: NDArray) -> None:
        """The episodes stepping are those in slots (b,) int, in that order (the rows of the
        next targets calls), until the next select; ticks (b,) int: the index of the control
        tick each is at."""

    def targets(self, current: NDArray) -> NDArray:
        """(b, K, nu) contiguous, the actuator targets of the selected episodes' next control
        tick (K steps; each call moves them one tick on), from their states at the tick's
        start current (b, nstate)."""


@dataclass(frozen=True)
class EpisodeSpec:
    """One closed-loop episode for an EpisodeStream."""

    key: object  # the caller's name for it, returned with its Episode
    start: NDArray  # (nstate,) start state
    n_steps: int  # planned steps
    law: object  # what StreamLaw.load takes for it
    period: float | None = None  # s, the gait's period (Simulator.run's)
    heading_cmd: float = 0.0  # rad, the heading it is judged in (Simulator._summarise's)
    kicks: dict[int, NDArray] | None = None  # {step (a multiple of the tick): (nv,) qvel change}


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

    def stream(self, law: StreamLaw, tick: int, capacity: int, longest: int) -> EpisodeStream:
        """An EpisodeStream on this Simulator (see there): at most `capacity` episodes of at
        most `longest` steps stepped together, `tick` steps per control tick."""
        return EpisodeStream(self, law, tick, capacity, longest)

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


class EpisodeStream:
    """Closed-loop episodes stepped together, one rollout call per control tick, that start as
    slots free up (continuous batching): `add` queues an episode, `step` starts queued ones in
    the free slots, steps every episode in a slot by one tick and returns those that ended.

    Every tick starts MuJoCo's solver cold (zero warm start) and the law is elementwise, so an
    episode's steps depend on its own inputs alone, whatever else is in the batch and
    whenever it started: its Episode is the same bits in any stream.
    An episode stops at its planned length, when diverged, or (early stop) fallen at a tick's
    end, or turned past the Simulator's yaw_limit at the first tick's end after each of its
    check_steps; a last partial tick is stepped in full and cut. Each slot keeps the states
    of its episode's every step (`states`, (capacity, longest rounded up to ticks, nstate)).
    """

    def __init__(self, sim: Simulator, law: StreamLaw, tick: int, capacity: int,
                 longest: int) -> None:
        self.sim, self.law, self.tick, self.capacity = sim, law, tick, capacity
        model = sim.model
        width = -(-longest // tick) * tick
        self.states = np.empty((capacity, width, sim.nstate))
        self._applied = np.empty((capacity, width, model.nu)) if sim.work else None  # work
        self._contact = (None if sim.feet is None else
                         np.empty((capacity, width, len(sim.feet.sensors)), dtype=bool))
        self._specs: list[EpisodeSpec | None] = [None] * capacity
        self._free = list(range(capacity - 1, -1, -1))  # pop() takes the lowest slot
        self._queued: deque[EpisodeSpec] = deque()
        # s of wall time: the sum over ticks of the tick's time over the episodes it stepped,
        # and its value when each slot's episode started. A tick's time runs from the end of
        # the last step (the caller's work between two steps included) while any episode
        # steps, else from the start of the step.
        self._shared_s, self._joined_s = 0.0, np.zeros(capacity)
        self._mark: float | None = None
        # The episodes stepping, row-aligned: slot, state, steps done, start time, planned
        # steps, start yaw (if yaw_limit), next kick's step (-1: none); compacted as they end.
        self._slot = np.empty(0, dtype=int)
        self._now = np.empty((0, sim.nstate))
        self._done = np.empty(0, dtype=int)
        self._t0, self._planned = np.empty(0), np.empty(0, dtype=int)
        self._start_yaw = None if sim.yaw_limit is None else np.empty(0)
        self._next_kick = np.empty(0, dtype=int)
        self._until_end = 0  # steps until the first planned end among them
        self._until_kick = 0  # steps until the next kick among them (< 0: none)
        self._out = np.empty((capacity, tick, sim.nstate))
        self._sensors = np.empty((capacity, tick, model.nsensordata))
        self._zeros = np.zeros((capacity, model.nv))
        self._models = sim._models * capacity
        self._offsets = np.arange(tick)
        self._qvel = slice(1 + model.nq, 1 + model.nq + model.nv)

    def add(self, spec: EpisodeSpec) -> None:
        """Queue an episode; it starts at the first `step` with a free slot."""
        self._queued.append(spec)

    @property
    def queued(self) -> int:
        """Episodes added and not started."""
        return len(self._queued)

    @property
    def stepping(self) -> int:
        """Episodes started and not ended."""
        return len(self._slot)

    def clear(self) -> None:
        """Drop every episode, queued or stepping."""
        self._queued.clear()
        self._specs = [None] * self.capacity
        self._free = list(range(self.capacity - 1, -1, -1))
        self._compact(np.zeros(len(self._slot), dtype=bool), self._now)
        self._mark = None

    def step(self) -> list[tuple[object, Episode, float]]:
        """Start queued episodes in the free slots, step every started one by one control
        tick; returns (key, Episode, s of wall time spent on it) of those that ended, in slot
        order ([] if nothing was stepping)."""
        clock = time.perf_counter() if self._mark is None else self._mark
        if self._queued and self._free:
            self._start()
        b = len(self._slot)
        if not b:
            return []
        sim, tick, now = self.sim, self.tick, self._now
        if self._until_kick == 0:
            for row in np.flatnonzero(self._next_kick == self._done):
                kicks = self._specs[self._slot[row]].kicks
                now[row, self._qvel] += kicks[int(self._done[row])]
                later = [k for k in kicks if k > self._done[row]]
                self._next_kick[row] = min(later) if later else -1
            self._until_kick = self._steps_to_kick()
        ctrl = self.law.targets(now)
        out = self._out[:b]
        sim._engine.rollout(self._models[:b], sim._datas, now, ctrl, skip_checks=True,
                            nstep=tick, initial_warmstart=self._zeros[:b], state=out,
                            sensordata=self._sensors[:b])
        steps = self._done[:, None] + self._offsets  # (b, K) the tick's step indices
        slots = self._slot[:, None]
        self.states[slots, steps] = out
        if self._applied is not None:
            self._applied[slots, steps] = ctrl
        if self._contact is not None:
            self._contact[slots, steps] = sim.feet.contacts(self._sensors[:b])
        self._done += tick
        self._until_end -= tick
        self._until_kick -= tick
        last = out[:, tick - 1]
        due = self._t0 + self._done * sim._dt
        turned = None
        if self._start_yaw is not None:
            checked = self._done % sim.check_steps < tick
            if checked.any():
                turned = checked & sim._turned(last, self._start_yaw)
        if self._until_end > 0 and not sim._may_stop(last, due) \
                and (turned is None or not turned.any()):
            self._now = last.copy()
            self._mark = time.perf_counter()
            self._shared_s += (self._mark - clock) / b
            return []
        bad = sim._diverged(last, due)
        stop = bad | (self._planned <= self._done)  # a new array: `bad` stays the divergence
        if sim.early_stop:
            stop |= sim._fallen(last)
        if turned is not None:
            stop |= turned
        self._mark = time.perf_counter()
        self._shared_s += (self._mark - clock) / b
        if not stop.any():
            self._now = last.copy()
            return []
        ended = [self._end(row, bool(bad[row])) for row in np.flatnonzero(stop)]
        self._compact(~stop, last)
        self._mark = time.perf_counter() if len(self._slot) else None
        return ended

    def _start(self) -> None:
        """Move queued episodes into the free slots: the rows' arrays grow, the law selects."""
        sim, new = self.sim, []
        while self._queued and self._free:
            slot, spec = self._free.pop(), self._queued.popleft()
            self._specs[slot] = spec
            self._joined_s[slot] = self._shared_s
            self.law.load(slot, spec.law)
            new.append((slot, spec))
        starts = np.array([spec.start for _, spec in new], dtype=np.float64)
        self._slot = np.concatenate([self._slot, [slot for slot, _ in new]]).astype(int)
        self._now = np.concatenate([self._now, starts])
        self._done = np.concatenate([self._done, np.zeros(len(new), dtype=int)])
        self._t0 = np.concatenate([self._t0, starts[:, 0]])
        planned = np.array([spec.n_steps for _, spec in new], dtype=int)
        self._planned = np.concatenate([self._planned, planned])
        if self._start_yaw is not None:
            self._start_yaw = np.concatenate([self._start_yaw, sim._start_yaws(starts)])
        first_kicks = [min(spec.kicks) if spec.kicks else -1 for _, spec in new]
        self._next_kick = np.concatenate([self._next_kick, first_kicks]).astype(int)
        self._until_end = int((self._planned - self._done).min())
        self._until_kick = self._steps_to_kick()
        self.law.select(self._slot, self._done // self.tick)

    def _steps_to_kick(self) -> int:
        """Steps until the next kick of an episode stepping (-1: none is due)."""
        due = self._next_kick[self._next_kick >= 0]
        return int((due - self._done[self._next_kick >= 0]).min()) if due.size else -1

    def _end(self, row: int, diverged: bool) -> tuple[object, Episode, float]:
        """The Episode of the episode in `row`, which stops now; frees its slot."""
        slot = int(self._slot[row])
        spec, self._specs[slot] = self._specs[slot], None
        clock = time.perf_counter()
        steps = min(int(self._done[row]), spec.n_steps)
        episode = self.sim._summarise(
            spec.start, None if self._applied is None else self._applied[slot, :steps],
            self.states[slot, :steps], diverged, spec.period, spec.heading_cmd,
            contact=None if self._contact is None else self._contact[slot, :steps])
        self._free.append(slot)
        seconds = self._shared_s - self._joined_s[slot] + time.perf_counter() - clock
        return spec.key, episode, float(seconds)

    def _compact(self, going: NDArray, last: NDArray) -> None:
        """Keep the rows of the episodes stepping on (going (b,) bool); `last`: their states."""
        self._slot, self._now = self._slot[going], last[going]
        self._done, self._t0 = self._done[going], self._t0[going]
        self._planned, self._next_kick = self._planned[going], self._next_kick[going]
        if self._start_yaw is not None:
            self._start_yaw = self._start_yaw[going]
        if len(self._slot):
            self._until_end = int((self._planned - self._done).min())
            self._until_kick = self._steps_to_kick()
            self.law.select(self._slot, self._done // self.tick)
