"""How the emulated arm's joints move: a held pose, a smooth seeded trajectory, or a pose list;
and where they stop.

Every motion is a pure function of host monotonic time, vectorised over instants, so a batch
of sample instants costs a few numpy calls and a test can ask where the arm was at any
instant (the trigger-latching tests compare against exactly this).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from aacmm_daemon.kinematics import ParameterSet
from aacmm_daemon.kinematics.workspace import Workspace, workspace_of

JOINTS = 6

TRAJECTORY_AMPLITUDE_DEG = np.array([170.0, 60.0, 170.0, 100.0, 170.0, 180.0])
"""Peak excursion per joint: full turns for the swivels, a hand's reach for shoulder and elbow."""

TRAJECTORY_CENTRE_DEG = np.array([0.0, -20.0, 0.0, 40.0, 0.0, 0.0])
"""Shoulder slightly raised and elbow bent: the middle of a typical measuring volume."""

_HARMONICS = 3
_BASE_FREQUENCY_HZ = (0.015, 0.08)
"""Sweep frequencies of a hand-guided arm: peak probe speeds of a few hundred mm/s."""


class MotionError(ValueError):
    """A pose or pose list that cannot drive the arm."""


class Motion(Protocol):
    def at(self, t: float) -> np.ndarray:
        """(6,) joint angles in degrees at host instant ``t``."""

    def at_many(self, t: np.ndarray) -> np.ndarray:
        """(N, 6) joint angles in degrees at host instants ``t`` (N,)."""


def as_pose(q_deg: Sequence[float] | np.ndarray, where: str = "pose") -> np.ndarray:
    """A validated (6,) float pose in degrees."""
    try:
        q = np.asarray(q_deg, dtype=float)
    except (TypeError, ValueError):
        raise MotionError(f"{where}: expected {JOINTS} joint angles in degrees") from None
    if q.shape != (JOINTS,):
        raise MotionError(
            f"{where}: expected {JOINTS} joint angles in degrees, got shape {q.shape}"
        )
    if not np.isfinite(q).all():
        raise MotionError(f"{where}: joint angles must be finite, got {q.tolist()}")
    return q


