"""Parameter sharing: the CMA-ES genome (D,) <-> per-joint signal parameters (J, 4).

The genome lives in [0, 1]^D; entry d maps linearly onto its search interval, so one sigma0 is
the same fraction of every parameter's range. Two modes (paper Sec. 2.3):

- per_joint: every actuated joint has its own free parameters.
- mirrored: the joints of one reference leg are learned; every other leg with the same number
  of joints copies them with a per-leg phase offset (learned, or fixed in config). Where a
  joint's axis is the mirror image of the reference joint's (left vs right abduction, say) the
  copied signal changes sign. Joints outside those legs (a tail, a limb with another number of
  joints) keep their own parameters.

per_joint with `sharing.prior=mirrored` searches the same space in other coordinates: the
mirrored genome, plus for every joint of a copied leg its own deviation from the mirrored
signal (a, omega, lambda clipped to their bounds). The driver holds the deviations at zero
for the first `prior_fraction` of the generations, then frees them with `prior_scale` times
the step reached: the search starts among symmetric gaits, which go straight, and leaves them
where that pays. A creature with no legs to mirror gets the plain per_joint genome.

A sign change is folded into the parameters, since all regulators are odd:
-a N(b)[e^{b cos p} + C(b)] equals the same signal with lambda -> -lambda and p -> p + pi.
Free kinds in {a, omega, theta, lambda} are searched; the others come from `sharing.fixed`;
with `shared_omega` one frequency drives every joint, so the gait has one period.

With `feedback.law=reflex` the genome ends with the feedback gains (config.GAIN_KINDS) of
every joint that owns signal entries; a copied joint uses its reference joint's gains, negated
where its signal is (a mirrored axis), since the law's inputs are already each leg's own
(feedback.py): mirrored legs share gains the way they share signals.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np
from numpy.typing import NDArray

from evogen_dist.config import GAIN_KINDS, PARAM_KINDS, ConfigError, FeedbackConfig, SharingConfig

KIND_INDEX = {kind: i for i, kind in enumerate(PARAM_KINDS)}
_FIXED = -1  # marks a parameter taken from sharing.fixed instead of the genome
ZERO_DEVIATION = 0.5  # the genome value of a deviation entry that leaves its joint unchanged


class LegLike(Protocol):
    name: str
    joints: tuple[int, ...]
    side: int


class BodyLike(Protocol):
    """What sharing needs of a creature (evogen_dist.creatures.Creature has it)."""

    joint_names: tuple[str, ...]
    legs: tuple[LegLike, ...]
    joint_axes: NDArray
    # (J, 3) m/rad, each joint's foot velocity per unit joint rate (geometry.foot_motion);
    # None or absent: flips by the axes alone
    foot_motion: NDArray | None
    # kind -> (J, 2) each joint's own search interval, used instead of sharing.bounds[kind];
    # None or absent: sharing.bounds
    search_bounds: dict[str, NDArray] | None


@dataclass(frozen=True)
class GenomeMap:
    """Maps genomes to joint parameters. D genome entries, J joints.

    names: (D,) entry names such as `leg_fl_knee.lambda` or `phase.leg_hr`.
    lower, upper: (D,) each entry's physical interval (rad, rad/s, or -).
    source: (J, 4) genome entry of each joint parameter, or -1 for a fixed one.
    fixed: (J, 4) values of the fixed parameters (a, omega, theta, lambda): sharing.fixed's,
        and a = 0 for a held joint (Creature.held_joints).
    phase_source: (J,) genome entry of the joint's leg phase offset, or -1.
    phase_fixed: (J,) fixed phase offset of the joint's leg, rad (0 where none).
    flip: (J,) True where the copied signal changes sign (mirrored axis).
    deviation: (J, 4) genome entry of the joint's own deviation from the copied parameter,
        or -1 (sharing.prior=mirrored only).
    clip_lower, clip_upper: (J, 4) bounds of a, omega, theta, lambda once a deviation is added.
    prior_scale: a deviation's initial step as a multiple of sigma0 (sharing.prior_scale).
    gain_source: (J, G) genome entry of each joint's feedback gain (GAIN_KINDS order), or
        -1 for none (feedback.law=open_loop: G = 0 columns are all -1).
    gain_sign: (J,) -1 where the joint copies its gains from a mirrored axis, else 1.
    gain_scale: a gain's initial step as a multiple of sigma0 (feedback.gain_step).
    reference_leg: the leg whose joints are learned and copied (mirrored, or per_joint's
        mirrored prior), or None.
    copied_legs: the legs that copy it; every other leg keeps its own parameters.
    """

    names: tuple[str, ...]
    lower: NDArray
    upper: NDArray
    source: NDArray
    fixed: NDArray
    phase_source: NDArray
    phase_fixed: NDArray
    flip: NDArray
    deviation: NDArray
    clip_lower: NDArray
    clip_upper: NDArray
    prior_scale: float
    gain_source: NDArray
    gain_sign: NDArray
    gain_scale: float = 1.0
    reference_leg: str | None = None
    copied_legs: tuple[str, ...] = ()
    phase_start: tuple[tuple[int, float], ...] = ()  # (entry, genome value): sharing.phase_prior

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def deviation_entries(self) -> NDArray:
        """Sorted genome entries that are deviations (sharing.prior=mirrored), maybe none."""
        return np.sort(self.deviation[self.deviation != _FIXED])

    @property
    def gain_entries(self) -> NDArray:
        """Sorted genome entries that are feedback gains, maybe none."""
        return np.unique(self.gain_source[self.gain_source != _FIXED])

    @property
    def sigma_scale(self) -> NDArray:
        """(D,) each entry's initial step as a multiple of sigma0: prior_scale for the
        deviations (when a search starts with them free), gain_scale for the feedback gains
        (the search starts near the open-loop gait), 1 for the rest."""
        scale = np.ones(self.size)
        scale[self.deviation_entries] = self.prior_scale
        scale[self.gain_entries] = self.gain_scale
        return scale

    def start_mean(self, x0: float) -> NDArray:
        """(D,) initial CMA-ES mean: x0 for every entry, zero deviation (0.5) for deviations,
        sharing.phase_prior's offsets for those phase entries."""
        mean = np.full(self.size, x0)
        mean[self.deviation_entries] = ZERO_DEVIATION
        for entry, value in self.phase_start:
            mean[entry] = value
        return mean

    def to_physical(self, genomes: NDArray) -> NDArray:
        """(..., D) genomes in [0, 1] (clipped) -> (..., D) values in their intervals."""
        x = np.clip(np.asarray(genomes, dtype=np.float64), 0.0, 1.0)
        return self.lower + x * (self.upper - self.lower)

    def to_params(self, genomes: NDArray) -> NDArray:
        """(..., D) genomes -> (..., J, 4) joint parameters a, omega, theta, lambda."""
        genomes = np.asarray(genomes, dtype=np.float64)
        if genomes.shape[-1:] != (self.size,):
            raise ValueError(f"genomes: expected trailing dimension {self.size}, "
                             f"got shape {genomes.shape}")
        values = self.to_physical(genomes)
        padded = np.concatenate([values, np.zeros(values.shape[:-1] + (1,))], axis=-1)
        from_genome = self.source != _FIXED
        params = np.where(from_genome, padded[..., self.source], self.fixed)
        offset = np.where(self.phase_source != _FIXED, padded[..., self.phase_source],
                          self.phase_fixed)
        theta = params[..., KIND_INDEX["theta"]] + offset + np.where(self.flip, np.pi, 0.0)
        lam = np.where(self.flip, -1.0, 1.0) * params[..., KIND_INDEX["lambda"]]
        params[..., KIND_INDEX["theta"]] = theta
        params[..., KIND_INDEX["lambda"]] = lam
        deviates = self.deviation != _FIXED
        if deviates.any():
            deviated = params + padded[..., self.deviation]
            params = np.where(deviates, np.clip(deviated, self.clip_lower, self.clip_upper),
                              params)
        return params

    @property
    def has_feedback(self) -> bool:
        return bool((self.gain_source != _FIXED).any())

    def to_gains(self, genomes: NDArray) -> NDArray:
        """(..., D) genomes -> (..., J, G) feedback gains, GAIN_KINDS order (0 where none)."""
        values = self.to_physical(genomes)
        padded = np.concatenate([values, np.zeros(values.shape[:-1] + (1,))], axis=-1)
        return padded[..., self.gain_source] * self.gain_sign[:, None]


