"""Balance and heading feedback on the servo targets: the paper's next step (its Sec. 5,
"learning balance feedback policies"), learned by CMA-ES with the signals.

feedback.law=reflex. At the start of every control tick (K = round(1 / (rate dt)) physics
steps), from the state there, each joint j gets

    q*_j(t) = clip(c_j + (1 + k4_j s_j E) f_j(t) + k1_j h_j + k2_j h'_j + k3_j s_j E, range_j)

for the K steps t of the tick, where
    f_j(t)  the open-loop signal of Eq. 1 at each step (exactly as open loop), c_j the center;
    h_j     = ((R p_j)_z - (R0 p_j)_z) / h0: how far joint j's attachment point p_j has risen
            through the body's tilt since the start, over the standing height h0. p_j is the
            anchor, in the root body's frame (m), of the first joint of j's leg (of j itself
            for a joint in no leg); R the root's orientation now, R0 at the episode's start.
            Roll and pitch, seen where each leg acts: the legs on the low side see h < 0.
    h'_j    = (R (w x p_j))_z / h0 = ((R^T e_z) x w) . p_j / h0, its rate (1/s); w the
            root's angular velocity in its own frame (MuJoCo's free-joint qvel[3:6]).
    E       = clip(wrap(psi* - (psi - psi0)), +-heading_clip) (rad): the heading error, psi
            the yaw of the root's x axis, psi0 at the start, psi* the reference heading
            relative to the start: it follows the commanded heading, moving towards it by at
            most turn_rate x the tick's duration per tick (`reference_headings`).
    s_j     the side of j's leg: +1 left, -1 right, 0 midline. With it a left and a right
            leg see mirror-image inputs, so mirrored legs share gains (sharing.py).
    k1..k4  the joint's gains (config.GAIN_KINDS: tilt, tilt_rate, heading, stride).
Zero gains are the open-loop gait. The law is elementwise in the batch: an episode's
targets depend on its own state alone.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property, lru_cache

import mujoco
import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import GAIN_KINDS, FeedbackConfig
from evogen_dist.rollout import Episode, EpisodeSpec, Simulator

TILT, TILT_RATE, HEADING, STRIDE = (GAIN_KINDS.index(k) for k in GAIN_KINDS)


def attachment_points(model: mujoco.MjModel, qpos: NDArray, *, root_body: int,
                      joint_ids: NDArray, leg_first_joint: NDArray) -> NDArray:
    """(J, 3) m, the anchor of each joint's leg's first joint (joint_ids[leg_first_joint[j]])
    in the root body's frame, at the pose qpos (nq,)."""
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    anchors = data.xanchor[joint_ids[leg_first_joint]] - data.xpos[root_body]
    return anchors @ data.xmat[root_body].reshape(3, 3)  # rows R^T (anchor - root)


def control_tick(rate: float, timestep: float) -> int:
    """K, physics steps per control tick at `rate` Hz with physics steps of `timestep` s."""
    return max(1, round(1.0 / (rate * timestep)))


def heading_at(schedule: tuple[tuple[float, float], ...], t: float) -> float:
    """rad, the commanded heading at time t (s) of a schedule ((t_i, psi_i), ...) sorted by
    t_i: the last psi_i with t_i <= t, 0 before the first."""
    heading = 0.0
    for start, value in schedule:
        if start <= t:
            heading = value
    return heading


@lru_cache(maxsize=64)  # the same few schedules for every batch of a run
def reference_headings(schedule: tuple[tuple[float, float], ...], n_ticks: int,
                       tick_s: float, turn_rate: float) -> NDArray:
    """(n_ticks,) rad, read-only, the reference heading psi* at the start of each tick (of
    tick_s s): from 0, towards the schedule's command at that time by at most turn_rate
    (rad/s) x tick_s per tick."""
    out = np.empty(n_ticks)
    step, ref = turn_rate * tick_s, 0.0
    for k in range(n_ticks):
        target = heading_at(schedule, k * tick_s)
        ref += min(max(target - ref, -step), step)
        out[k] = ref
    out.flags.writeable = False
    return out


