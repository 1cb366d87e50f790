"""Operations on the observation blocks of one calibration, taken together.

Stacking their Jacobians (nuisance columns block-diagonal, in block order), fitting their
artefacts with the arm held (the "before" state of a report and the start of the solve), and
the residual report: every probe point's error in the STATS form of docs/interfaces.md, and each
kind's own figures.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.observations import ObservationBlock, State
from aacmm_daemon.kinematics.parameters import ParameterSet
from aacmm_daemon.kinematics.solver import Linearisation, solve
from aacmm_daemon.kinematics.statistics import paired_statistics


def stack(pieces: Sequence[Linearisation]) -> tuple[np.ndarray, np.ndarray]:
    """Arm Jacobian (m, 27) and block-diagonal nuisance Jacobian (m, k) of all blocks.

    `pieces` are (anything, arm, nuisance Jacobian) per block, as `linearise` returns them.
    """
    arm = np.vstack([p[1] for p in pieces])
    own = np.zeros((arm.shape[0], sum(p[2].shape[1] for p in pieces)))
    row = column = 0
    for _, block_arm, block_own in pieces:
        rows, columns = block_arm.shape[0], block_own.shape[1]
        own[row : row + rows, column : column + columns] = block_own
        row, column = row + rows, column + columns
    return arm, own


def nuisance_names(blocks: Sequence[ObservationBlock]) -> list[str]:
    return [name for block in blocks for name in block.nuisance_names]


def fit_nuisance(blocks: Sequence[ObservationBlock], parameters: ParameterSet) -> list[np.ndarray]:
    """Each block's artefact positions fitted with the arm held at `parameters`."""
    start = [np.asarray(b.nuisance_start(parameters), dtype=float) for b in blocks]
    if not any(n.size for n in start):
        return start
    return list(solve(blocks, parameters, [], nuisance=start).nuisance)


def states(parameters: ParameterSet, nuisance: Sequence[np.ndarray]) -> list[State]:
    return [(parameters, n) for n in nuisance]


def residual_report(
    blocks: Sequence[ObservationBlock], before: Sequence[State], after: Sequence[State]
) -> dict[str, Any]:
    """STATS over every probe point's error before and after, and each kind's figures."""
    sections: dict[str, Any] = {}
    errors: dict[str, list[np.ndarray]] = {"before": [], "after": []}
    for block, was, now in zip(blocks, before, after, strict=True):
        errors["before"].append(block.point_errors(*was))
        errors["after"].append(block.point_errors(*now))
        sections.update(block.statistics(was, now))
    stacked = [found[0] if len(found) == 1 else np.vstack(found) for found in errors.values()]
    report: dict[str, Any] = dict(zip(errors, paired_statistics(*stacked), strict=True))
    report["by_kind"] = sections
    return report


def all_poses(blocks: Sequence[ObservationBlock]) -> np.ndarray:
    """Every block's poses (N, 6) degrees, in block order: for one block, its own array."""
    return blocks[0].q_deg if len(blocks) == 1 else np.vstack([b.q_deg for b in blocks])