# |cos| of the angle between a copied joint's axis and its (mirrored) reference's below which
# the axes say little about the joints' sense (about 60 degrees or more from (anti)parallel)
AXES_AGREE = 0.5


def mirror_flips(axes: NDArray, legs: Sequence[LegLike], reference: LegLike,
                 motion: NDArray | None = None) -> dict[int, bool]:
    """Whether each joint of each leg turns the opposite way to its reference-leg joint.

    Axes (J, 3) are world-frame joint axes. Reflecting through the sagittal (x-z) plane maps
    an axial vector (x, y, z) to (-x, y, -z); legs on the same side compare axes directly.
    motion (J, 3), m per rad: each joint's foot velocity per unit joint rate at the standing
    pose (geometry.foot_motion). Given, it decides where the two axes are nearly
    perpendicular (|cos| < AXES_AGREE; diagonal legs, whose front and hind axes are): the
    joint turns the opposite way where it moves its foot against the reference's in x and z
    (the components the sagittal mirror keeps), their dot product < 0.
    """
    flips: dict[int, bool] = {}
    for leg in legs:
        opposite = leg.side * reference.side < 0
        for j_ref, j in zip(reference.joints, leg.joints):
            ref_axis = axes[j_ref] * (np.array([-1.0, 1.0, -1.0]) if opposite else 1.0)
            agreement = float(np.dot(ref_axis, axes[j]))
            if motion is not None and abs(agreement) < AXES_AGREE:
                agreement = float(motion[j_ref, 0] * motion[j, 0]
                                  + motion[j_ref, 2] * motion[j, 2])
            flips[j] = agreement < 0.0
    return flips


