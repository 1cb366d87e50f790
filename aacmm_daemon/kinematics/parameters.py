"""The arm's geometry as a Denavit-Hartenberg parameter set, in mm and degrees.

A `ParameterSet` is immutable so that a compensation thread can hold one while the API swaps in
another: the swap is a reference assignment, never a partial update.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from importlib import resources
from typing import Any

import numpy as np

from aacmm_daemon.kinematics.error_model import (
    BLOCKS,
    EXTENSION_NAMES,
    HARMONIC_NAMES,
    UNITS,
    ErrorModelError,
    ErrorTerms,
)

JOINTS = 6
ANGLE_KINDS = ("theta", "alpha")
PROBE_NAMES = ("probe_x", "probe_y", "probe_z")
PARAMETER_NAMES: tuple[str, ...] = (
    *(f"{kind}{i}" for kind in ("a", "d", "theta", "alpha") for i in range(1, JOINTS + 1)),
    *PROBE_NAMES,
)
PAPER_PARAMETERS: tuple[str, ...] = tuple(n for n in PARAMETER_NAMES if n not in PROBE_NAMES[:2])
_JSON_KEYS = {"a": "a_mm", "d": "d_mm", "theta": "theta_deg", "alpha": "alpha_deg"}


KNOWN_NAMES = (
    "a1..a6, d1..d6, theta1..theta6, alpha1..alpha6, probe_x, probe_y, probe_z, and with "
    "their blocks h1_c1..h6_s2 (harmonics), k1..k6 (compliance), cte_link1..cte_link6, "
    "cte_probe (thermal)"
)


class ParameterSetError(ErrorModelError):
    """A parameter-set document that cannot describe an arm."""


def is_angle(name: str) -> bool:
    """Angles are in degrees externally (DH angles and harmonic coefficients)."""
    return name.startswith(ANGLE_KINDS) or name in HARMONIC_NAMES


def is_parameter(name: str) -> bool:
    """A parameter of the arm (DH or an error-model block), not an artefact's nuisance."""
    return name in PARAMETER_NAMES or name in EXTENSION_NAMES


def joint_of(name: str) -> int | None:
    """The joint (1..6) a parameter belongs to: a3 -> 3, h2_c1 -> 2, k4 -> 4; None for others."""
    if not is_parameter(name) or name in PROBE_NAMES or name == "cte_probe":
        return None
    base = name.split("_", 1)[0] if name in HARMONIC_NAMES else name
    return int(base[len(base.rstrip("0123456789")) :])


def external_unit(name: str) -> str:
    """mm, deg, urad/N·m or ppm/K."""
    return UNITS.get(name) or ("deg" if is_angle(name) else "mm")


def _split(name: str) -> tuple[str, int]:
    if name not in PARAMETER_NAMES:
        raise ParameterSetError(f"unknown parameter {name!r}; known names are {KNOWN_NAMES}")
    if name in PROBE_NAMES:
        return "probe", PROBE_NAMES.index(name)
    kind = name.rstrip("0123456789")
    return kind, int(name[len(kind) :]) - 1


