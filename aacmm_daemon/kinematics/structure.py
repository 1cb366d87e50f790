"""What a data set of given observation kinds can and cannot determine about the arm.

The stacked generic Jacobian of every kind present (reference points, seats with or without
lengths, spheres; generic_artefacts.py makes their observations consistent) is analysed with
its artefact positions as explicit nuisance columns, which come first in the priority order.
A geometric parameter whose column lies in the span of the columns kept before it is fixed.

Three motions explain what artefacts cannot see:

- a shift of the whole arm, with every artefact, along joint 1's axis;
- a turn of the whole arm, with every artefact, about joint 1's axis;
- a change of scale (every length and every artefact position in proportion).

They are found by what the null space does, not by what it is made of: every null vector of
the generic Jacobian (one per fixed parameter) is applied to the probe points of generic poses.
A null vector that moves no probe point is a re-parametrisation (eq. 7-8, d_i with d_{i+1} on
parallel axes); one that moves them is a change of the arm the observations cannot see, and a
motion is unobservable when some combination of those moves the points by it (alone or together
with another of the three). Testing the effect rather than a fixed recipe of parameter changes
matters: with probe_x and probe_y held at a non-zero nominal, no change of the free lengths
alone scales the arm, yet joint 6's angles make up the difference and the scale is as
unobservable as ever.

Seats and spheres alone cannot see the first two: the arm's placement on its base is then
defined by holding d1 and theta1 at their nominal values, and the report says why. Reference
coordinates fix both. Without any length (no reference point, no distance, no sphere radius)
the third is unobservable too, and identify refuses: no data can tell a larger arm from a
smaller one. A null vector moves the points when its effect exceeds MOTION_TOLERANCE per unit
of scaled null vector (re-parametrisations sit near 1e-15, motions above 1e-3); a motion lies
in the span of the effects when its residual outside it is below 1e-6.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.block_stack import stack
from aacmm_daemon.kinematics.conditioning import check_conditioning, reduced_singular_values
from aacmm_daemon.kinematics.error_model import EXTENSION_NAMES, fixed_term_reason
from aacmm_daemon.kinematics.errors import CalibrationError
from aacmm_daemon.kinematics.forward import probe_points
from aacmm_daemon.kinematics.identifiability import (
    Dependency,
    analyse_matrix,
    column_scales,
    generic_poses,
    reference_jacobian,
    without_rounding,
)
from aacmm_daemon.kinematics.jacobian import column_index
from aacmm_daemon.kinematics.observations import ResidualBlock
from aacmm_daemon.kinematics.parameters import ParameterSet, is_angle, is_parameter

MOTION_TOLERANCE = 1e-8
_SPAN_TOLERANCE = 1e-6
_CACHE_SIZE = 64
MOTIONS = {
    "base_shift": "a shift of the whole arm, with every artefact, along joint 1's axis",
    "base_turn": "a turn of the whole arm, with every artefact, about joint 1's axis",
    "scale": "a change of scale: every length and every artefact position in proportion",
}


@dataclass(frozen=True)
class Structure:
    """The structural outcome for one geometry, set of free parameters and set of kinds."""

    kinds: tuple[str, ...]
    names: tuple[str, ...]
    kept: tuple[str, ...]
    fixed: tuple[str, ...]
    dependencies: tuple[Dependency, ...]
    singular_values: tuple[float, ...]
    unobservable: tuple[str, ...]

    @property
    def rank(self) -> int:
        """How many of the free geometric parameters the kinds determine."""
        return len(self.kept)

    @property
    def scale_observable(self) -> bool:
        return "scale" not in self.unobservable

    def to_dict(self) -> dict[str, Any]:
        return {
            "kinds": list(self.kinds),
            "generic_singular_values": list(self.singular_values),
            "unobservable": [{"motion": m, "description": MOTIONS[m]} for m in self.unobservable],
            "summary": describe_determination(self),
        }


def _null_vectors(found: Sequence[Dependency], columns: Sequence[str]) -> np.ndarray:
    """(columns, dependencies): each dependency as a null vector, internal units."""
    index = {name: j for j, name in enumerate(columns)}
    vectors = np.zeros((len(columns), len(found)))
    for k, dependency in enumerate(found):
        vectors[index[dependency.fixed], k] = 1.0
        for name, value in dependency.coefficients.items():
            vectors[index[name], k] = -value
    return vectors


def _motion_effects(parameters: ParameterSet) -> np.ndarray:
    """(3N, 3): what each motion of MOTIONS does to the generic probe points, unit columns.

    Rows component-major, as in `reference_jacobian`: all x, then all y, then all z.
    """
    points = probe_points(parameters, generic_poses())
    shift = np.zeros_like(points)
    shift[:, 2] = 1.0
    turn = np.column_stack([-points[:, 1], points[:, 0], np.zeros(len(points))])
    effects = np.column_stack([m.T.reshape(-1) for m in (shift, turn, points)])
    return effects / np.linalg.norm(effects, axis=0)


def _effects(
    parameters: ParameterSet, names: Sequence[str], null: np.ndarray, scales: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """What each null vector does to the probe points of generic poses, and which do anything.

    A null vector the observations cannot see either leaves every probe point where it is
    (a re-parametrisation such as eq. 7-8) or moves them all: that motion is unobservable.
    Effects are compared per unit of scaled null vector, so the test does not depend on units.
    """
    geometric = null[-len(names) :] if names else np.zeros((0, null.shape[1]))
    jacobian = reference_jacobian(parameters, generic_poses())
    index = column_index(parameters)
    effects = jacobian[:, [index[n] for n in names]] @ geometric
    size = np.linalg.norm(null * scales[:, None], axis=0) * np.sqrt(jacobian.shape[0])
    moving = np.linalg.norm(effects, axis=0) > MOTION_TOLERANCE * size
    return effects, moving


def _unobservable(effects: np.ndarray, motions: np.ndarray) -> tuple[str, ...]:
    """The motions that some invisible change of the parameters makes, alone or combined."""
    if not effects.shape[1]:
        return ()
    u, sigma, _ = np.linalg.svd(effects / np.linalg.norm(effects, axis=0), full_matrices=False)
    basis = u[:, sigma > _SPAN_TOLERANCE * sigma[0]]
    outside = motions - basis @ (basis.T @ motions)
    _, sigma, vt = np.linalg.svd(outside)
    combinations = vt[sigma <= _SPAN_TOLERANCE]
    involved = np.any(np.abs(combinations) > _SPAN_TOLERANCE, axis=0)
    return tuple(key for key, used in zip(MOTIONS, involved, strict=True) if used)


def _reason(effect: np.ndarray, motions: np.ndarray, unobservable: Sequence[str], name: str) -> str:
    """The motions that a dependency's effect on the probe points is made of, as a sentence."""
    columns = [list(MOTIONS).index(key) for key in unobservable]
    if not columns:
        return ""
    basis = motions[:, columns]
    unit = effect / np.linalg.norm(effect)
    weights, *_ = np.linalg.lstsq(basis, unit, rcond=None)
    if np.linalg.norm(basis @ weights - unit) > _SPAN_TOLERANCE:
        return ""
    largest = np.abs(weights).max()
    used = [k for k, w in zip(unobservable, weights, strict=True) if abs(w) > 1e-3 * largest]
    described = " and ".join(MOTIONS[key] for key in used)
    if "scale" in used:
        return (
            f"{described}: unobservable without a calibrated length, so {name} is held at "
            "its nominal value"
        )
    return (
        f"rigid motion of the arm on its base ({described}): unobservable without reference "
        f"coordinates, so {name} is held at its nominal value"
    )