@dataclass(frozen=True)
class Reflex:
    """The law's constants for one creature; see the module docstring.

    attach: (J, 3) m, p_j in the root frame.  side: (J,) s_j.  center: (J,) rad.
    joint_range: (J, 2) rad.  standing_height: h0, m.  heading_clip: rad.
    turn_rate: rad/s, how fast the reference heading follows a command.
    tick: K, physics steps per control tick.  root_qposadr, root_qveladr: the free root's
    addresses (state columns are 1 + these; column 0 is time).  nq: the model's.
    """

    attach: NDArray
    side: NDArray
    center: NDArray
    joint_range: NDArray
    standing_height: float
    heading_clip: float
    turn_rate: float
    tick: int
    root_qposadr: int
    root_qveladr: int
    nq: int

    @staticmethod
    def of(creature, model: mujoco.MjModel, feedback: FeedbackConfig) -> "Reflex":
        """The law for a creature on its compiled model: anything with the Creature fields
        joint_names, legs, center, joint_range, init_qpos, root_qposadr, standing_height
        (evogen_dist.creatures.Creature, or analysis' Body)."""
        n = len(creature.joint_names)
        first = np.arange(n)
        side = np.zeros(n)
        for leg in creature.legs:
            first[list(leg.joints)] = leg.joints[0]
            side[list(leg.joints)] = leg.side
        joint_ids = np.array([model.joint(name).id for name in creature.joint_names])
        root_joint = np.flatnonzero(model.jnt_qposadr == creature.root_qposadr)[0]
        root_body = int(model.jnt_bodyid[root_joint])
        attach = attachment_points(model, creature.init_qpos, root_body=root_body,
                                   joint_ids=joint_ids, leg_first_joint=first)
        tick = control_tick(feedback.rate, model.opt.timestep)
        return Reflex(attach=attach, side=side, center=creature.center,
                      joint_range=creature.joint_range,
                      standing_height=creature.standing_height,
                      heading_clip=math.radians(feedback.heading_clip_deg),
                      turn_rate=math.radians(feedback.turn_rate_deg), tick=tick,
                      root_qposadr=creature.root_qposadr,
                      root_qveladr=int(model.jnt_dofadr[root_joint]), nq=model.nq)

    def record(self, gains: NDArray) -> dict[str, NDArray]:
        """The law's arrays for the run file's gait record (docs/feedback.md): one joint's
        gains (J, G) and the constants that, with the logged creature, define the law."""
        return {"gains": np.asarray(gains, dtype=np.float64), "attach": self.attach,
                "side": self.side, "tick_steps": np.array(float(self.tick)),
                "heading_clip": np.array(self.heading_clip),
                "turn_rate": np.array(self.turn_rate),
                "standing_height": np.array(self.standing_height)}

    def reference(self, starts: NDArray) -> tuple[NDArray, NDArray]:
        """What the law keeps of episodes' start states (B, nstate): the world-z rows of R0,
        component-major (3, B), and the start yaws psi0 (B,)."""
        read, _ = self._read(starts)
        return read[:3].copy(), np.arctan2(read[5], read[6])

    def inputs(self, states: NDArray, reference: tuple[NDArray, NDArray], commanded: NDArray
               ) -> tuple[NDArray, NDArray, NDArray]:
        """(h, h', s E): (B, J) each, of states (B, nstate) of episodes with `reference`
        (their starts', see `reference`), commanded to headings (B,) rad."""
        h, rate, steer, _ = self._inputs(states, *reference, commanded)
        return h.T, rate.T, steer.T

    def targets(self, signal: NDArray, gains: NDArray, states: NDArray,
                reference: tuple[NDArray, NDArray], commanded: NDArray) -> NDArray:
        """(B, K, J) servo targets (rad) of one tick: the open-loop signal values signal
        (B, K, J) of its steps, gains (B, J, G), states at the tick's start (B, nstate) of
        episodes with `reference` (see `reference`), commanded headings (B,) rad."""
        return self._targets(signal.transpose(1, 2, 0), gains_by_kind(gains),
                             self._inputs(states, *reference, commanded))

    # The law per tick, for a batch of episodes. Its arrays are tiny (a few per episode), so
    # numpy's cost per call dominates: the quantities are stacked component-major, episodes
    # along the last axis (one contiguous row per component, and per joint), and computed a
    # few rows per call.
    # Every element is the same IEEE operations in the same order as the formulas in the
    # docstrings (no FMA, no BLAS, no reordered sums): the same bits for any batch.

    @cached_property
    def _factors(self) -> NDArray:
        """(33,) state columns read per tick (see _read): the quaternion's factors of the
        products A_i = a_i a'_i and B_i = b_i b'_i (a, b, a', b': 7 rows each), then the
        angular velocity w0 w1 w2 w0 w1."""
        w, x, y, z = 1 + self.root_qposadr + 3 + np.arange(4)  # state columns of the quat
        v = 1 + self.nq + self.root_qveladr + 3  # ... of the angular velocity (own frame)
        a, a2 = [x, y, x, x, y, w, y], [z, z, x, z, z, z, y]
        b, b2 = [w, w, y, w, w, x, z], [y, x, y, y, x, y, z]
        return np.array(a + b + a2 + b2 + [v, v + 1, v + 2, v, v + 1])

    @cached_property
    def _points(self) -> NDArray:
        """(6, J, 1) m, the coordinates p_j0 p_j1 p_j2 twice."""
        return np.tile(self.attach.T, (2, 1))[:, :, None]

    @cached_property
    def _columns(self) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """(J, 1) each: s_j, c_j and range_j's bounds, to broadcast along the episodes."""
        return (self.side[:, None], self.center[:, None], self.joint_range[:, :1].copy(),
                self.joint_range[:, 1:].copy())

    def _read(self, states: NDArray) -> tuple[NDArray, NDArray]:
        """What the law reads of states (B, nstate): (7, B) the root's world-z row
        r = 2(xz - wy), 2(yz + wx), 1 - 2(x^2 + y^2) (its quaternion w x y z), r0 r1 again,
        then 2(wz + xy) and 1 - 2(y^2 + z^2), whose atan2 is the yaw (rollout.yaw's
        formula); and (5, B) the angular velocity w0 w1 w2 w0 w1."""
        f = states.T[self._factors]
        prod = f[:14] * f[14:28]
        out = prod[:7] + prod[7:]
        np.subtract(prod[0:4:3], prod[7:11:3], out=out[0:4:3])  # xz - wy, twice
        out *= 2.0
        np.subtract(1.0, out[2::4], out=out[2::4])
        return out, f[28:]

    def _inputs(self, states: NDArray, row_start: NDArray, yaw_start: NDArray,
                commanded: NDArray) -> NDArray:
        """(4, J, B): h, h', s E and s E again (module docstring) of states (B, nstate),
        from the start rows row_start (3, B) and yaws yaw_start (B,) (`reference`),
        commanded to headings (B,) rad."""
        read, w = self._read(states)
        rows = np.empty((6, len(states)))  # R p = row . p; R (w x p) = (row x w) . p
        np.subtract(read[:3], row_start, out=rows[:3])
        np.subtract(read[1:4] * w[2:5], read[2:5] * w[1:4], out=rows[3:])  # row x w
        terms = rows[:, None, :] * self._points  # (6, J, B)
        out = np.empty((4, len(self.side), len(states)))
        np.add(terms[0::3], terms[1::3], out=out[:2])
        out[:2] += terms[2::3]
        out[:2] /= self.standing_height
        error = commanded - (np.arctan2(read[5], read[6]) - yaw_start)
        error -= 2.0 * np.pi * np.rint(error / (2.0 * np.pi))  # wrap into [-pi, pi]
        np.maximum(error, -self.heading_clip, out=error)
        np.minimum(error, self.heading_clip, out=error)
        np.multiply(self._columns[0], error, out=out[2:])
        return out

    def _targets(self, signal: NDArray, gains: NDArray, inputs: NDArray) -> NDArray:
        """(B, K, J) servo targets (rad), contiguous, of signal values (K, J, B), gains
        (4, J, B) (`gains_by_kind`) and the law's inputs (4, J, B) (`_inputs`)."""
        _, center, lower, upper = self._columns
        terms = gains * inputs  # k1 h, k2 h', k3 s E, k4 s E
        offset = terms[0] + terms[1]
        offset += terms[2]
        offset += center
        scale = terms[3] + 1.0
        q = signal * scale
        q += offset
        np.maximum(q, lower, out=q)
        np.minimum(q, upper, out=q)
        return np.ascontiguousarray(q.transpose(2, 0, 1))