def given_bounds(sharing: SharingConfig) -> dict[str, list[float]]:
    """The intervals of sharing.bounds set away from their defaults (by the user): they
    replace an imported model's intervals from its shape (creatures.search)."""
    default = SharingConfig().bounds
    return {kind: list(b) for kind, b in sharing.bounds.items() if list(b) != default.get(kind)}


def build_genome_map(body: BodyLike, sharing: SharingConfig,
                     feedback: FeedbackConfig | None = None) -> GenomeMap:
    """The genome layout for a creature, a sharing config and (optionally) a feedback config
    (checked by config_check.check)."""
    n_joints = len(body.joint_names)
    names: list[str] = []
    lower: list[float] = []
    upper: list[float] = []

    own_bounds = {kind: rows for kind, rows in (getattr(body, "search_bounds", None) or {}).items()
                  if kind not in given_bounds(sharing)}

    def interval(kind: str, joints: Sequence[int]) -> tuple[float, float]:
        """sharing.bounds[kind], or the widest of the creature's own intervals of `joints`
        (imported models, unless sharing.bounds[kind] is given)."""
        if kind not in own_bounds:
            return sharing.bounds[kind][0], sharing.bounds[kind][1]
        rows = own_bounds[kind][list(joints)]
        return float(rows[:, 0].min()), float(rows[:, 1].max())

    def add(name: str, kind: str, *, joints: Sequence[int] = (), deviation: bool = False
            ) -> int:
        lo, hi = (feedback.bounds[kind] if kind in GAIN_KINDS
                  else interval(kind, joints or range(n_joints)))
        if deviation:  # +-(hi - lo): any value in the bounds is reachable from any base
            lo, hi = lo - hi, hi - lo
        names.append(name)
        lower.append(lo)
        upper.append(hi)
        return len(names) - 1

    free = [k for k in PARAM_KINDS if k in sharing.free]
    shared_omega = sharing.shared_omega and "omega" in free
    omega_entry = add("omega", "omega") if shared_omega else _FIXED

    # owner[j]: the joint whose genome entries joint j reads (itself unless mirrored).
    owner = list(range(n_joints))
    phase_source = np.full(n_joints, _FIXED)
    phase_fixed = np.zeros(n_joints)
    flip = np.zeros(n_joints, dtype=bool)
    mirrored = sharing.mode == "mirrored"
    prior = sharing.mode == "per_joint" and sharing.prior == "mirrored" and bool(body.legs)
    copies: list[LegLike] = []
    if mirrored or prior:
        reference = _reference_leg(body, sharing)
        # A limb with another number of joints (a tail, say) keeps its own parameters.
        copies = [leg for leg in body.legs
                  if leg is not reference and len(leg.joints) == len(reference.joints)]
        if mirrored and not copies:
            raise ConfigError(
                f"sharing.mode=mirrored: no leg has as many joints as the reference leg "
                f"{reference.name} ({len(reference.joints)}); use sharing=per_joint or list "
                "equal legs in creature.legs")
    if copies:
        for leg in copies:
            for j_ref, j in zip(reference.joints, leg.joints):
                owner[j] = j_ref
        motion = getattr(body, "foot_motion", None) if sharing.flips == "motion" else None
        for j, flipped in mirror_flips(body.joint_axes, copies, reference, motion).items():
            flip[j] = flipped
        _assign_phases(sharing, reference, copies, phase_source, phase_fixed, add)

    held = set(getattr(body, "held_joints", ()))  # imported limbs: no signal, no gains
    moving = [j for j in range(n_joints) if j not in held]
    source = np.full((n_joints, 4), _FIXED)
    entry_of: dict[tuple[int, str], int] = {}
    for j in moving:
        for kind in free:
            if kind == "omega" and shared_omega:
                source[j, KIND_INDEX[kind]] = omega_entry
                continue
            key = (owner[j], kind)
            if key not in entry_of:
                entry_of[key] = add(f"{body.joint_names[owner[j]]}.{kind}", kind,
                                    joints=[owner[j]])
            source[j, KIND_INDEX[kind]] = entry_of[key]
    for j in held:  # the gait's frequency, so that its period is the others' (a is 0)
        source[j, KIND_INDEX["omega"]] = source[moving[0], KIND_INDEX["omega"]] if moving \
            else _FIXED
    deviation = np.full((n_joints, 4), _FIXED)
    if prior:
        for j in (j for leg in copies for j in leg.joints):
            for kind in free:
                if not (kind == "omega" and shared_omega):
                    deviation[j, KIND_INDEX[kind]] = add(
                        f"{body.joint_names[j]}.{kind}.deviation", kind, joints=[j],
                        deviation=True)
    gain_source = np.full((n_joints, len(GAIN_KINDS)), _FIXED)
    if feedback is not None and feedback.law == "reflex":
        gain_of: dict[int, list[int]] = {}
        for j in moving:
            if owner[j] not in gain_of:
                gain_of[owner[j]] = [add(f"{body.joint_names[owner[j]]}.k_{kind}", kind)
                                     if kind in feedback.gains else _FIXED
                                     for kind in GAIN_KINDS]
            gain_source[j] = gain_of[owner[j]]
    fixed = np.tile([sharing.fixed.get(k, 0.0) for k in PARAM_KINDS], (n_joints, 1))
    fixed[list(held), KIND_INDEX["a"]] = 0.0
    clip_lower, clip_upper = (np.array([[interval(k, [j])[side] for k in PARAM_KINDS]
                                        for j in range(n_joints)]) for side in (0, 1))
    clip_lower[:, KIND_INDEX["theta"]], clip_upper[:, KIND_INDEX["theta"]] = -np.inf, np.inf
    return GenomeMap(
        names=tuple(names), lower=np.array(lower), upper=np.array(upper), source=source,
        fixed=fixed, phase_source=phase_source, phase_fixed=phase_fixed, flip=flip,
        deviation=deviation, clip_lower=clip_lower, clip_upper=clip_upper,
        prior_scale=sharing.prior_scale, gain_source=gain_source,
        gain_sign=np.where(flip, -1.0, 1.0),
        gain_scale=feedback.gain_step if feedback is not None else 1.0,
        reference_leg=reference.name if copies else None,
        copied_legs=tuple(leg.name for leg in copies),
        phase_start=_phase_start(sharing, names))


