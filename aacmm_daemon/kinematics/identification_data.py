"""What identify() is given, checked and made into observation blocks.

Either joint angles with reference points (the paper's form) or an observation set of any
kinds; the uncertainty each kind is weighted by, and whether anybody stated it; the refusal of
fewer equations than identifiable parameters; and the validation data, checked not fitted.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from aacmm_daemon.kinematics.artefacts import check_uncertainty
from aacmm_daemon.kinematics.block_stack import nuisance_names
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.observation_set import DEFAULT_UNCERTAINTY_MM, ObservationSet
from aacmm_daemon.kinematics.observations import ObservationBlock, ReferencePoints, minimum_poses


@dataclass(frozen=True)
class IdentificationData:
    """What identify() fits: the blocks, their description and the uncertainties behind them."""

    blocks: list[ObservationBlock]
    description: str
    unit_mm: float
    stated: Mapping[str, float]
    assumed: frozenset[str]
    """Kinds whose uncertainty nobody stated (the default is used)."""


def identification_data(
    q_deg: object,
    reference_mm: object,
    observations: object,
    weights: object,
    uncertainty_mm: float | None,
) -> IdentificationData:
    if observations is None:
        if q_deg is None or reference_mm is None:
            raise CalibrationError(
                "nothing to calibrate from: give joint angles and reference points, or an "
                "observation set (observations=...)"
            )
        block = ReferencePoints(q_deg, reference_mm, weights, label="identification poses")
        unit = DEFAULT_UNCERTAINTY_MM["reference"]
        if uncertainty_mm is not None:
            unit = check_uncertainty(uncertainty_mm, "the reference instrument's uncertainty_mm")
        assumed = frozenset() if uncertainty_mm is not None else frozenset({"reference"})
        return IdentificationData(
            [block], f"{block.poses} reference points", unit, {"reference": unit}, assumed
        )
    if uncertainty_mm is not None:
        raise CalibrationError(
            "an observation set states its uncertainties itself: put the reference "
            "instrument's into its uncertainty_mm.reference"
        )
    if q_deg is not None or reference_mm is not None:
        raise CalibrationError(
            "give either joint angles with reference points or an observation set, not both: "
            "put the reference points into the observation set"
        )
    if weights is not None:
        raise CalibrationError(
            "weights apply to joint angles with reference points; in an observation set, state "
            "uncertainty_mm per kind or per item instead"
        )
    data = ObservationSet.coerce(observations)
    stated, assumed = stated_uncertainties(data)
    return IdentificationData(data.blocks(), data.describe(), data.unit_mm, stated, assumed)


def stated_uncertainties(data: ObservationSet) -> tuple[dict[str, float], frozenset[str]]:
    """Per kind, the median stated uncertainty over its items (the set's value where unstated),
    and the kinds for which neither the set nor any item states one."""
    u = data.uncertainty_mm
    own: dict[str, list[float | None]] = {
        "seat": [p.uncertainty_mm for p in data.fixed_points],
        "length": [d.uncertainty_mm for d in data.distances],
        "sphere": [s.uncertainty_mm for s in data.spheres],
    }
    if data.reference_points is not None:
        spread = data.reference_points.uncertainty_mm
        own["reference"] = [None if np.isnan(v) else float(v) for v in spread]
    values = {k: float(np.median([v or u[k] for v in items])) for k, items in own.items() if items}
    assumed = {k for k in u if k not in data.stated_kinds and not any(own.get(k, ()))}
    return {**u, **values}, frozenset(assumed)


def check_counts(data: IdentificationData, names: Sequence[str]) -> None:
    """Refuse fewer equations than identifiable parameters (the free ones minus the fixed)."""
    equations = sum(b.equations for b in data.blocks)
    nuisance = len(nuisance_names(data.blocks))
    if equations >= len(names) + nuisance:
        return
    if nuisance == 0 and len(data.blocks) == 1:
        poses = data.blocks[0].poses
        raise CalibrationError(
            f"{poses} poses give {equations} equations, fewer than the {len(names)} identifiable "
            f"parameters: capture at least {minimum_poses(len(names))} poses "
            "(each pose gives 3 equations; at least one equation per identifiable parameter)"
        )
    raise CalibrationError(
        f"{data.description} give {equations} equations, fewer than the {len(names)} "
        f"identifiable parameters plus {nuisance} artefact coordinates: touch the seats in more "
        "articulations, probe more sphere points, or add reference points"
    )


def validation_blocks(validation: object) -> list[ObservationBlock] | None:
    if validation is None:
        return None
    if isinstance(validation, ObservationSet | Mapping):
        return ObservationSet.coerce(validation, "validation").blocks()
    if not isinstance(validation, Sequence) or len(validation) != 2:
        raise CalibrationError(
            "validation must be a pair (joint angles, reference points) or an observation set"
        )
    return [ReferencePoints(validation[0], validation[1], label="validation poses", distinct=False)]