class JointStops:
    """Where the arm's joints stop turning: the `joint_ranges_deg` of its true geometry (a
    real arm's hinge joints stop well short of a turn). Nobody can put the arm beyond them, so
    a commanded pose beyond them is refused; the trajectory is fitted inside them."""

    def __init__(self, workspace: Workspace) -> None:
        self.workspace = workspace

    @classmethod
    def of(cls, truth: ParameterSet) -> JointStops | None:
        """The stops `truth` states, or None: an arm whose every joint turns freely."""
        if truth.extras.get("joint_ranges_deg") is None:
            return None
        return cls(workspace_of(truth))

    def check(self, q_deg: np.ndarray, where: str = "pose") -> None:
        """Refuse a pose with a joint beyond its stops (a whole turn away from within them
        is the same angle to the encoder, so it is within)."""
        beyond = []
        for j in np.flatnonzero(self.workspace.outside(q_deg)):
            low, high = self.workspace.ranges_deg[j]
            beyond.append(f"joint {j + 1} at {q_deg[j]:g}° (it turns from {low:g}° to {high:g}°)")
        if beyond:
            raise MotionError(
                f"{where}: beyond the arm's stops: {'; '.join(beyond)}. A parameter set stating "
                "these joint_ranges_deg keeps the calibration guidance within them"
            )

    def within(self, poses: np.ndarray) -> np.ndarray:
        """A pose list (N, 6) checked pose by pose ("pose 2: ..."), each angle given as in its
        joint's range, so that gliding from one pose to the next stays within the stops."""
        for i, q in enumerate(poses):
            self.check(q, f"pose {i + 1}")
        return self.workspace.in_range(poses)

    def rest(self, q_deg: np.ndarray) -> np.ndarray:
        """The pose moved into the stops: by whole turns where that suffices, else against the
        nearer stop, as an arm left beyond its range would rest."""
        q = self.workspace.in_range(q_deg)
        return np.clip(q, self.workspace.low, self.workspace.high)

    def envelope(self, centre: np.ndarray, amplitude: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The centre and excursion of a sweep about `centre` by up to `amplitude` (degrees),
        narrowed to stay within the stops (the whole range when the sweep misses it)."""
        low = np.maximum(centre - amplitude, self.workspace.low)
        high = np.minimum(centre + amplitude, self.workspace.high)
        missed = low >= high
        low = np.where(missed, self.workspace.low, low)
        high = np.where(missed, self.workspace.high, high)
        return (low + high) / 2.0, (high - low) / 2.0


def power_up_pose(q_deg: np.ndarray | None, stops: JointStops | None) -> np.ndarray:
    """The pose at power-up: `q_deg` (a validated pose), which must be within the stops
    (MotionError); by default every joint at zero, resting against its nearer stop where zero
    is beyond it."""
    if q_deg is None:
        zero = np.zeros(JOINTS)
        return zero if stops is None else stops.rest(zero)
    if stops is not None:
        stops.check(q_deg, "initial pose")
    return q_deg


class HeldPose:
    """The arm resting where it was put."""

    def __init__(self, q_deg: Sequence[float] | np.ndarray) -> None:
        self.q_deg = as_pose(q_deg)
        self.q_deg.setflags(write=False)

    def at(self, t: float) -> np.ndarray:
        return self.q_deg.copy()

    def at_many(self, t: np.ndarray) -> np.ndarray:
        return np.broadcast_to(self.q_deg, (np.shape(t)[0], JOINTS)).copy()


class SmoothTrajectory:
    """Per joint, a sum of sinusoids with seeded frequencies, amplitudes and phases.

    Smooth in every derivative (as a hand-guided arm is), bounded by the workspace envelope
    (narrowed to the arm's `stops`, if any), and never periodic over a test's length because
    the frequencies are incommensurate.
    """

    def __init__(
        self, seed: int, start: float, speed: float = 1.0, stops: JointStops | None = None
    ) -> None:
        if not math.isfinite(speed) or speed <= 0:
            raise MotionError(f"trajectory speed must be a positive factor, got {speed}")
        rng = np.random.default_rng(seed)
        shape = (JOINTS, _HARMONICS)
        weights = rng.dirichlet(np.ones(_HARMONICS), size=JOINTS)
        self._amplitude = weights * TRAJECTORY_AMPLITUDE_DEG[:, None]
        low, high = _BASE_FREQUENCY_HZ
        self._omega = 2 * math.pi * speed * rng.uniform(low, high, size=shape)
        self._omega *= np.arange(1, _HARMONICS + 1)[None, :] ** 0.5
        self._phase = rng.uniform(0.0, 2 * math.pi, size=shape)
        self._start = float(start)
        self._centre, self._scale = TRAJECTORY_CENTRE_DEG, np.ones(JOINTS)
        if stops is not None:
            self._centre, excursion = stops.envelope(self._centre, TRAJECTORY_AMPLITUDE_DEG)
            self._scale = excursion / TRAJECTORY_AMPLITUDE_DEG

    def at(self, t: float) -> np.ndarray:
        return self.at_many(np.array([t]))[0]

    def at_many(self, t: np.ndarray) -> np.ndarray:
        tau = np.asarray(t, dtype=float) - self._start
        angles = self._omega[None] * tau[:, None, None] + self._phase[None]
        sweep = (self._amplitude[None] * np.sin(angles)).sum(axis=2)
        return self._centre + self._scale * sweep


class PoseSequence:
    """Poses visited in order, each held for ``dwell_s``; the last one is held afterwards.

    With ``move_s`` > 0 the arm glides from one pose to the next (cosine ease, in plain
    degrees, so give poses the way the arm should turn) instead of jumping.
    """

    def __init__(
        self,
        poses: Sequence[Sequence[float]] | np.ndarray,
        dwell_s: float,
        start: float,
        move_s: float = 0.0,
    ) -> None:
        if len(poses) == 0:
            raise MotionError("a pose list needs at least one pose")
        self.poses = np.stack([as_pose(q, f"pose {i + 1}") for i, q in enumerate(poses)])
        if not math.isfinite(dwell_s) or dwell_s <= 0:
            raise MotionError(f"dwell time must be positive seconds, got {dwell_s}")
        if not math.isfinite(move_s) or move_s < 0:
            raise MotionError(f"move time must be zero or positive seconds, got {move_s}")
        self.dwell_s = float(dwell_s)
        self.move_s = float(move_s)
        self.start = float(start)

    @property
    def period_s(self) -> float:
        """Time from arriving at one pose to arriving at the next."""
        return self.dwell_s + self.move_s

    @property
    def end(self) -> float:
        """Host instant at which the last pose has been held for its dwell."""
        return self.start + self.period_s * len(self.poses) - self.move_s

    def index_at(self, t: float) -> int:
        """Which pose the arm is at (or leaving) at ``t``."""
        step = math.floor((t - self.start) / self.period_s)
        return min(max(step, 0), len(self.poses) - 1)

    def at(self, t: float) -> np.ndarray:
        return self.at_many(np.array([t]))[0]

    def at_many(self, t: np.ndarray) -> np.ndarray:
        elapsed = np.maximum(np.asarray(t, dtype=float) - self.start, 0.0)
        last = len(self.poses) - 1
        step = np.minimum(np.floor(elapsed / self.period_s).astype(np.int64), last)
        q = self.poses[step]
        if self.move_s == 0.0:
            return q
        into_move = elapsed - step * self.period_s - self.dwell_s
        moving = (into_move > 0) & (step < last)
        if moving.any():
            ease = 0.5 - 0.5 * np.cos(math.pi * into_move[moving] / self.move_s)
            here, there = self.poses[step[moving]], self.poses[step[moving] + 1]
            q[moving] = here + (there - here) * ease[:, None]
        return q
