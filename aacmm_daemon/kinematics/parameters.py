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

JOINTS = 6
ANGLE_KINDS = ("theta", "alpha")
PROBE_NAMES = ("probe_x", "probe_y", "probe_z")
PARAMETER_NAMES: tuple[str, ...] = (
    *(f"{kind}{i}" for kind in ("a", "d", "theta", "alpha") for i in range(1, JOINTS + 1)),
    *PROBE_NAMES,
)
PAPER_PARAMETERS: tuple[str, ...] = tuple(n for n in PARAMETER_NAMES if n not in PROBE_NAMES[:2])
_JSON_KEYS = {"a": "a_mm", "d": "d_mm", "theta": "theta_deg", "alpha": "alpha_deg"}


class ParameterSetError(ValueError):
    """A parameter-set document that cannot describe an arm."""


def is_angle(name: str) -> bool:
    """Angles are in degrees externally; everything else is a length in mm."""
    return name.startswith(ANGLE_KINDS)


def _split(name: str) -> tuple[str, int]:
    if name not in PARAMETER_NAMES:
        raise ParameterSetError(
            f"unknown parameter {name!r}; known names are a1..a6, d1..d6, theta1..theta6, "
            "alpha1..alpha6, probe_x, probe_y, probe_z"
        )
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


@dataclass(frozen=True)
class ParameterSet:
    """Standard DH: T_{i-1,i} = Rz(q_i + theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), P = T_06 p."""

    a_mm: tuple[float, ...]
    d_mm: tuple[float, ...]
    theta_deg: tuple[float, ...]
    alpha_deg: tuple[float, ...]
    probe_mm: tuple[float, float, float]
    extras: Mapping[str, Any] = field(default_factory=dict, compare=False)

    def __post_init__(self) -> None:
        for kind in ("a_mm", "d_mm", "theta_deg", "alpha_deg"):
            values = tuple(getattr(self, kind))
            if len(values) != JOINTS:
                raise ParameterSetError(f"{kind}: expected {JOINTS} values, got {len(values)}")
            object.__setattr__(
                self, kind, tuple(_finite(v, f"{kind}[{i}]") for i, v in enumerate(values))
            )
        probe = tuple(self.probe_mm)
        if len(probe) != 3:
            raise ParameterSetError(f"probe_mm: expected 3 values, got {len(probe)}")
        object.__setattr__(
            self, "probe_mm", tuple(_finite(v, f"probe_mm[{i}]") for i, v in enumerate(probe))
        )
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
        extras = {k: v for k, v in document.items() if k not in ("model", "joints", "probe_mm")}
        return cls(
            a_mm=tuple(columns["a_mm"]),
            d_mm=tuple(columns["d_mm"]),
            theta_deg=tuple(columns["theta_deg"]),
            alpha_deg=tuple(columns["alpha_deg"]),
            probe_mm=tuple(_finite(v, f"probe_mm[{i}]") for i, v in enumerate(probe)),
            extras=extras,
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
        return {**self.extras, "model": "dh", "joints": joints, "probe_mm": list(self.probe_mm)}

    def value(self, name: str) -> float:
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
        for name, raw in updates.items():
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
        )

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