def _finite(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParameterSetError(f"{where}: expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise ParameterSetError(f"{where}: must be finite, got {value!r}")
    return number


def joint_ranges(value: Any) -> tuple[tuple[float, float], ...]:
    """The arm's joint ranges, `joint_ranges_deg` of a parameter set: one [low, high] per
    joint, degrees, low < high, at most one turn wide, within ±360°."""
    where = "joint_ranges_deg"
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != JOINTS:
        raise ParameterSetError(f"{where}: expected {JOINTS} [low, high] pairs in degrees")
    ranges = []
    for i, pair in enumerate(value, start=1):
        if not isinstance(pair, Sequence) or isinstance(pair, str) or len(pair) != 2:
            raise ParameterSetError(f"{where}[{i}]: expected [low, high] in degrees")
        low, high = (_finite(v, f"{where}[{i}]") for v in pair)
        if not (-360.0 <= low < high <= 360.0 and high - low <= 360.0):
            raise ParameterSetError(
                f"{where}[{i}]: expected low < high within -360..360 degrees, at most 360 "
                f"apart, got [{low:g}, {high:g}]"
            )
        ranges.append((low, high))
    return tuple(ranges)


def _numbers(values: tuple[Any, ...], kind: str) -> tuple[float, ...]:
    """`_finite` of each value; the message is only built for a bad one (a solver makes many
    sets, from Python floats: their sum is finite only when each one is)."""
    if all(type(v) is float for v in values) and math.isfinite(sum(values)):
        return values
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            _finite(v, f"{kind}[{i}]")
    return tuple(map(float, values))


@dataclass(frozen=True)
class ParameterSet:
    """Standard DH: T_{i-1,i} = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), P = T_06 p."""

    a_mm: tuple[float, ...]
    d_mm: tuple[float, ...]
    theta_deg: tuple[float, ...]
    alpha_deg: tuple[float, ...]
    probe_mm: tuple[float, float, float]
    extras: Mapping[str, Any] = field(default_factory=dict, compare=False)
    terms: ErrorTerms = field(default_factory=ErrorTerms)
    """The optional error-model blocks (error_model.py); empty for the plain DH model."""

    def __post_init__(self) -> None:
        if not isinstance(self.terms, ErrorTerms):
            raise ParameterSetError("terms: expected ErrorTerms")
        for kind in ("a_mm", "d_mm", "theta_deg", "alpha_deg"):
            values = tuple(getattr(self, kind))
            if len(values) != JOINTS:
                raise ParameterSetError(f"{kind}: expected {JOINTS} values, got {len(values)}")
            object.__setattr__(self, kind, _numbers(values, kind))
        probe = tuple(self.probe_mm)
        if len(probe) != 3:
            raise ParameterSetError(f"probe_mm: expected 3 values, got {len(probe)}")
        object.__setattr__(self, "probe_mm", _numbers(probe, "probe_mm"))
        object.__setattr__(self, "extras", dict(self.extras))

    @classmethod
    def from_dict(cls, document: Mapping[str, Any]) -> ParameterSet:
        """Parse the parameter-set JSON of docs/interfaces.md; extra keys are kept in `extras`."""
        if not isinstance(document, Mapping):
            raise ParameterSetError("a parameter set must be a JSON object")
        model = document.get("model", "dh")
        if model != "dh":
            raise ParameterSetError(f"model: only 'dh' is supported, got {model!r}")
        joints = document.get("joints")
        if not isinstance(joints, Sequence) or isinstance(joints, str) or len(joints) != JOINTS:
            raise ParameterSetError(f"joints: expected a list of {JOINTS} joint objects")
        columns: dict[str, list[float]] = {key: [] for key in _JSON_KEYS.values()}
        for i, joint in enumerate(joints, start=1):
            if not isinstance(joint, Mapping):
                raise ParameterSetError(f"joints[{i}]: expected an object")
            for key in columns:
                if key not in joint:
                    raise ParameterSetError(f"joints[{i}]: missing {key!r}")
                columns[key].append(_finite(joint[key], f"joints[{i}].{key}"))
        probe = document.get("probe_mm")
        if not isinstance(probe, Sequence) or isinstance(probe, str) or len(probe) != 3:
            raise ParameterSetError("probe_mm: expected [x, y, z] in mm")
        own = ("model", "joints", "probe_mm", *BLOCKS)
        extras = {k: v for k, v in document.items() if k not in own}
        if "joint_ranges_deg" in extras:
            ranges = joint_ranges(extras["joint_ranges_deg"])
            extras["joint_ranges_deg"] = [list(r) for r in ranges]
        try:
            terms = ErrorTerms.from_dict(document)
        except ErrorModelError as exc:
            raise ParameterSetError(str(exc)) from None
        return cls(
            a_mm=tuple(columns["a_mm"]),
            d_mm=tuple(columns["d_mm"]),
            theta_deg=tuple(columns["theta_deg"]),
            alpha_deg=tuple(columns["alpha_deg"]),
            probe_mm=tuple(_finite(v, f"probe_mm[{i}]") for i, v in enumerate(probe)),
            extras=extras,
            terms=terms,
        )

    @classmethod
    def from_json(cls, text: str) -> ParameterSet:
        try:
            document = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ParameterSetError(f"not valid JSON: {exc}") from exc
        return cls.from_dict(document)

    @classmethod
    def nominal(cls) -> ParameterSet:
        """The paper's Table 1, shipped as the default nominal set."""
        text = resources.files("aacmm_daemon.data").joinpath("nominal.json").read_text()
        return cls.from_json(text)

    def to_dict(self) -> dict[str, Any]:
        joints = [
            {"a_mm": a, "d_mm": d, "theta_deg": t, "alpha_deg": al}
            for a, d, t, al in zip(
                self.a_mm, self.d_mm, self.theta_deg, self.alpha_deg, strict=True
            )
        ]
        document = {**self.extras, "model": "dh", "joints": joints, "probe_mm": list(self.probe_mm)}
        return {**document, **self.terms.to_dict()}

    @property
    def names(self) -> tuple[str, ...]:
        """Every parameter of this set: the 27 DH ones, then those of its blocks."""
        return (*PARAMETER_NAMES, *self.terms.names)

    def with_blocks(self, blocks: Sequence[str]) -> ParameterSet:
        """A copy with the named error-model blocks present (new ones all zero); this set
        itself when it has them all."""
        terms = self.terms.with_blocks(blocks)
        return self if terms is self.terms else replace(self, terms=terms)

    def value(self, name: str) -> float:
        if name in EXTENSION_NAMES:
            return self._term_value(name)
        kind, index = _split(name)
        if kind == "probe":
            return self.probe_mm[index]
        return getattr(self, _JSON_KEYS[kind])[index]

    def values(self, names: Sequence[str] = PARAMETER_NAMES) -> np.ndarray:
        """Parameter values in external units (mm, degrees), in the order of `names`."""
        return np.array([self.value(n) for n in names], dtype=float)

    def with_values(self, updates: Mapping[str, float]) -> ParameterSet:
        """A copy with some parameters replaced (mm, degrees)."""
        columns = {key: list(getattr(self, key)) for key in _JSON_KEYS.values()}
        probe = list(self.probe_mm)
        terms = {n: _finite(v, n) for n, v in updates.items() if n in EXTENSION_NAMES}
        for name, raw in updates.items():
            if name in terms:
                continue
            kind, index = _split(name)
            number = _finite(raw, name)
            if kind == "probe":
                probe[index] = number
            else:
                columns[_JSON_KEYS[kind]][index] = number
        return replace(
            self,
            a_mm=tuple(columns["a_mm"]),
            d_mm=tuple(columns["d_mm"]),
            theta_deg=tuple(columns["theta_deg"]),
            alpha_deg=tuple(columns["alpha_deg"]),
            probe_mm=tuple(probe),
            terms=self._with_terms(terms) if terms else self.terms,
        )

    def _term_value(self, name: str) -> float:
        try:
            return self.terms.value(name)
        except ErrorModelError as exc:
            raise ParameterSetError(str(exc)) from None

    def _with_terms(self, updates: Mapping[str, float]) -> ErrorTerms:
        try:
            return self.terms.with_values(updates)
        except ErrorModelError as exc:
            raise ParameterSetError(str(exc)) from None

    def with_extras(self, **extras: Any) -> ParameterSet:
        return replace(self, extras={**self.extras, **extras})

    def offset(self, deltas: Mapping[str, float]) -> ParameterSet:
        """A copy with each named parameter moved by a delta (mm, degrees)."""
        return self.with_values({n: self.value(n) + d for n, d in deltas.items()})


PAPER_TABLE2_ERRORS: dict[str, float] = {
    **{f"a{i}": 0.5 for i in range(1, 7)},
    **{f"d{i}": 0.5 for i in range(1, 7)},
    **{f"theta{i}": 0.1 for i in range(1, 7)},
    **{f"alpha{i}": -0.1 for i in range(1, 6)},
    "alpha6": 0.1,
    "probe_z": 0.5,
}
"""Table 2 of the paper: 0.5 mm on every a, d and l; 0.1° on every theta and alpha (away from 0)."""


def paper_truth() -> ParameterSet:
    """Nominal plus the paper's Table 2 errors: the emulator's default true geometry."""
    truth = ParameterSet.nominal().offset(PAPER_TABLE2_ERRORS)
    return truth.with_extras(name="emulator truth (Table 1 + Table 2 errors)")