def _dependencies(
    found: Sequence[Dependency],
    effects: np.ndarray,
    moving: np.ndarray,
    unobservable: Sequence[str],
    motions: np.ndarray,
) -> tuple[Dependency, ...]:
    """Dependencies in geometric parameters only, with the motion that explains each."""
    result = []
    for k, dependency in enumerate(found):
        name = dependency.fixed
        reason = _reason(effects[:, k], motions, unobservable, name) if moving[k] else ""
        arm = {n: v for n, v in dependency.coefficients.items() if is_parameter(n)}
        if not reason and len(arm) < len(dependency.coefficients):
            reason = f"moving the artefacts reproduces the effect of {name}"
        if not reason and name in EXTENSION_NAMES:
            reason = fixed_term_reason(name, list(arm))
        result.append(Dependency(name, arm, dependency.group, reason))
    return tuple(result)


def _analyse(
    blocks: Sequence[ResidualBlock], parameters: ParameterSet, names: tuple[str, ...]
) -> Structure:
    generic = [b.generic_jacobian(parameters) for b in blocks]
    points = np.concatenate([g[2] for g in generic])
    arm, own = stack([(values, block_arm, block_own) for block_arm, block_own, values in generic])
    nuisance = [f"#{k}" for k in range(points.size)]
    columns = (*nuisance, *names)
    index = column_index(parameters)
    jacobian = np.hstack([own, without_rounding(arm)[:, [index[n] for n in names]]])
    analysis = analyse_matrix(jacobian, columns)
    null = _null_vectors(analysis.dependencies, columns)
    effects, moving = _effects(parameters, names, null, column_scales(jacobian))
    motions = _motion_effects(parameters)
    unobservable = _unobservable(effects[:, moving], motions)
    fixed = tuple(n for n in analysis.fixed if is_parameter(n))
    kept = tuple(n for n in names if n not in fixed)
    dependencies = _dependencies(analysis.dependencies, effects, moving, unobservable, motions)
    if not kept:
        raise CalibrationError(
            f"none of the free parameters ({', '.join(names)}) can be identified from these "
            f"observations: {'; '.join(f'{d.fixed}: {d.relation}' for d in dependencies)}. "
            "Free the parameters they depend on instead, or others that these observations see"
        )
    kept_columns = [columns.index(n) for n in (*nuisance, *kept)]
    check_conditioning(jacobian[:, kept_columns], [columns[j] for j in kept_columns], generic=True)
    return Structure(
        kinds=tuple(sorted({b.kind for b in blocks})),
        names=names,
        kept=kept,
        fixed=fixed,
        dependencies=dependencies,
        singular_values=tuple(float(s) for s in reduced_singular_values(jacobian, len(nuisance))),
        unobservable=unobservable,
    )