def gains_by_kind(gains: NDArray) -> NDArray:
    """(4, J, B) kind-major, k1 k2 k3 k4 (tilt, tilt_rate, heading, stride), episodes last,
    of gains (B, J, G) in GAIN_KINDS order."""
    return np.ascontiguousarray(np.transpose(gains)[[TILT, TILT_RATE, HEADING, STRIDE]])


@dataclass(frozen=True)
class EpisodeLaw:
    """What the reflex law keeps of one episode (EpisodeSpec.law for a StreamLaw)."""

    signal: NDArray  # (T, J) rad, its candidate's open-loop signal values, T >= its ticks x K
    gains: NDArray  # (J, G) its candidate's gains, GAIN_KINDS order
    start: NDArray  # (nstate,) its start state
    references: NDArray  # (n_ticks,) rad, the reference heading of each tick


class StreamLaw:
    """The reflex law for an EpisodeStream (rollout.StreamLaw): each slot's constants, kept
    for episodes of at most n_ticks control ticks."""

    def __init__(self, reflex: Reflex, capacity: int, n_ticks: int) -> None:
        joints = len(reflex.side)
        self.reflex, self.n_ticks = reflex, n_ticks
        # signal and reference headings slot-major, then tick: row slot n_ticks + tick
        self._signal = np.empty((capacity * n_ticks, reflex.tick, joints))
        self._references = np.empty(capacity * n_ticks)
        self._gains = np.empty((4, joints, capacity))  # kind-major (gains_by_kind)
        self._row_start, self._yaw_start = np.empty((3, capacity)), np.empty(capacity)
        self._at = np.empty(0, dtype=int)

    def load(self, slot: int, law: EpisodeLaw) -> None:
        rows = slice(slot * self.n_ticks, (slot + 1) * self.n_ticks)
        steps = self.n_ticks * self.reflex.tick
        self._signal[rows] = law.signal[:steps].reshape(self._signal[rows].shape)
        self._references[rows] = law.references[:self.n_ticks]
        self._gains[:, :, slot] = gains_by_kind(law.gains[None])[:, :, 0]
        row_start, yaw_start = self.reflex.reference(law.start[None])
        self._row_start[:, slot], self._yaw_start[slot] = row_start[:, 0], yaw_start[0]

    def select(self, slots: NDArray, ticks: NDArray) -> None:
        self._at = slots * self.n_ticks + ticks  # (b,) rows of _signal and _references
        self._selected = (self._gains[:, :, slots], self._row_start[:, slots],
                          self._yaw_start[slots])

    def targets(self, current: NDArray) -> NDArray:
        """(b, K, J) servo targets of the selected episodes' next tick, from their states
        current (b, nstate)."""
        gains, row_start, yaw_start = self._selected
        at, r = self._at, self.reflex
        inputs = r._inputs(current, row_start, yaw_start, self._references[at])
        signal = self._signal.take(at, axis=0).transpose(1, 2, 0)
        at += 1
        return r._targets(signal, gains, inputs)


