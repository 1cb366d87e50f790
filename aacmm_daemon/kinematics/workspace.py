"""The workspace a calibration is judged over: a seeded sample of reachable poses.

The predicted error of a calibration is the propagated point uncertainty over this sample, so
it says what the identified geometry is worth where the arm will measure, not only where it was
calibrated. The sample is WORKSPACE_POSES poses drawn uniformly within the joint ranges with a
fixed seed, keeping those whose probe tip is above the arm's mounting plane (z >= 0 in the base
frame, nominal geometry): an arm on a table or a tripod cannot reach below it. The ranges are
the arm's (its parameter set's `joint_ranges_deg`: a real arm's hinge joints stop well short
of a turn), else the paper's: every joint over [-180, 180] degrees.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import probe_points
from aacmm_daemon.kinematics.parameters import JOINTS, ParameterSet, joint_ranges

JOINT_RANGES_DEG: tuple[tuple[float, float], ...] = ((-180.0, 180.0),) * JOINTS
WORKSPACE_POSES = 500
MAX_DRAWS = 20
"""Draws of 2 x WORKSPACE_POSES before a geometry is judged to have no workspace at all."""
WORKSPACE_SEED = 20261217


@dataclass(frozen=True)
class Workspace:
    """Joint ranges (degrees) and the seeded sample drawn within them."""

    ranges_deg: tuple[tuple[float, float], ...] = JOINT_RANGES_DEG
    poses: int = WORKSPACE_POSES
    seed: int = WORKSPACE_SEED
    _cache: dict[tuple[float, ...], np.ndarray] = field(
        default_factory=dict, compare=False, repr=False
    )

    @property
    def low(self) -> np.ndarray:
        return np.array([r[0] for r in self.ranges_deg])

    @property
    def high(self) -> np.ndarray:
        return np.array([r[1] for r in self.ranges_deg])

    def draw(self, count: int, rng: np.random.Generator) -> np.ndarray:
        """`count` poses uniform within the ranges (degrees); reachability not checked."""
        return self.low + (self.high - self.low) * rng.uniform(0.0, 1.0, (count, JOINTS))

    def outside(self, q_deg: np.ndarray) -> np.ndarray:
        """Per joint of each pose (..., 6 degrees): beyond its range. An angle is within when
        it is a whole number of turns from an angle in the range: an encoder reads both alike,
        so a pose read back from the arm (wrapped to ±180°) names the pose it was taken in."""
        into = np.mod(np.asarray(q_deg, dtype=float) - self.low, 360.0)
        return into > self.high - self.low

    def contains(self, q_deg: np.ndarray) -> np.ndarray:
        """Per pose (..., 6 degrees): every joint within its range (see `outside`)."""
        return ~self.outside(q_deg).any(axis=-1)

    def in_range(self, q_deg: np.ndarray) -> np.ndarray:
        """The poses with each joint angle outside its range moved by whole turns into it where
        that can be (the angle the arm turns to); every other angle exactly as given."""
        q = np.asarray(q_deg, dtype=float)
        moved = self.low + np.mod(q - self.low, 360.0)
        given = self.outside(q) | ((q >= self.low) & (q <= self.high))
        return np.where(given, q, moved)

    def sample(self, parameters: ParameterSet) -> np.ndarray:
        """The reachable sample for this geometry (probe above the mounting plane), degrees."""
        p = parameters
        key = p.a_mm + p.d_mm + p.theta_deg + p.alpha_deg + p.probe_mm  # parameters.values()
        if key not in self._cache:
            rng = np.random.default_rng(self.seed)
            found: list[np.ndarray] = []
            total = 0
            for _ in range(MAX_DRAWS):
                q = self.draw(2 * self.poses, rng)
                q = q[probe_points(parameters, q)[:, 2] >= 0.0]
                found.append(q)
                total += len(q)
                if total >= self.poses:
                    break
            else:
                raise CalibrationError(
                    f"this geometry puts the probe tip above the mounting plane in only {total} "
                    f"of {MAX_DRAWS * 2 * self.poses} poses drawn within the joint ranges: no "
                    "workspace to predict the error over (is d1 or the probe offset wrong?)"
                )
            self._cache.clear()
            self._cache[key] = np.vstack(found)[: self.poses]
        return self._cache[key]

    def describe(self) -> dict[str, Any]:
        return {
            "poses": self.poses,
            "seed": self.seed,
            "joint_ranges_deg": [list(r) for r in self.ranges_deg],
            "rule": "uniform within the joint ranges, seeded; kept when the probe tip is above "
            "the mounting plane (z >= 0 mm in the base frame)",
        }


def coverage(q_deg: np.ndarray, workspace: Workspace) -> list[tuple[float, float, float]]:
    """Per joint: the captured range (min, max, degrees) and its fraction of the joint range."""
    low, high = q_deg.min(axis=0), q_deg.max(axis=0)
    span = workspace.high - workspace.low
    return [
        (float(lo), float(hi), float((hi - lo) / s))
        for lo, hi, s in zip(low, high, span, strict=True)
    ]


def coverage_entries(spans: list[tuple[float, float, float]]) -> list[dict[str, Any]]:
    """`coverage` as the JSON the report and the guidance give."""
    return [
        {"joint": j + 1, "min_deg": lo, "max_deg": hi, "fraction": f}
        for j, (lo, hi, f) in enumerate(spans)
    ]


def joint_of(name: str) -> int | None:
    """The joint (1-based) a parameter belongs to: a trailing joint number, if any."""
    digits = name.rstrip("_").split("_")[0]
    tail = "".join(ch for ch in reversed(digits) if ch.isdigit())[::-1]
    if not tail:
        return None
    joint = int(tail)
    return joint if 1 <= joint <= JOINTS else None


DEFAULT_WORKSPACE = Workspace()
_KNOWN: dict[tuple[tuple[float, float], ...], Workspace] = {}
"""Workspaces by joint ranges, each keeping its samples: a few arms per daemon."""


def workspace_of(parameters: ParameterSet) -> Workspace:
    """The workspace of the arm `parameters` describes: its `joint_ranges_deg`, if stated."""
    stated = parameters.extras.get("joint_ranges_deg")
    if stated is None:
        return DEFAULT_WORKSPACE
    ranges = joint_ranges(stated)
    if ranges == DEFAULT_WORKSPACE.ranges_deg:
        return DEFAULT_WORKSPACE
    if ranges not in _KNOWN and len(_KNOWN) >= 8:
        _KNOWN.clear()
    return _KNOWN.setdefault(ranges, Workspace(ranges_deg=ranges))