_STRUCTURES: dict[tuple[Any, ...], Structure] = {}


def analyse_structure(
    blocks: Sequence[ResidualBlock], parameters: ParameterSet, names: Sequence[str]
) -> Structure:
    """The structure of `names` for the kinds of `blocks`, at `parameters` (cached).

    Raises CalibrationError when the geometry itself cannot separate two kept parameters.
    """
    # Generic artefacts are built by DH inverse kinematics: consistent on a rigid arm whose
    # encoders read true, which has the same structure (error_model.ErrorTerms.structural).
    rigid = parameters.terms.structural()
    if rigid is not parameters.terms:
        parameters = replace(parameters, terms=rigid)
    shapes = {getattr(b, "structure_key", b.kind) for b in blocks}  # kinds, and temperatures
    key = (parameters, tuple(names), tuple(sorted(shapes, key=repr)))
    if key not in _STRUCTURES:
        if len(_STRUCTURES) >= _CACHE_SIZE:
            _STRUCTURES.clear()
        _STRUCTURES[key] = _analyse(blocks, parameters, tuple(names))
    return _STRUCTURES[key]


def require_scale(structure: Structure) -> None:
    """Refuse a data set that carries no length: its scale is undetermined."""
    if structure.scale_observable:
        return
    lengths = [n for n in structure.names if not is_angle(n)]
    raise CalibrationError(
        "these observations contain no length, so the arm's overall scale cannot be "
        f"identified: scaling every length ({', '.join(lengths)}) and every artefact position "
        "in proportion leaves every residual unchanged (the scale direction lies in the null "
        "space). Add a calibrated length: measure a length bar (a 'distances' entry between two "
        "seats), probe a sphere of known radius, or add reference points; or leave a length "
        "parameter out of the free list to hold it"
    )


def describe_determination(structure: Structure) -> list[str]:
    """Plain sentences: what this combination of kinds determines and what it cannot."""
    kinds = ", ".join(structure.kinds)
    lines = [
        f"{kinds}: {structure.rank} of {len(structure.names)} free parameters determined"
        + (f"; {', '.join(structure.fixed)} held at nominal" if structure.fixed else "")
    ]
    lines += [f"cannot see {MOTIONS[m]}" for m in structure.unobservable if m != "scale"]
    if structure.scale_observable:
        lines.append("the overall scale is fixed by the lengths in the data")
    return lines