def run_closed_loop(sim: Simulator, reflex: Reflex, signal: NDArray, gains: NDArray,
                    starts: NDArray, n_steps: NDArray, headings: NDArray, *,
                    schedules: Sequence[tuple[tuple[float, float], ...]] | None = None,
                    kicks: dict[int, NDArray] | None = None, periods: NDArray | None = None,
                    states: NDArray | None = None,
                    progress: Callable[[int], object] | None = None) -> list[list[Episode]]:
    """n candidates x E starts, stepped together under the reflex law (one EpisodeStream).

    signal: (n, T, J) open-loop signal values f_j(k dt) (rad), T >= max n_steps rounded up to
    whole ticks; gains: (n, J, G). starts: (E, nstate), n_steps: (E,), headings: (E,) rad,
    the constant command of each start's episode (and the frame it is judged in), unless
    schedules gives each start's commanded heading over time ((t_i s, psi_i rad), ...); the
    law follows either through `reference_headings`.
    kicks: {step: (E, nv) qvel change of each start's episode}, steps multiples of the tick
    (pushes); periods: (n,) s, the gaits' periods (Simulator.run's); states: (n E, >= max
    n_steps, nstate) buffer for the states after every step, rows candidate-major;
    progress(k) is called after each tick with the steps it advanced the longest episode.
    Returns [candidate][start].
    """
    n, n_starts = len(signal), len(starts)
    tick, dt = reflex.tick, sim.model.opt.timestep
    longest = int(np.max(n_steps))
    n_ticks = padded_steps(longest, tick) // tick
    commands = schedules or [((0.0, float(h)),) for h in headings]
    references = [reference_headings(c, n_ticks, tick * dt, reflex.turn_rate) for c in commands]
    stream = sim.stream(StreamLaw(reflex, n * n_starts, n_ticks), tick, n * n_starts, longest)
    for i in range(n):
        for e in range(n_starts):  # all start at the first step: episode (i, e) in slot i E + e
            stream.add(EpisodeSpec(
                key=(i, e), start=starts[e], n_steps=int(n_steps[e]),
                law=EpisodeLaw(signal[i], gains[i], starts[e], references[e]),
                period=None if periods is None else float(periods[i]),
                heading_cmd=float(headings[e]), kicks=episode_kicks(kicks, e)))
    episodes: dict[tuple[int, int], Episode] = {}
    advanced = 0
    while stream.stepping or stream.queued:
        episodes.update((key, episode) for key, episode, _ in stream.step())
        if progress is not None:
            progress(min(tick, longest - advanced))
        advanced += tick
    if states is not None:
        width = min(states.shape[1], stream.states.shape[1])
        states[:, :width] = stream.states[:, :width]
    return [[episodes[i, e] for e in range(n_starts)] for i in range(n)]


