"""Which parameters a calibration frees: the free list, and the error-model blocks it identifies.

The default free list is the paper's 25 (every DH parameter and the probe length) plus every
term of the chosen blocks; names are checked against the set's own parameter vector, so a
harmonic of a set without a harmonics block is an error that lists the names there are.
"""

from __future__ import annotations

from collections.abc import Sequence

from aacmm_daemon.kinematics.error_model import (
    BLOCK_NAMES,
    ErrorModelError,
    model_label,
    parse_model,
)
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.parameters import PAPER_PARAMETERS, ParameterSet


def free_names(
    free: Sequence[str] | str | None, nominal: ParameterSet, blocks: Sequence[str]
) -> tuple[str, ...]:
    """The free list (default: the paper's 25 and every term of the model's blocks)."""
    if free is None:
        names: tuple[str, ...] = (*PAPER_PARAMETERS, *(n for b in blocks for n in BLOCK_NAMES[b]))
    elif isinstance(free, str):
        names = tuple(n.strip() for n in free.split(",") if n.strip())
    else:
        names = tuple(free)
    index = column_index(nominal)
    unknown = [n for n in names if n not in index]
    if unknown:
        raise CalibrationError(
            f"unknown parameter name(s) in the free list: {', '.join(map(repr, unknown))}; "
            f"known names for model {model_label(nominal.terms.blocks)} are "
            f"{', '.join(nominal.names)}"
        )
    if not names:
        raise CalibrationError("the free list is empty: name at least one parameter to identify")
    chosen = set(names)
    return tuple(n for n in nominal.names if n in chosen)


def model_blocks(nominal: ParameterSet, model: str | Sequence[str] | None) -> tuple[str, ...]:
    """The blocks `model` ("dh+harmonics+compliance"...) identifies; default: the nominal's.

    A block of the nominal outside the model still acts, held at its nominal values."""
    if model is None:
        return nominal.terms.blocks
    try:
        blocks = parse_model(model)
    except ErrorModelError as exc:
        raise CalibrationError(str(exc)) from None
    compliance = nominal.terms.compliance
    if "compliance" in blocks and (compliance is None or not any(compliance.masses_kg)):
        raise CalibrationError(
            "model with compliance: the nominal set states no link masses, so there is no "
            "gravity moment to identify a stiffness against; add a 'compliance' block with "
            "each link's mass_kg (and probe_mass_kg) to the nominal set"
        )
    return blocks