def _phase_start(sharing: SharingConfig, names: list[str]) -> tuple[tuple[int, float], ...]:
    """(entry, genome value) of each learned phase offset sharing.phase_prior starts at."""
    lo, hi = sharing.bounds["phase"]
    start = []
    for leg, offset in sharing.phase_prior.items():
        if f"phase.{leg}" not in names:
            raise ConfigError(f"sharing.phase_prior.{leg}: no learned phase offset of that leg "
                              "in this genome")
        wrapped = (offset - lo) % (2 * np.pi) + lo  # the same offset inside [lo, lo + 2 pi)
        start.append((names.index(f"phase.{leg}"), float(np.clip((wrapped - lo) / (hi - lo),
                                                                  0.0, 1.0))))
    return tuple(start)


def _reference_leg(body: BodyLike, sharing: SharingConfig) -> LegLike:
    if not body.legs:
        raise ConfigError("sharing.mode=mirrored: the creature has no legs to mirror; "
                          "list them in creature.legs or use sharing=per_joint")
    if sharing.reference_leg is None:
        return body.legs[0]
    by_name = {leg.name: leg for leg in body.legs}
    if sharing.reference_leg not in by_name:
        raise ConfigError(f"sharing.reference_leg: expected one of {', '.join(by_name)}, "
                          f"got {sharing.reference_leg!r}")
    return by_name[sharing.reference_leg]


def _assign_phases(sharing: SharingConfig, reference: LegLike, copies: Sequence[LegLike],
                   phase_source: NDArray, phase_fixed: NDArray, add) -> None:
    """Per-leg phase offsets of the copied legs: learned genome entries or fixed values."""
    if sharing.phase == "fixed":
        known = {leg.name for leg in copies} | {reference.name}
        unknown = sorted(set(sharing.phase_offsets) - known)
        if unknown:
            raise ConfigError(f"sharing.phase_offsets: unknown leg {unknown[0]!r}, expected "
                              f"one of {', '.join(sorted(known))}")
        for leg in copies:
            if leg.name not in sharing.phase_offsets:
                raise ConfigError(f"sharing.phase_offsets.{leg.name}: required with "
                                  "sharing.phase=fixed")
            phase_fixed[list(leg.joints)] = sharing.phase_offsets[leg.name]
        return
    for leg in copies:
        phase_source[list(leg.joints)] = add(f"phase.{leg.name}", "phase")