def episode_kicks(kicks: dict[int, NDArray] | None, e: int) -> dict[int, NDArray] | None:
    """{step: (nv,)} the pushes of episode e of kicks {step: (E, nv), or (nv,) for every
    episode}, None if it has none."""
    own = {step: row for step, kick in (kicks or {}).items()
           if (row := kick if kick.ndim == 1 else kick[e]).any()}
    return own or None


PUSH_SECONDS = 0.1  # s over which a push's velocity change is given


def push_kicks(model: mujoco.MjModel, *, at: float, speed: float, tick: int,
               root_qveladr: int, direction: float = 1.0) -> dict[int, NDArray]:
    """A sideways push: `speed` m/s of world-y root velocity (times direction: +1 left, -1
    right) given in equal parts at the control ticks (every `tick` steps) in
    [at, at + PUSH_SECONDS) s. Returns {step: (nv,) qvel change}."""
    dt = model.opt.timestep
    first = math.ceil(at / (tick * dt) - 1e-9)
    last = max(math.ceil((at + PUSH_SECONDS) / (tick * dt) - 1e-9), first + 1)
    kick = np.zeros(model.nv)
    kick[root_qveladr + 1] = direction * speed / (last - first)
    return {k * tick: kick for k in range(first, last)}


def padded_steps(n_steps: int, tick: int) -> int:
    """n_steps rounded up to whole ticks: the signal's length the law reads."""
    return -(-n_steps // tick) * tick
